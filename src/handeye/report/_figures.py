"""Figures of the HTML report: residual bar chart, image overlays and the 3D scene data.

Everything here returns markup (SVG inside HTML, every text escaped) or JSON-able data; the
page assembly is in `html.py`.

Conventions:
    Image overlays use the image's own pixel coordinates as the SVG user space (the embedded
    JPEG may be downscaled; the SVG scales it back). OpenCV pixel coordinates put the centre of
    the first pixel at (0, 0), SVG at (0.5, 0.5), hence the half-pixel shift. Predicted corners
    come from the robot chain `camera_T_target_i = inv(X) @ inv(G_i) @ Y` with `G_i =
    base_T_flange[i]` (eye-in-hand) or its inverse (eye-to-hand), as in
    `handeye.calibration.chain_reprojection_px`.
"""

from __future__ import annotations

import base64
import html
import itertools
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from handeye._types import Points2, Points3
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.io.results import ResultDocument
from handeye.solvers import chain_poses
from handeye.targets import Detection

logger = logging.getLogger(__name__)

IMAGE_MAX_SIDE_PX = 640
"""Longest side of an embedded image after downscaling."""
JPEG_QUALITY = 80
"""JPEG quality (0-100) of embedded images."""
HIGH_RESIDUAL_FACTOR = 2.0
"""Bars above this multiple of the median RMSE are drawn in the warning colour."""

CHART_WIDTH = 1000.0
CHART_HEIGHT = 260.0
_CHART_LEFT, _CHART_RIGHT, _CHART_TOP, _CHART_BOTTOM = 52.0, 10.0, 12.0, 34.0

# 3D scene palette (indices referenced by segments and labels).
COLORS = (
    "#d62728",  # 0 x axis
    "#2ca02c",  # 1 y axis
    "#1f77b4",  # 2 z axis
    "#9aa3ad",  # 3 trajectory / unused
    "#e07b00",  # 4 target
    "#7b3fb5",  # 5 camera
    "#1d2430",  # 6 labels
    "#f0a3a3",  # 7 x axis, unused frame
    "#a9d8a9",  # 8 y axis, unused frame
    "#a8c7e6",  # 9 z axis, unused frame
)


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _num(value: float, digits: int = 2) -> str:
    return f"{value:.{digits}f}"


# ---- residual chart ----------------------------------------------------------------------------


def _nice_ceiling(value: float) -> float:
    if value <= 0 or not math.isfinite(value):
        return 1.0
    exponent = math.floor(math.log10(value))
    for step in (1.0, 2.0, 2.5, 5.0, 10.0):
        candidate = step * 10.0**exponent
        if candidate >= value:
            return candidate
    return 10.0 ** (exponent + 1)  # pragma: no cover - the loop always returns


