"""Chessboard target: geometry, detection (pyramid pre-check, sub-pixel refinement), flips.

Detection runs OpenCV's classic detector on an image pyramid:

1. Quick rejection: `cv2.checkChessboard` (the test behind `CALIB_CB_FAST_CHECK`) runs from
   the coarsest pyramid level towards full resolution (never on a level whose longer side
   exceeds CHECK_MAX_SIDE_PX) and stops at the first level that passes. An image without a
   board fails every level and is rejected at a fraction of the cost of a detection.
2. `cv2.findChessboardCorners(ADAPTIVE_THRESH | NORMALIZE_IMAGE)` runs one level coarser
   than the level that passed, then at that level, then one finer: the board is usually found
   on a half-size copy, which is faster than full resolution.
3. Corners found on a reduced copy get a wide converging cornerSubPix pass there; if any
   corner cannot be confirmed (OpenCV's outer corners on small copies are sometimes pixels
   off) the board is detected again at full resolution. The final cornerSubPix pass runs at
   full resolution on a lightly smoothed copy with a window scaled to the corner spacing
   (see `_subpix`); on the Tabb and OpenCV sample images this lowers the calibration RMS
   below that of plain cornerSubPix.

On very large images the check never looks at full resolution, so a board whose squares are
smaller than about 10 px on the finest checked level (CHECK_MAX_SIDE_PX) is not found.

Conventions:
    Corner id k is at column k mod cols and row k div cols of the inner-corner grid, object
    point (col * s, row * s, 0) in metres, in the order `cv2.findChessboardCorners` returns.
    For a board with one odd and one even corner count that order is fixed by the square
    colours: id 0 is next to the board's black corner square, x runs along the `cols` corners.
    A board whose two corner counts have the same parity looks the same after a 180° turn
    (`symmetric`), so its numbering can start from either end; detections follow OpenCV's
    rule for even-by-even boards (corner 0 above the first corner of the last row in the
    image) and `flip_detection` renumbers a detection from the other end.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, ClassVar

import cv2
import numpy as np

from handeye._types import Image, Points2, Points3
from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.targets._common import check_count_pair, check_ids, check_length_m, fmt_m, to_gray
from handeye.targets._subpix import converge_x_corners, refine_x_corners
from handeye.targets.base import Detection, GridTarget
from handeye.units import mm_from_m

logger = logging.getLogger(__name__)

PYRAMID_MIN_SIDE_PX = 320
"""A coarser pyramid level is built only while its longer side stays at least this long."""

CHECK_MAX_SIDE_PX = 1600
"""The quick board check never runs on a pyramid level with a longer side above this."""

FIND_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
"""Flags of `cv2.findChessboardCorners` (the quick check runs separately)."""

LOW_CONTRAST_RANGE = 160
"""Grey-level spread (1st to 99th percentile) below which the quick check sees a stretched copy."""

MIN_CORNERS = 6
"""Fewest corners of a pre-detected chessboard view accepted for pose estimation."""


@dataclass(frozen=True, slots=True, repr=False)
class Chessboard(GridTarget):
    """A chessboard with `cols x rows` inner corners and square side `square_size_m`.

    Attributes:
        inner_corners: (cols, rows) inner corners; the board has (cols + 1) x (rows + 1)
            squares, the one outside corner 0 is black.
        square_size_m: Side of one square, metres.
    """

    kind: ClassVar[str] = "chessboard"
    grid_field: ClassVar[str] = "inner_corners"
    inner_corners: tuple[int, int]
    square_size_m: float

    def __post_init__(self) -> None:
        cols, rows = check_count_pair(
            self.inner_corners, name="chessboard.inner_corners", minimum=2
        )
        if cols * rows < 4:
            msg = f"chessboard.inner_corners: expected at least 4 corners, got {cols}x{rows}"
            raise InvalidInputError(msg)
        object.__setattr__(self, "inner_corners", (cols, rows))
        size = check_length_m(self.square_size_m, name="chessboard.square_size_m")
        object.__setattr__(self, "square_size_m", size)

    @property
    def n_corners(self) -> int:
        """Number of inner corners, cols * rows."""
        return self.cols * self.rows

    @property
    def min_corners(self) -> int:
        """Fewest corners accepted (detect() itself returns all corners or raises)."""
        return min(MIN_CORNERS, self.n_corners)

    @property
    def symmetric(self) -> bool:
        """True when the board looks the same after a 180° turn (corner counts of equal parity).

        Both even (e.g. 8x6) and both odd (e.g. 9x7) boards are symmetric; only one odd and one
        even count (e.g. 9x6) give an unambiguous numbering.
        """
        return (self.cols % 2) == (self.rows % 2)

    def object_points(self, ids: Any) -> Points3:
        """Return (col * s, row * s, 0) for each corner id, metres, shape (N, 3)."""
        k = check_ids(ids, self.n_corners)
        s = self.square_size_m
        return np.column_stack([(k % self.cols) * s, (k // self.cols) * s, np.zeros(len(k))])

    def flip_detection(self, detection: Detection) -> Detection:
        """Renumber a detection from the opposite end of the board: id k -> n - 1 - k.

        The pixels stay; ids and object points change. Meant for symmetric boards, whose
        numbering may start from either end (the solver decides which frames to flip).

        Raises:
            InvalidInputError: If an id of `detection` is outside 0 .. n_corners - 1.
        """
        ids = self.n_corners - 1 - check_ids(detection.ids, self.n_corners)
        return Detection(ids, detection.pixels, self.object_points(ids))

    def detect(self, image: Image) -> Detection:
        """Find all inner corners, refined to sub-pixel accuracy at full resolution.

        Args:
            image: 8-bit grey (H, W) or BGR/RGB (H, W, 3) image.

        Returns:
            All n_corners corners; pixels in OpenCV's convention ((0, 0) is the centre of the
            top-left pixel).

        Raises:
            TargetNotFoundError: If the board is not found (completely) in the image.
            InvalidInputError: If the image is not an 8-bit grey or colour array.
        """
        gray = to_gray(image)
        levels = _pyramid(gray)
        found = _find_corners(levels, self.inner_corners)
        if found is None:
            msg = f"no chessboard {self.cols}x{self.rows} found"
            raise TargetNotFoundError(msg)
        corners, level = found
        pixels, confirmed = _refine_up(levels, corners, level, self.inner_corners)
        if not confirmed:
            # Outer corners found on a reduced copy can be off by several pixels; redo the
            # detection at full resolution rather than return them.
            logger.debug(
                "chessboard %dx%d: level-%d corners not confirmed", *self.inner_corners, level
            )
            ok, full = cv2.findChessboardCorners(levels[0], self.inner_corners, flags=FIND_FLAGS)
            if not ok:
                msg = (
                    f"no chessboard {self.cols}x{self.rows} found at full resolution "
                    f"(a reduced copy gave corners that could not be confirmed)"
                )
                raise TargetNotFoundError(msg)
            pixels, _ = _refine_up(
                levels, np.asarray(full, dtype=np.float32), 0, self.inner_corners
            )
        if self.cols % 2 == 0 and self.rows % 2 == 0:
            pixels = _canonical_even_order(pixels, self.cols, self.rows)
        ids = np.arange(self.n_corners)
        return Detection(ids, pixels, self.object_points(ids))

    def describe(self) -> str:
        """One line for people, e.g. 'chessboard 9x6 inner corners, 25 mm squares'."""
        return (
            f"chessboard {self.cols}x{self.rows} inner corners, "
            f"{fmt_m(mm_from_m(self.square_size_m))} mm squares"
        )


def _pyramid(gray: Image) -> list[Image]:
    """Full-resolution image first, then exact 2x2 box-averaged halves."""
    levels = [gray]
    while max(levels[-1].shape) // 2 >= PYRAMID_MIN_SIDE_PX:
        top = levels[-1]
        h, w = (top.shape[0] // 2) * 2, (top.shape[1] // 2) * 2
        half = cv2.resize(top[:h, :w], (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        levels.append(np.asarray(half, dtype=np.uint8))
    return levels


def _stretched(gray: Image) -> Image:
    """Return a contrast-stretched copy when the image is dim or flat, else the image."""
    hist = cv2.calcHist([gray], [0], None, [256], [0, 256]).reshape(-1)
    cdf = np.cumsum(hist) / max(float(hist.sum()), 1.0)
    lo = int(np.searchsorted(cdf, 0.01))
    hi = int(np.searchsorted(cdf, 0.99))
    if hi - lo >= LOW_CONTRAST_RANGE or hi <= lo:
        return gray
    lut = np.clip((np.arange(256) - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)
    return np.asarray(cv2.LUT(gray, lut), dtype=np.uint8)


def _find_corners(
    levels: list[Image], pattern: tuple[int, int]
) -> tuple[np.ndarray[Any, Any], int] | None:
    """Quick check coarse to fine, then findChessboardCorners around the passing level."""
    finest_check = next(
        (k for k, lv in enumerate(levels) if max(lv.shape) <= CHECK_MAX_SIDE_PX), len(levels) - 1
    )
    passed = None
    for k in range(len(levels) - 1, finest_check - 1, -1):
        if cv2.checkChessboard(_stretched(levels[k]), pattern):
            passed = k
            break
    if passed is None:
        logger.debug("chessboard %dx%d: quick check failed on every level", *pattern)
        return None
    for j in (passed + 1, passed, passed - 1):
        if 0 <= j < len(levels):
            ok, corners = cv2.findChessboardCorners(levels[j], pattern, flags=FIND_FLAGS)
            if ok:
                logger.debug("chessboard %dx%d: check level %d, found on %d", *pattern, passed, j)
                return np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2), j
    logger.debug("chessboard %dx%d: check passed on level %d, detection failed", *pattern, passed)
    return None


def _spacing_px(corners: np.ndarray[Any, Any], pattern: tuple[int, int]) -> float:
    """Smallest distance between neighbouring corners along rows or columns, pixels."""
    grid = corners.reshape(pattern[1], pattern[0], 2).astype(np.float64)
    return float(min(np.linalg.norm(np.diff(grid, axis=a), axis=2).min() for a in (0, 1)))


def _refine_up(
    levels: list[Image], corners: np.ndarray[Any, Any], level: int, pattern: tuple[int, int]
) -> tuple[Points2, bool]:
    """Refine corners found on a pyramid level and map them to full resolution.

    Corners found on a reduced level first get a wide converging pass on that level (cheap),
    then the final pass at full resolution.

    Returns:
        The refined corners and whether every corner was confirmed by the converging pass.
    """
    c = corners.reshape(-1, 2).astype(np.float64)
    confirmed = True
    if level > 0:
        c, ok = converge_x_corners(levels[level], c, _spacing_px(c, pattern))
        confirmed = bool(np.all(ok))
        c = (c + 0.5) * float(2**level) - 0.5
    return refine_x_corners(levels[0], c, _spacing_px(c, pattern)), confirmed


def _canonical_even_order(pixels: Points2, cols: int, rows: int) -> Points2:
    """OpenCV's rule for even-by-even boards, re-applied to the refined corners.

    Corner 0 must not lie below the first corner of the last row; otherwise the numbering is
    reversed. Re-applying it at full resolution keeps the numbering of a board found on a
    coarser level equal to what full-resolution detection gives.
    """
    if pixels[(rows - 1) * cols, 1] - pixels[0, 1] < 0:
        return pixels[::-1].copy()
    return pixels


__all__ = ["Chessboard"]
