"""Sub-pixel refinement of X-corners (chessboard and ChArUco corners) with cornerSubPix.

cornerSubPix is biased on very sharp edges (up to ~0.1 px) and cannot pull in a starting
point that is further off than its window. `converge_x_corners` is a wide first pass that
also reports the corners it could not confirm; `refine_x_corners` is the final pass, with a
window scaled to the corner spacing, on a lightly smoothed copy of the image.

The window fraction and smoothing were chosen on the real Tabb and OpenCV sample images
(lowest calibration RMS: 0.173 px and 0.193 px against 0.195 px and 0.200 px for plain
cornerSubPix with an 11 x 11 window) and on rendered views (about 0.03 px RMS on sharp
views).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from handeye._types import Image, Points2

CONVERGE_WINDOW_FRACTION = 0.45
"""Half-window of the converging pass as a fraction of the corner spacing."""

CONVERGE_MAX_HALF_WINDOW_PX = 16

SUBPIX_WINDOW_FRACTION = 0.35
"""Half-window of the final pass as a fraction of the corner spacing (at most 0.45 of it)."""

SUBPIX_MIN_HALF_WINDOW_PX = 5
SUBPIX_MAX_HALF_WINDOW_PX = 10

SUBPIX_SMOOTH_SIGMA_PX = 1.0
"""Gaussian smoothing (pixels) of the image before the final pass."""

SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.001)
CONVERGE_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 15, 0.02)

MIN_RELATIVE_STRENGTH = 0.1
"""A corner whose structure-tensor minimum eigenvalue is below this fraction of the median over
all corners is not confirmed (it sits on an edge or in a flat area)."""

RESET_SHIFT_PX = 1e-4
"""cornerSubPix returns the start point unchanged when it would leave its window."""

BoolArray = np.ndarray[Any, np.dtype[np.bool_]]


def fine_half_window(spacing_px: float, *, max_half_window_px: float | None = None) -> int:
    """Half-window of the final pass for a given corner spacing, pixels."""
    fine = int(
        np.clip(
            SUBPIX_WINDOW_FRACTION * spacing_px,
            SUBPIX_MIN_HALF_WINDOW_PX,
            SUBPIX_MAX_HALF_WINDOW_PX,
        )
    )
    fine = min(fine, int(0.45 * spacing_px))
    if max_half_window_px is not None:
        fine = min(fine, int(max_half_window_px))
    return max(2, fine)


def _roi(gray: Image, c: np.ndarray[Any, Any], pad: int) -> tuple[Image, np.ndarray[Any, Any]]:
    h, w = gray.shape
    x0 = int(max(0, np.floor(c[..., 0].min()) - pad))
    y0 = int(max(0, np.floor(c[..., 1].min()) - pad))
    x1 = int(min(w, np.ceil(c[..., 0].max()) + pad + 1))
    y1 = int(min(h, np.ceil(c[..., 1].max()) + pad + 1))
    return np.ascontiguousarray(gray[y0:y1, x0:x1]), np.array([x0, y0], dtype=np.float32)


def converge_x_corners(gray: Image, corners: Any, spacing_px: float) -> tuple[Points2, BoolArray]:
    """Wide cornerSubPix pass for starting points that may be off by pixels.

    Args:
        gray: 8-bit grey image (H, W) the corners refer to.
        corners: Starting corners, pixels, shape (N, 2).
        spacing_px: Smallest distance between neighbouring corners, pixels.

    Returns:
        Corners, pixels, shape (N, 2), and a mask (N,) of confirmed corners: False where
        cornerSubPix gave up (start point too far off) or the corner is weak.
    """
    c = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
    wide = int(np.clip(CONVERGE_WINDOW_FRACTION * spacing_px, 2, CONVERGE_MAX_HALF_WINDOW_PX))
    roi, offset = _roi(gray, c, wide + 2)
    local = cv2.cornerSubPix(roi, c - offset, (wide, wide), (-1, -1), CONVERGE_CRITERIA)
    moved = np.linalg.norm((local + offset - c).reshape(-1, 2), axis=1)
    strength = _min_eigenvalues(
        roi, np.asarray(local, dtype=np.float64).reshape(-1, 2), max(2, wide // 2)
    )
    median = float(np.median(strength))
    confirmed = (moved > RESET_SHIFT_PX) & (strength >= MIN_RELATIVE_STRENGTH * median)
    return np.asarray(local + offset, dtype=np.float64).reshape(-1, 2), confirmed


def refine_x_corners(
    gray: Image, corners: Any, spacing_px: float, *, max_half_window_px: float | None = None
) -> Points2:
    """Final sub-pixel pass on a lightly smoothed copy, window scaled to the corner spacing.

    Args:
        gray: 8-bit grey image (H, W).
        corners: Corners within about a pixel of the truth, pixels, shape (N, 2).
        spacing_px: Smallest distance between neighbouring corners, pixels.
        max_half_window_px: Upper bound on the half-window (e.g. to keep ChArUco markers
            out of it).

    Returns:
        Refined corners, pixels, shape (N, 2).
    """
    c = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
    fine = fine_half_window(spacing_px, max_half_window_px=max_half_window_px)
    roi, offset = _roi(gray, c, fine + 4 * int(np.ceil(SUBPIX_SMOOTH_SIGMA_PX)) + 2)
    smooth = cv2.GaussianBlur(roi, (0, 0), SUBPIX_SMOOTH_SIGMA_PX)
    local = cv2.cornerSubPix(smooth, c - offset, (fine, fine), (-1, -1), SUBPIX_CRITERIA)
    return np.asarray(local + offset, dtype=np.float64).reshape(-1, 2)


def _min_eigenvalues(image: Image, points: Points2, half: int) -> np.ndarray[Any, Any]:
    """Smallest eigenvalue of the gradient structure tensor in a window around each point."""
    h, w = image.shape
    centre = np.rint(points).astype(np.int64)
    offsets = np.arange(-half - 1, half + 2)
    ys = np.clip(centre[:, 1, None] + offsets, 0, h - 1)  # (N, 2 half + 3)
    xs = np.clip(centre[:, 0, None] + offsets, 0, w - 1)
    patch = image[ys[:, :, None], xs[:, None, :]].astype(np.float64)
    px = 0.5 * (patch[:, 1:-1, 2:] - patch[:, 1:-1, :-2])
    py = 0.5 * (patch[:, 2:, 1:-1] - patch[:, :-2, 1:-1])
    sxx, syy, sxy = (px * px).sum((1, 2)), (py * py).sum((1, 2)), (px * py).sum((1, 2))
    return np.asarray(0.5 * (sxx + syy) - np.hypot(0.5 * (sxx - syy), sxy), dtype=np.float64)


__all__ = ["converge_x_corners", "fine_half_window", "refine_x_corners"]
