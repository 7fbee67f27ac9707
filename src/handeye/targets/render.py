"""Exact target images: board layout as black rectangles and area-coverage rasterisation.

Every target is drawn as a union of axis-aligned black rectangles on white (chessboard and
ChArUco squares, marker bit cells). Rasterisation is exact area coverage: a pixel's grey level
is 255 times the fraction of its area that is white, computed separably on the rectilinear
grid spanned by the rectangle edges. Edges need not fall on pixel boundaries, so any
`pixels_per_m` gives corners exactly where the mapping below puts them (up to 8-bit rounding).

Conventions:
    Texture pixel (u, v) uses OpenCV's pixel-centre convention: target-frame point (x, y, 0)
    lands at u = (x - origin_m[0]) * pixels_per_m - 0.5, v = (y - origin_m[1]) *
    pixels_per_m - 0.5, so u runs along target x and v along target y. The target frame is
    the one of the target's object points (see each target module).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye._types import FloatArray, Image, Points2
from handeye.errors import InvalidInputError
from handeye.targets import _aruco
from handeye.targets.aprilgrid import AprilGrid
from handeye.targets.base import Target
from handeye.targets.charuco import Charuco
from handeye.targets.chessboard import Chessboard

MAX_TEXTURE_PIXELS = 400_000_000
"""Largest texture (width * height) render_texture produces."""

_ROW_CHUNK_VALUES = 8_000_000
"""Float64 values per rasterisation strip (bounds the temporary memory to ~64 MB)."""


@dataclass(frozen=True, slots=True, eq=False)
class TargetTexture:
    """A grey image of a target and its placement in the target frame.

    Attributes:
        image: Grey uint8 image (H, W), read-only; white 255, black 0.
        pixels_per_m: Texture resolution, pixels per metre along both axes.
        origin_m: Target-frame (x, y) of the texture's top-left pixel corner, metres.

    Conventions:
        Target point (x, y, 0) is at texture pixel (u, v) = ((x - origin_m[0]) *
        pixels_per_m - 0.5, (y - origin_m[1]) * pixels_per_m - 0.5), OpenCV's pixel-centre
        convention; the whole image spans origin_m to origin_m + (W, H) / pixels_per_m.
    """

    image: Image
    pixels_per_m: float
    origin_m: tuple[float, float]

    def __post_init__(self) -> None:
        image = np.array(self.image, dtype=np.uint8, copy=True)
        if image.ndim != 2:
            msg = f"texture.image: expected a grey (H, W) image, got shape {image.shape}"
            raise InvalidInputError(msg)
        image.setflags(write=False)
        object.__setattr__(self, "image", image)
        ppm = float(self.pixels_per_m)
        if not (math.isfinite(ppm) and ppm > 0):
            msg = f"texture.pixels_per_m: expected a finite value > 0, got {self.pixels_per_m!r}"
            raise InvalidInputError(msg)
        object.__setattr__(self, "pixels_per_m", ppm)
        ox, oy = (float(v) for v in self.origin_m)
        object.__setattr__(self, "origin_m", (ox, oy))

    @property
    def width_px(self) -> int:
        """Image width, pixels."""
        return int(self.image.shape[1])

    @property
    def height_px(self) -> int:
        """Image height, pixels."""
        return int(self.image.shape[0])

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height covered by the image, metres."""
        return self.width_px / self.pixels_per_m, self.height_px / self.pixels_per_m

    def pixels_from_points(self, points: Any) -> Points2:
        """Texture pixel (u, v) of target-frame points (N, 2) or (N, 3) (z ignored), (N, 2)."""
        p = np.asarray(points, dtype=np.float64)
        p = p.reshape(-1, p.shape[-1]) if p.ndim else p.reshape(-1, 1)
        if p.shape[1] not in (2, 3):
            msg = f"points: expected shape (N, 2) or (N, 3), got {np.shape(points)}"
            raise InvalidInputError(msg)
        origin = np.asarray(self.origin_m)
        return np.asarray((p[:, :2] - origin) * self.pixels_per_m - 0.5, dtype=np.float64)


def target_extent_m(target: Target) -> tuple[float, float, float, float]:
    """Printed area of the target in its own frame: (x_min, y_min, x_max, y_max), metres."""
    extent, _ = board_rectangles(target)
    return extent


