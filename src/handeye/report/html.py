"""One self-contained HTML calibration report from a `handeye.result/1` document.

The page works offline: style, script and images are inline (images as downscaled JPEG data
URLs), and a Content-Security-Policy forbids every network fetch. It shows the mount and the
verdict first, then the per-frame residual chart, the worst and best frames with detected and
predicted corners, an interactive 3D view of base, flange poses, camera(s) and target, the
pose-diversity diagnostics and the method comparison.

Every document string is HTML-escaped; JSON embedded in `<script>` has `<`, `>` and `&`
escaped, so no value can close the script element (`_sections.py`).

Conventions:
    The result document carries millimetres and degrees in its keys (`*_mm`, `*_deg`) and 4x4
    matrices in metres; the page shows millimetres and degrees. Roll/pitch/yaw are URDF's
    fixed-axis XYZ angles.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from handeye import __version__
from handeye._arrays import checked_integer
from handeye._types import Points3
from handeye.calibration.prepare import PreparedFrames, prepare_dataset
from handeye.camera import CameraModel
from handeye.data import Dataset
from handeye.errors import HandEyeError
from handeye.geometry import Pose
from handeye.io.exporters.kinematics import corrected_poses
from handeye.io.results import ResultDocument, parse_result, verdict_of
from handeye.report._assets import SCRIPT, STYLE
from handeye.report._figures import (
    FrameOverlay,
    board_outline_from_points,
    image_figure,
    predicted_corners,
    scene_data,
)
from handeye.report._sections import (
    diversity_section,
    escape,
    extra_section,
    header,
    images_section,
    methods_section,
    residual_section,
    scene_section,
    script_json,
    summary,
    verification_section,
    warnings_section,
)

logger = logging.getLogger(__name__)

CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'"
"""Content-Security-Policy of the page: nothing may be fetched, inline content only."""


# ---- data from the data set --------------------------------------------------------------------


def _overlays(
    prepared: PreparedFrames,
    *,
    dataset: Dataset | None,
    solution: ResultDocument,
    camera: CameraModel | None,
    max_images: int,
) -> list[FrameOverlay]:
    target = solution.target_pose
    poses = corrected_poses(
        solution.raw.get("robot_calibration"),
        prepared.robot,
        prepared.base_T_flange,
        prepared.joints_rad,
    )
    candidates = []
    for k, index in enumerate(prepared.indices):
        det = prepared.detections[k]
        if det is None:
            continue
        path = prepared.image_paths[k] if k < len(prepared.image_paths) else None
        if path is None and dataset is not None and dataset.frames[index].image is not None:
            path = dataset.image_path(index)
        if path is None:
            continue
        predicted = None
        rmse = None
        if camera is not None and target is not None:
            predicted = predicted_corners(
                setup=solution.setup,
                camera=camera,
                mount=solution.mount,
                target_pose=target,
                base_T_flange=poses[k],
                object_points=solution.target_scale * det.object_points,
            )
            # Per pixel coordinate, as the result document (`chain_reprojection_px`).
            rmse = float(np.sqrt(np.mean((predicted - det.pixels) ** 2)))
        candidates.append((index, Path(path), det, predicted, rmse))
    if max_images <= 0 or not candidates:
        return []
    ordered = sorted(candidates, key=lambda c: -1.0 if c[4] is None else c[4], reverse=True)
    n_worst = min(math.ceil(max_images / 2), len(ordered))
    n_best = min(max_images - n_worst, len(ordered) - n_worst)
    picked = [(c, "worst") for c in ordered[:n_worst]]
    picked += [(c, "best") for c in reversed(ordered[len(ordered) - n_best :])] if n_best else []
    return [
        FrameOverlay(
            index=c[0], image_path=c[1], detection=c[2], predicted=c[3], rmse_px=c[4], label=label
        )
        for c, label in picked
    ]


def _flange_poses(
    doc: Mapping[str, Any], dataset: Dataset | None, prepared: PreparedFrames | None
) -> tuple[list[Pose], list[bool]]:
    frames = [f for f in doc.get("frames") or [] if isinstance(f, Mapping)]
    if dataset is not None and len(dataset.frames) == len(frames):
        return [f.base_T_flange for f in dataset.frames], [bool(f.get("used")) for f in frames]
    if prepared is not None:
        return list(prepared.base_T_flange), [True] * prepared.n_used
    return [], []


def render_report(
    document: Mapping[str, Any],
    *,
    dataset: Dataset | None,
    prepared: PreparedFrames | None = None,
    max_images: int = 4,
) -> str:
    """Render a result document as one self-contained HTML page.

    Args:
        document: A `handeye.result/1` document (as `handeye solve --json` prints it).
        dataset: The data set it was solved from (for images and flange poses), or None.
        prepared: The solver inputs of that run (detections); when None and a data set is
            given, the data set's images are detected again.
        max_images: How many frames to show with their corner overlays (worst half first).

    Returns:
        The HTML text.

    Raises:
        InvalidInputError: If the document is not a result document, or `max_images` < 0.
    """
    checked_integer(max_images, where="max_images", expected="an integer >= 0", minimum=0)
    parsed = parse_result(document)
    setup, mount, target = parsed.setup, parsed.mount, parsed.target_pose
    frames = [f for f in document.get("frames") or [] if isinstance(f, Mapping)]
    image_note: str | None = None
    if dataset is not None and len(dataset.frames) != len(frames):
        image_note = (
            f"The data set has {len(dataset.frames)} frames but the result lists {len(frames)}; "
            "images and flange poses are left out."
        )
        dataset = None
    if prepared is not None and len(prepared.status) != len(frames):
        image_note = (
            f"The prepared frames cover {len(prepared.status)} frames but the result lists "
            f"{len(frames)}; images are left out."
        )
        prepared = None
    if prepared is None and dataset is not None and max_images > 0:
        try:
            prepared = prepare_dataset(dataset)
        except HandEyeError as err:
            image_note = f"Could not detect the target in the data set's images again: {err}"
    camera = parsed.camera if parsed.camera is not None else (prepared.camera if prepared else None)
    figures, image_note = _image_figures(
        prepared, dataset, parsed, camera=camera, max_images=max_images, note=image_note
    )
    flanges, used = _flange_poses(document, dataset, prepared)
    scene = scene_data(
        parsed,
        base_T_flange=flanges,
        used=used,
        camera=camera,
        board_outline=_board_outline(prepared, dataset),
    )
    scene_note = (
        None
        if flanges
        else "Flange poses unavailable (no data set): only the base and the solved poses are drawn."
    )
    body = "".join(
        [
            header(document, setup),
            summary(document, setup, mount, target),
            warnings_section(document),
            residual_section(document),
            images_section(figures, image_note),
            scene_section(scene, scene_note),
            verification_section(document),
            diversity_section(document),
            methods_section(document, setup),
            extra_section(document),
            f"<footer>Generated by handeye {escape(__version__)} from a {escape(document.get('format'))} "
            "document. Self-contained: works offline.</footer>",
        ]
    )
    title = f"Hand-eye calibration — {setup.value} — {verdict_of(document)[1]}"
    return _page(title, body)


def _image_figures(
    prepared: PreparedFrames | None,
    dataset: Dataset | None,
    parsed: ResultDocument,
    *,
    camera: CameraModel | None,
    max_images: int,
    note: str | None,
) -> tuple[list[str], str | None]:
    """The frames' image figures with their corner overlays, and the images section's note.

    The note stays `note` unless that is None and there is something to say.
    """
    figures: list[str] = []
    if prepared is not None:
        for overlay in _overlays(
            prepared, dataset=dataset, solution=parsed, camera=camera, max_images=max_images
        ):
            figure = image_figure(overlay)
            if figure is not None:
                figures.append(figure)
        if not figures and note is None:
            note = "None of the used frames has an image with detected corners."
    elif note is None:
        note = (
            "No data set available (the result names none, or it could not be read): "
            "images are not shown."
        )
    return figures, note


def _board_outline(prepared: PreparedFrames | None, dataset: Dataset | None) -> Points3 | None:
    """The target's outline for the 3-D scene (None: no target known)."""
    if prepared is not None and prepared.target is not None:
        return board_outline_from_points(
            prepared.target.object_points(np.arange(prepared.target.n_corners))
        )
    if dataset is not None and dataset.target is not None:
        return board_outline_from_points(
            dataset.target.object_points(np.arange(dataset.target.n_corners))
        )
    return None


def _page(title: str, body: str) -> str:
    """The self-contained HTML page around the report's body."""
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{escape(CSP)}">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{escape(title)}</title><style>{STYLE}</style></head>"
        '<body data-report-ready="0" data-report-errors="">'
        f"<main>{body}</main><script>{SCRIPT}</script></body></html>\n"
    )


def write_report(
    document: Mapping[str, Any],
    out: Path | str,
    *,
    dataset: Dataset | None,
    prepared: PreparedFrames | None = None,
    max_images: int = 4,
) -> Path:
    """Render the report (see `render_report`) and write it atomically to `out`.

    Returns:
        The path written.

    Raises:
        InvalidInputError: As `render_report`.
    """
    from handeye.files import atomic_write_text

    text = render_report(document, dataset=dataset, prepared=prepared, max_images=max_images)
    path = Path(out)
    atomic_write_text(path, text)
    logger.info("wrote report %s (%d bytes)", path, len(text.encode("utf-8")))
    return path


__all__ = ["CSP", "render_report", "script_json", "write_report"]
