"""Sub-pixel marker corners from straight-edge fits (unbiased under blur, unlike cornerSubPix).

OpenCV's marker corner refinements are biased for the convex corner of a black square:
cornerSubPix pulls it inwards by ~0.1 px on sharp images and by ~0.3 px at 1 px blur; the
AprilTag and contour methods are off by up to a pixel. Here each side of a marker's black
border is located at many points along its length, a line is fitted to those points, and
adjacent lines are intersected.

Each edge point is found by the integral (area) method: along the outward normal, intensity
is normalised between the dark level (centre of the border cell row) and the bright level
(centre of the white gap), and the edge position is the window end minus the integral of the
normalised profile. For an area-sampled step edge this is exact; symmetric blur leaves it
unchanged.

Conventions:
    Quad corners in OpenCV's marker order (clockwise in the image, y down), pixels with
    (0, 0) at the centre of the top-left pixel.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from handeye._types import FloatArray, Image

SIDE_RANGE = (0.12, 0.88)
"""Part of each side (fractions of its length) sampled; the ends are disturbed by the corners."""

MIN_HALF_WINDOW_PX = 0.9
MAX_HALF_WINDOW_PX = 6.0
PROFILE_SAMPLES = 25
"""Samples across the edge within the integration window."""

MIN_CONTRAST = 25.0
"""Least grey-level difference between the dark and bright levels of a usable side."""

MAX_SHIFT_CELLS = 0.75
"""A refined corner further than this (in border cells) from its start is rejected."""

ITERATIONS = 3

_REMAP_WIDTH = 4096
"""Row length of the sample maps (cv2.remap limits map sides to 32767)."""


def _sample(gray32: np.ndarray[Any, Any], points: FloatArray) -> FloatArray:
    """Bilinear samples at points (..., 2) (pixel-centre coordinates)."""
    flat = points.reshape(-1, 2).astype(np.float32)
    n = len(flat)
    width = _REMAP_WIDTH
    padded = np.zeros((-(-n // width) * width, 2), dtype=np.float32)
    padded[:n] = flat
    grid = padded.reshape(-1, width, 2)
    values = cv2.remap(
        gray32,
        np.ascontiguousarray(grid[..., 0]),
        np.ascontiguousarray(grid[..., 1]),
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return np.asarray(values, dtype=np.float64).reshape(-1)[:n].reshape(points.shape[:-1])


def refine_quad_corners(
    gray: Image, quads: FloatArray, *, cell_fraction: float, clear_fraction: float
) -> FloatArray:
    """Refine marker corners by fitting lines to the outer edges of their black borders.

    Args:
        gray: 8-bit grey image (H, W).
        quads: Initial marker corners, shape (M, 4, 2), OpenCV marker order.
        cell_fraction: Border width as a fraction of the marker side (1 / (bits + 2)).
        clear_fraction: Width of the white zone outside the marker as a fraction of its side.

    Returns:
        Refined corners, shape (M, 4, 2); a corner whose fit fails or moves too far keeps
        its initial value.
    """
    q = np.asarray(quads, dtype=np.float64).reshape(-1, 4, 2)
    if len(q) == 0:
        return q.copy()
    gray32 = np.asarray(gray, dtype=np.float32)
    p0 = q
    p1 = np.roll(q, -1, axis=1)
    side = p1 - p0
    length = np.linalg.norm(side, axis=2)  # (M, 4)
    tangent = side / np.maximum(length, 1e-9)[..., None]
    normal = np.stack([tangent[..., 1], -tangent[..., 0]], axis=-1)  # outward for clockwise
    mean_side = length.mean(axis=1, keepdims=True)  # (M, 1)
    cell = cell_fraction * mean_side
    clear = clear_fraction * mean_side
    half = np.clip(0.5 * np.minimum(cell, clear), MIN_HALF_WINDOW_PX, MAX_HALF_WINDOW_PX)

    n_along = int(np.clip(np.max(length) * (SIDE_RANGE[1] - SIDE_RANGE[0]) / 1.5, 6, 48))
    s = np.linspace(SIDE_RANGE[0], SIDE_RANGE[1], n_along)
    base = p0[:, :, None, :] + s[None, None, :, None] * side[:, :, None, :]  # (M, 4, S, 2)
    nrm = normal[:, :, None, :]

    dark_pts = base - nrm * (0.5 * cell)[:, :, None, None]
    bright_pts = base + nrm * (0.5 * np.minimum(cell, clear))[:, :, None, None]
    dark = np.median(_sample(gray32, dark_pts), axis=2)  # (M, 4)
    bright = np.median(_sample(gray32, bright_pts), axis=2)
    contrast = bright - dark
    usable = contrast >= MIN_CONTRAST

    t = np.linspace(-1.0, 1.0, PROFILE_SAMPLES)
    h = half[:, :, None, None]  # (M, 1, 1, 1)
    offset = np.zeros(base.shape[:-1])  # (M, 4, S)
    safe_contrast = np.where(usable, contrast, 1.0)[:, :, None, None]
    for _ in range(ITERATIONS):
        d = offset[..., None] + h * t  # (M, 4, S, P)
        pts = base[:, :, :, None, :] + nrm[:, :, :, None, :] * d[..., None]
        values = _sample(gray32, pts)
        level = np.clip((values - dark[:, :, None, None]) / safe_contrast, 0.0, 1.0)
        trapezoid = level.sum(axis=-1) - 0.5 * (level[..., 0] + level[..., -1])
        integral = trapezoid * (2.0 * h[..., 0] / (PROFILE_SAMPLES - 1))
        offset = np.clip(offset + h[..., 0] - integral, -2.0 * h[..., 0], 2.0 * h[..., 0])

    edge = base + nrm * offset[..., None]  # (M, 4, S, 2)
    lines = np.full((len(q), 4, 3), np.nan)  # a x + b y = c with (a, b) unit normal
    for m in range(len(q)):
        for k in range(4):
            if usable[m, k]:
                lines[m, k] = _fit_line(edge[m, k])
    out = q.copy()
    for m in range(len(q)):
        for k in range(4):
            corner = _intersect(lines[m, (k - 1) % 4], lines[m, k])
            if corner is None:
                continue
            if np.linalg.norm(corner - q[m, k]) <= MAX_SHIFT_CELLS * cell[m, 0]:
                out[m, k] = corner
    return out


def _fit_line(points: FloatArray) -> FloatArray:
    """Total-least-squares line (a, b, c), a x + b y = c, with one outlier-rejection pass."""
    pts = points
    for _ in range(2):
        centre = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
        normal = vt[1]
        resid = (points - centre) @ normal
        mad = float(np.median(np.abs(resid - np.median(resid)))) * 1.4826
        keep = np.abs(resid) <= max(3.0 * mad, 0.05)
        if keep.sum() < 3:
            break
        pts = points[keep]
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
    normal = vt[1]
    return np.array([normal[0], normal[1], float(normal @ centre)])


def _intersect(l1: FloatArray, l2: FloatArray) -> FloatArray | None:
    if not (np.all(np.isfinite(l1)) and np.all(np.isfinite(l2))):
        return None
    a = np.array([l1[:2], l2[:2]])
    det = float(np.linalg.det(a))
    if abs(det) < 1e-6:
        return None
    return np.asarray(np.linalg.solve(a, np.array([l1[2], l2[2]])), dtype=np.float64)


__all__ = ["refine_quad_corners"]