def board_rectangles(target: Target) -> tuple[tuple[float, float, float, float], FloatArray]:
    """Black rectangles of a target in its frame.

    Returns:
        The printed extent (x_min, y_min, x_max, y_max) and the black rectangles, rows
        (x0, y0, x1, y1), metres, shape (N, 4); everything else inside the extent is white.

    Raises:
        InvalidInputError: If the target type cannot be drawn.
    """
    if isinstance(target, Chessboard):
        return _chessboard_rects(target)
    if isinstance(target, Charuco):
        return _charuco_rects(target)
    if isinstance(target, AprilGrid):
        return _aprilgrid_rects(target)
    msg = (
        f"target: expected a Chessboard, Charuco or AprilGrid to draw, got {type(target).__name__}"
    )
    raise InvalidInputError(msg)


def _chessboard_rects(
    board: Chessboard,
) -> tuple[tuple[float, float, float, float], FloatArray]:
    s = board.square_size_m
    i, j = np.meshgrid(np.arange(board.cols + 1), np.arange(board.rows + 1), indexing="xy")
    black = ((i + j) % 2) == 0
    x0, y0 = (i[black] - 1) * s, (j[black] - 1) * s
    rects = np.column_stack([x0, y0, x0 + s, y0 + s]).astype(np.float64)
    return (-s, -s, board.cols * s, board.rows * s), rects


def _marker_rects(dictionary: str, marker_id: int, x0: float, y0: float, side: float) -> FloatArray:
    """Black cells of one marker, merged into horizontal runs, shape (N, 4)."""
    cells = _aruco.marker_cells(dictionary, marker_id)
    n = cells.shape[0]
    cell = side / n
    out = []
    for r in range(n):
        row = np.concatenate([[False], cells[r], [False]]).astype(np.int8)
        starts = np.flatnonzero(np.diff(row) == 1)
        ends = np.flatnonzero(np.diff(row) == -1)
        for a, b in zip(starts, ends, strict=True):
            out.append((x0 + a * cell, y0 + r * cell, x0 + b * cell, y0 + (r + 1) * cell))
    return np.asarray(out, dtype=np.float64).reshape(-1, 4)


def _charuco_rects(board: Charuco) -> tuple[tuple[float, float, float, float], FloatArray]:
    s, m = board.square_size_m, board.marker_size_m
    markers = board.markers()
    white = {(round((x - (s - m) / 2) / s), round((y - (s - m) / 2) / s)) for _, x, y in markers}
    squares = [
        (i * s, j * s, (i + 1) * s, (j + 1) * s)
        for j in range(board.rows)
        for i in range(board.cols)
        if (i, j) not in white
    ]
    parts = [np.asarray(squares, dtype=np.float64).reshape(-1, 4)]
    parts += [_marker_rects(board.dictionary, mid, x, y, m) for mid, x, y in markers]
    w, h = board.size_m
    return (0.0, 0.0, w, h), np.concatenate(parts, axis=0)


def _aprilgrid_rects(grid: AprilGrid) -> tuple[tuple[float, float, float, float], FloatArray]:
    parts = []
    for tag in range(grid.n_tags):
        x, y = grid.tag_origin(tag)
        parts.append(_marker_rects(grid.dictionary, tag, x, y, grid.tag_size_m))
    w, h = grid.size_m
    return (0.0, 0.0, w, h), np.concatenate(parts, axis=0)


def _coverage(edges_m: FloatArray, origin_m: float, pixels_per_m: float, n_px: int) -> Any:
    """Sparse (n_px, len(edges) - 1) matrix: area of pixel i inside interval c, in pixels."""
    from scipy import sparse  # 0.1 s to import; only rendering needs it

    e = (edges_m - origin_m) * pixels_per_m
    rows, cols, vals = [], [], []
    for c in range(len(e) - 1):
        a, b = e[c], e[c + 1]
        first, last = max(math.floor(a), 0), min(math.ceil(b), n_px)
        if last <= first:
            continue
        i = np.arange(first, last)
        v = np.clip(b - i, 0.0, 1.0) - np.clip(a - i, 0.0, 1.0)
        rows.append(i)
        cols.append(np.full(len(i), c))
        vals.append(v)
    if not rows:
        return sparse.csr_matrix((n_px, max(len(e) - 1, 0)))
    return sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n_px, len(e) - 1),
    )