def _finite(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def residual_chart(frames: Sequence[Mapping[str, Any]]) -> str:
    """Return an SVG bar chart of the reprojection RMSE per frame (one bar per frame).

    Args:
        frames: The result document's `frames` entries.

    Returns:
        SVG markup; every frame has one `<rect class="bar ...">` with a `<title>` (hover text)
        giving its value or the reason it was not used.
    """
    n = max(len(frames), 1)
    values = [_finite(f.get("reprojection_rmse_px")) for f in frames]
    pnp = [_finite(f.get("pnp_rms_px")) for f in frames]
    shown = [v for v in values if v is not None]
    top = _nice_ceiling(max([*shown, *(p for p in pnp if p is not None), 0.0]))
    median = float(np.median(shown)) if shown else 0.0
    plot_w = CHART_WIDTH - _CHART_LEFT - _CHART_RIGHT
    plot_h = CHART_HEIGHT - _CHART_TOP - _CHART_BOTTOM
    base_y = _CHART_TOP + plot_h
    slot = plot_w / n
    bar_w = max(slot * 0.72, 1.0)

    def y_of(value: float) -> float:
        return base_y - plot_h * min(value / top, 1.0)

    parts = [
        f'<svg viewBox="0 0 {CHART_WIDTH:.0f} {CHART_HEIGHT:.0f}" role="img" '
        'aria-label="reprojection RMSE per frame">'
    ]
    for k in range(5):
        tick = top * k / 4
        y = y_of(tick)
        parts.append(
            f'<line class="grid" x1="{_CHART_LEFT:.1f}" y1="{y:.1f}" x2="{CHART_WIDTH - _CHART_RIGHT:.1f}" '
            f'y2="{y:.1f}"/><text x="{_CHART_LEFT - 6:.1f}" y="{y + 4:.1f}" text-anchor="end">'
            f"{tick:.3g}</text>"
        )
    parts.append(
        f'<text x="12" y="{_CHART_TOP + plot_h / 2:.1f}" transform="rotate(-90 12 '
        f'{_CHART_TOP + plot_h / 2:.1f})" text-anchor="middle">RMSE (px)</text>'
    )
    label_step = max(1, math.ceil(n / 25))
    for k, frame in enumerate(frames):
        index = frame.get("index", k)
        x = _CHART_LEFT + k * slot + (slot - bar_w) / 2
        used = bool(frame.get("used", False))
        reason = frame.get("reason")
        value = values[k]
        parts.append(f'<g class="frame" data-frame="{_e(index)}">')
        if not used:
            title = f"frame {index}: not used — {reason or 'no reason given'}"
            parts.append(
                f'<rect class="band-unused" x="{_CHART_LEFT + k * slot:.2f}" y="{_CHART_TOP:.1f}" '
                f'width="{slot:.2f}" height="{plot_h:.1f}"/>'
                f'<rect class="bar unused" x="{x:.2f}" y="{base_y - 3:.1f}" width="{bar_w:.2f}" '
                f'height="3"><title>{_e(title)}</title></rect>'
                f'<text class="x-mark" x="{x + bar_w / 2:.2f}" y="{base_y - 8:.1f}" '
                f'text-anchor="middle">×<title>{_e(title)}</title></text>'
            )
        elif value is None:
            title = f"frame {index}: {frame.get('kind', 'pose')} frame, no corners to reproject"
            parts.append(
                f'<rect class="bar nodata" x="{x:.2f}" y="{base_y - 3:.1f}" width="{bar_w:.2f}" '
                f'height="3"><title>{_e(title)}</title></rect>'
            )
        else:
            high = median > 0 and value > HIGH_RESIDUAL_FACTOR * median
            title = f"frame {index}: RMSE {value:.3f} px"
            if pnp[k] is not None:
                title += f" (own PnP fit {pnp[k]:.3f} px)"
            if frame.get("n_corners"):
                title += f", {frame['n_corners']} corners"
            if reason:
                title += f"; note: {reason}"
            y = y_of(value)
            parts.append(
                f'<rect class="bar{" high" if high else ""}" x="{x:.2f}" y="{y:.2f}" '
                f'width="{bar_w:.2f}" height="{base_y - y:.2f}" data-rmse-px="{value:.6g}">'
                f"<title>{_e(title)}</title></rect>"
            )
            p = pnp[k]
            if p is not None:
                py = y_of(p)
                parts.append(
                    f'<line class="pnp" x1="{x:.2f}" y1="{py:.2f}" x2="{x + bar_w:.2f}" y2="{py:.2f}"/>'
                )
        if k % label_step == 0:
            parts.append(
                f'<text x="{x + bar_w / 2:.2f}" y="{base_y + 14:.1f}" text-anchor="middle">'
                f"{_e(index)}</text>"
            )
        parts.append("</g>")
    parts.append(
        f'<line class="axis" x1="{_CHART_LEFT:.1f}" y1="{base_y:.1f}" x2="{CHART_WIDTH - _CHART_RIGHT:.1f}" '
        f'y2="{base_y:.1f}"/><text x="{_CHART_LEFT + plot_w / 2:.1f}" y="{CHART_HEIGHT - 4:.1f}" '
        'text-anchor="middle">frame</text></svg>'
    )
    return "".join(parts)


# ---- image overlays ----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameOverlay:
    """What one image figure shows.

    Attributes:
        index: Frame index in the data set.
        image_path: The image file.
        detection: Detected corners.
        predicted: Corners predicted through the calibrated chain, pixels (N, 2), or None.
        rmse_px: RMSE between detected and predicted corners, pixels, or None.
        label: 'worst' or 'best'.
    """

    index: int
    image_path: Path
    detection: Detection
    predicted: Points2 | None
    rmse_px: float | None
    label: str


def predicted_corners(
    *,
    setup: Setup,
    camera: CameraModel,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Pose,
    object_points: Points3,
) -> Points2:
    """Project target corners through the calibrated chain (module docstring), (N, 2) pixels."""
    (g,) = chain_poses(setup, [base_T_flange])
    camera_T_target = mount.inverse() @ g.inverse() @ target_pose
    return camera.project_target(camera_T_target, object_points)


def _encode_image(path: Path, max_side_px: int) -> tuple[str, int, int] | None:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        logger.warning("report: cannot read image %s; left out", path)
        return None
    height, width = image.shape[:2]
    scale = min(1.0, max_side_px / max(width, height))
    if scale < 1.0:
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    ok, buffer = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:  # pragma: no cover - OpenCV encodes any 8-bit BGR image
        return None
    data = base64.b64encode(buffer.tobytes()).decode("ascii")
    return f"data:image/jpeg;base64,{data}", width, height


def image_figure(overlay: FrameOverlay, *, max_side_px: int = IMAGE_MAX_SIDE_PX) -> str | None:
    """Return a `<figure>` with the embedded image and the corner overlay, or None if unreadable."""
    encoded = _encode_image(overlay.image_path, max_side_px)
    if encoded is None:
        return None
    url, width, height = encoded
    r = max(width, height) / 150.0
    detected = np.asarray(overlay.detection.pixels) + 0.5
    circles = "".join(
        f"M{u - r:.2f} {v:.2f}a{r:.2f} {r:.2f} 0 1 0 {2 * r:.2f} 0a{r:.2f} {r:.2f} 0 1 0 {-2 * r:.2f} 0"
        for u, v in detected
    )
    parts = [
        f'<svg viewBox="0 0 {width} {height}" role="img" aria-label="frame {overlay.index}">',
        f'<image href="{url}" x="0" y="0" width="{width}" height="{height}" '
        'preserveAspectRatio="none"/>',
        f'<path class="det" d="{circles}" stroke-width="1.6" vector-effect="non-scaling-stroke"/>',
    ]
    if overlay.predicted is not None:
        predicted = np.asarray(overlay.predicted) + 0.5
        crosses = "".join(
            f"M{u - r:.2f} {v:.2f}H{u + r:.2f}M{u:.2f} {v - r:.2f}V{v + r:.2f}"
            for u, v in predicted
        )
        parts.append(
            f'<path class="pred" d="{crosses}" stroke-width="1.6" vector-effect="non-scaling-stroke"/>'
        )
        for (u, v), (pu, pv) in zip(detected, predicted, strict=True):
            parts.append(
                f'<line class="err" x1="{u:.2f}" y1="{v:.2f}" x2="{pu:.2f}" y2="{pv:.2f}" '
                f'data-dx="{pu - u:.3f}" data-dy="{pv - v:.3f}" stroke-width="1.2" '
                'vector-effect="non-scaling-stroke"/>'
            )
    parts.append("</svg>")
    rmse = "" if overlay.rmse_px is None else f" — RMSE {overlay.rmse_px:.3f} px"
    caption = (
        f'<figcaption><span class="tag {_e(overlay.label)}">{_e(overlay.label)}</span>'
        f"frame {overlay.index}{rmse}, {len(overlay.detection)} corners"
        f'<br><span class="muted">{_e(overlay.image_path.name)}</span></figcaption>'
    )
    rmse_attr = "" if overlay.rmse_px is None else f' data-rmse-px="{overlay.rmse_px:.9g}"'
    return (
        f'<figure class="frame-image" data-frame="{overlay.index}"{rmse_attr}>'
        + "".join(parts)
        + caption
        + "</figure>"
    )


# ---- 3D scene ----------------------------------------------------------------------------------


class _Scene:
    def __init__(self) -> None:
        self.segments: list[list[float]] = []
        self.labels: list[list[Any]] = []

    def line(self, a: Any, b: Any, color: int, width: float) -> None:
        self.segments.append(
            [*(round(float(v), 5) for v in a), *(round(float(v), 5) for v in b), color, width]
        )

    def axes(self, pose: Pose, length: float, width: float, *, faded: bool = False) -> None:
        origin = pose.translation
        for axis in range(3):
            tip = origin + pose.rotation[:, axis] * length
            self.line(origin, tip, axis + 7 if faded else axis, width)

    def polygon(self, points: Any, color: int, width: float) -> None:
        pts = list(points)
        for a, b in zip(pts, pts[1:] + pts[:1], strict=True):
            self.line(a, b, color, width)

    def label(self, point: Any, text: str, color: int = 6, dy_px: float = 0.0) -> None:
        self.labels.append([*(round(float(v), 5) for v in point), text, color, dy_px])


def _frustum(
    scene: _Scene, pose: Pose, depth: float, aspect: float, color: int, width: float
) -> None:
    half_w = depth * 0.5
    half_h = half_w / aspect
    corners = np.array(
        [
            [-half_w, -half_h, depth],
            [half_w, -half_h, depth],
            [half_w, half_h, depth],
            [-half_w, half_h, depth],
        ]
    )
    world = pose.apply(corners)
    for c in world:
        scene.line(pose.translation, c, color, width)
    scene.polygon(world, color, width)
    # A tick on the image's top edge (-y in the camera) shows which way is up.
    top = pose.apply(np.array([[0.0, -half_h * 1.4, depth]]))[0]
    scene.line(world[0], top, color, width)
    scene.line(world[1], top, color, width)


def scene_data(
    solution: ResultDocument,
    *,
    base_T_flange: Sequence[Pose],
    used: Sequence[bool],
    camera: CameraModel | None,
    board_outline: Points3 | None,
) -> dict[str, Any]:
    """Return the 3D view's data: segments and labels in the base frame, plus the framing.

    Args:
        solution: The result's setup, mount and target pose (none: the target is not drawn).
        base_T_flange: Flange poses of the frames to draw (may be empty).
        used: Parallel to `base_T_flange`: whether the frame reached the solver.
        camera: Intrinsics (for the frustum's aspect ratio), or None.
        board_outline: Target-frame corners of the board outline, metres, (4, 3), or None.
    """
    setup, mount, target_pose = solution.setup, solution.mount, solution.target_pose
    aspect = camera.width / camera.height if camera is not None else 4.0 / 3.0
    flange_points = [p.translation for p in base_T_flange]
    if setup is Setup.EYE_IN_HAND:
        cameras = [p @ mount for p, u in zip(base_T_flange, used, strict=True) if u]
        targets = [] if target_pose is None else [target_pose]
    else:
        cameras = [mount]
        targets = (
            []
            if target_pose is None
            else [p @ target_pose for p, u in zip(base_T_flange, used, strict=True) if u]
        )
    points = [np.zeros(3), *flange_points, *(c.translation for c in cameras)]
    points += [t.translation for t in targets]
    cloud = np.array(points)
    low, high = cloud.min(axis=0), cloud.max(axis=0)
    size = max(float(np.linalg.norm(high - low)), 0.2)
    scene = _Scene()
    scene.axes(Pose.identity(), 0.12 * size, 3.0)
    scene.label([0.0, 0.0, 0.0], "base")
    for k in range(3):
        scene.label(np.eye(3)[k] * 0.13 * size, "xyz"[k], k)
    for a, b in itertools.pairwise(flange_points):
        scene.line(a, b, 3, 0.8)
    for pose, is_used in zip(base_T_flange, used, strict=True):
        scene.axes(pose, 0.035 * size, 1.4, faded=not is_used)
    if flange_points:
        scene.label(flange_points[0], "flange 0")
    outline = board_outline if board_outline is not None else _default_outline(0.02 * size)
    for k, target in enumerate(targets):
        scene.polygon(target.apply(outline), 4, 2.0 if k == 0 else 1.0)
        if k == 0:
            scene.axes(target, 0.06 * size, 2.2)
            scene.label(target.translation, "target", 4)
    depth = (0.07 if setup is Setup.EYE_TO_HAND else 0.035) * size
    for k, cam in enumerate(cameras):
        _frustum(scene, cam, depth, aspect, 5, 2.0 if setup is Setup.EYE_TO_HAND else 1.2)
        if k == 0:
            if setup is Setup.EYE_TO_HAND:
                scene.axes(cam, 0.05 * size, 2.2)
            scene.label(cam.translation, "camera", 5, 16.0)
    center = (low + high) / 2.0
    return {
        "segments": scene.segments,
        "labels": scene.labels,
        "colors": list(COLORS),
        "center": [round(float(v), 5) for v in center],
        "radius": round(size / 2.0, 5),
    }


def _default_outline(half: float) -> Points3:
    return np.array(
        [[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]]
    )


def board_outline_from_points(object_points: Points3) -> Points3:
    """Rectangle around target-frame corners (the z = 0 plane), (4, 3)."""
    pts = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
    (x0, y0), (x1, y1) = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    return np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])


__all__ = [
    "COLORS",
    "FrameOverlay",
    "board_outline_from_points",
    "image_figure",
    "predicted_corners",
    "residual_chart",
    "scene_data",
]
