"""Which chessboard layout a data set's pre-detected corners show.

A chessboard corner's id k sits at column k mod cols, row k div cols, so the number of columns
alone decides where each id lies on the board. Given the wrong `inner_corners`, the ids of
pre-detected corners either exceed the board or land on the wrong squares. Each candidate
column count is a hypothesis about the same data: the corners of a frame, undistorted, lie on
a plane, so a homography maps the candidate's grid onto them up to the detector's noise when
the candidate is right, and tens of pixels off when it is not. `probe_corner_layout` fits
the column counts near the given ones (`NEAR`) to a few frames and compares the fits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from handeye.camera import CameraModel
from handeye.targets import Chessboard

PROBE_FRAMES = 4
"""Frames fitted (those with the most corners)."""

MIN_POINTS = 12
"""Corners a frame needs to be probed: a homography has 8 parameters, so a layout is tested
only by a frame with well more residuals than that (with 5 corners any layout fits)."""

NEAR = 3
"""Column counts tried: within this of the given columns or of the given rows (a board given
one or two corners short, or its two counts the other way round)."""

FAR_BETTER = 4.0
"""Another layout is named when its fit is this many times better than the given one's (or
when the given one cannot hold the ids) and this many times better than every other."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CornerLayoutProbe:
    """What the corners show.

    Attributes:
        given: The data set's (cols, rows).
        found: The layout the corners fit best, (cols, rows), or None when none fits.
        found_rms_px: Its homography residual, pixels (RMS over the probed corners).
        given_rms_px: The given layout's, or None when its ids exceed the given board.
        runner_up_rms_px: The best other column count's.
        top_id: The largest id probed.
        n_frames: Frames probed.
    """

    given: tuple[int, int]
    found: tuple[int, int] | None
    found_rms_px: float
    given_rms_px: float | None
    runner_up_rms_px: float
    top_id: int = 0
    n_frames: int = 0

    @property
    def mismatch(self) -> bool:
        """True when the corners clearly show another layout than the given one."""
        if self.found is None or self.found == self.given:
            return False
        clear = FAR_BETTER * self.found_rms_px < self.runner_up_rms_px
        if self.given_rms_px is None:
            return clear
        return clear and FAR_BETTER * self.found_rms_px < self.given_rms_px


def _residual_sq(grid: np.ndarray, points: np.ndarray) -> float | None:
    """Sum of squared homography residuals (in `points`' units), None if degenerate."""
    if len(np.unique(grid[:, 0])) < 2 or len(np.unique(grid[:, 1])) < 2 or len(grid) < 5:
        return None
    h, _ = cv2.findHomography(grid, points, 0)
    if h is None:
        return None
    mapped = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), h).reshape(-1, 2)
    return float(np.sum((mapped - points) ** 2))


def _fit(cols: int, frames: Sequence[tuple[np.ndarray, np.ndarray]]) -> float:
    """RMS homography residual of the column count over the frames (inf if degenerate)."""
    total, count = 0.0, 0
    for ids, points in frames:
        grid = np.stack([ids % cols, ids // cols], axis=1).astype(np.float64)
        sq = _residual_sq(grid, points)
        if sq is None:
            return math.inf
        total, count = total + sq, count + len(ids)
    return math.sqrt(total / count) if count else math.inf


def probe_corner_layout(
    target: Chessboard,
    corners: Sequence[tuple[Sequence[int], Sequence[Sequence[float]]]],
    camera: CameraModel | None,
) -> CornerLayoutProbe:
    """Fit the column counts near the given ones to the fullest frames (module docstring).

    Args:
        target: The data set's chessboard.
        corners: Each corner frame's ids and pixels, as given.
        camera: The data set's camera (its distortion removed before fitting), or None.
    """
    full = [f for f in corners if len(f[0]) >= MIN_POINTS]
    chosen = sorted(full, key=lambda f: -len(f[0]))[:PROBE_FRAMES]
    frames = []
    for ids, pixels in chosen:
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if camera is not None:  # undistorted, back in pixels so residuals stay in pixels
            norm = camera.undistort_points(px)
            px = norm * np.array([camera.K[0, 0], camera.K[1, 1]]) + camera.K[:2, 2]
        frames.append((np.asarray(ids, dtype=np.int64).reshape(-1), px))
    top = max((int(ids.max()) for ids, _ in frames if len(ids)), default=0)
    tried = {
        c
        for centre in (target.cols, target.rows)
        for c in range(centre - NEAR, centre + NEAR + 1)
        if 2 <= c <= top
    }
    fits = {c: _fit(c, frames) for c in sorted(tried)}
    given = (target.cols, target.rows)
    given_rms = _fit(target.cols, frames) if top < target.n_corners else None
    best = min(fits, key=lambda c: fits[c], default=None)
    if best is None or not math.isfinite(fits[best]):
        return CornerLayoutProbe(
            given=given,
            found=None,
            found_rms_px=math.inf,
            given_rms_px=given_rms,
            runner_up_rms_px=math.inf,
            top_id=top,
            n_frames=len(frames),
        )
    rows = max(target.rows if best == target.cols else 0, top // best + 1)
    others = [v for c, v in fits.items() if c != best]
    return CornerLayoutProbe(
        given=given,
        found=(best, rows),
        found_rms_px=fits[best],
        given_rms_px=given_rms,
        runner_up_rms_px=min(others, default=math.inf),
        top_id=top,
        n_frames=len(frames),
    )


__all__ = ["CornerLayoutProbe", "probe_corner_layout"]