def rasterize(
    rects_m: FloatArray,
    *,
    origin_m: tuple[float, float],
    pixels_per_m: float,
    width_px: int,
    height_px: int,
) -> Image:
    """Draw black rectangles on white by exact area coverage.

    Args:
        rects_m: Black rectangles (x0, y0, x1, y1), metres, shape (N, 4); may overlap.
        origin_m: (x, y) of the image's top-left pixel corner, metres.
        pixels_per_m: Resolution, pixels per metre.
        width_px: Image width, pixels.
        height_px: Image height, pixels.

    Returns:
        Grey uint8 image (height_px, width_px).
    """
    rects = np.asarray(rects_m, dtype=np.float64).reshape(-1, 4)
    image = np.full((height_px, width_px), 255, dtype=np.uint8)
    if len(rects) == 0:
        return image
    xs = np.unique(np.concatenate([rects[:, 0], rects[:, 2]]))
    ys = np.unique(np.concatenate([rects[:, 1], rects[:, 3]]))
    cells = np.zeros((len(ys) - 1, len(xs) - 1), dtype=np.float64)
    ix0, ix1 = np.searchsorted(xs, rects[:, 0]), np.searchsorted(xs, rects[:, 2])
    iy0, iy1 = np.searchsorted(ys, rects[:, 1]), np.searchsorted(ys, rects[:, 3])
    for a, b, c, d in zip(iy0, iy1, ix0, ix1, strict=True):
        cells[a:b, c:d] = 1.0
    cover_x = _coverage(xs, origin_m[0], pixels_per_m, width_px)
    cover_y = _coverage(ys, origin_m[1], pixels_per_m, height_px)
    # dark[v, u] = sum_rc cover_y[v, r] * cells[r, c] * cover_x[u, c]
    rows_dark = np.asarray((cover_x @ cells.T).T)  # (n_cells_y, width)
    chunk = max(1, _ROW_CHUNK_VALUES // max(width_px, 1))
    for start in range(0, height_px, chunk):
        stop = min(start + chunk, height_px)
        dark = np.asarray(cover_y[start:stop] @ rows_dark)
        image[start:stop] = np.rint(255.0 * (1.0 - np.clip(dark, 0.0, 1.0))).astype(np.uint8)
    return image


def render_texture(target: Target, *, pixels_per_m: float, margin_m: float = 0.0) -> TargetTexture:
    """Render a target as a grey texture with u along target x and v along target y.

    Args:
        target: Chessboard, Charuco or AprilGrid.
        pixels_per_m: Texture resolution, pixels per metre (e.g. 10000 for 0.1 mm pixels).
        margin_m: White border added around the printed area, metres. Detectors need a
            white quiet zone around a chessboard or the outer tags (about one square or one
            tag bit cell); a margin of 0 leaves it to whoever places the texture.

    Returns:
        The texture and its placement (see TargetTexture for the exact pixel mapping).

    Raises:
        InvalidInputError: If pixels_per_m or margin_m is invalid, or the texture would have
            more than MAX_TEXTURE_PIXELS pixels.
    """
    ppm = _check_positive(pixels_per_m, "pixels_per_m")
    margin = float(margin_m)
    if not (math.isfinite(margin) and margin >= 0.0):
        msg = f"margin_m: expected a finite length >= 0 m, got {margin_m!r}"
        raise InvalidInputError(msg)
    (x0, y0, x1, y1), rects = board_rectangles(target)
    origin = (x0 - margin, y0 - margin)
    width = max(1, math.ceil((x1 - x0 + 2 * margin) * ppm - 1e-6))
    height = max(1, math.ceil((y1 - y0 + 2 * margin) * ppm - 1e-6))
    if width * height > MAX_TEXTURE_PIXELS:
        msg = (
            f"pixels_per_m: a {width}x{height} texture exceeds {MAX_TEXTURE_PIXELS} pixels, "
            f"got pixels_per_m={ppm:g}"
        )
        raise InvalidInputError(msg)
    image = rasterize(rects, origin_m=origin, pixels_per_m=ppm, width_px=width, height_px=height)
    return TargetTexture(image, ppm, origin)


def _check_positive(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (math.isfinite(v) and v > 0.0):
        msg = f"{name}: expected a finite number > 0, got {value!r}"
        raise InvalidInputError(msg)
    return v


__all__ = [
    "MAX_TEXTURE_PIXELS",
    "TargetTexture",
    "board_rectangles",
    "rasterize",
    "render_texture",
    "target_extent_m",
]
