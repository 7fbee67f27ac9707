"""ChArUco target: a chessboard with ArUco markers in its white squares (OpenCV >= 4.7 layout).

Conventions:
    Target frame of OpenCV >= 4.7 (`cv2.aruco.CharucoBoard`): origin at the top-left outer
    corner of the board, x along the `cols` squares, y along the `rows` squares (down in the
    board image), z into the board. Corner ids are OpenCV's ChArUco corner ids: id k is the
    inner corner at column k mod (cols - 1), row k div (cols - 1), object point
    ((col + 1) * s, (row + 1) * s, 0). Boards printed by OpenCV before 4.6 with an even number
    of rows need `legacy_pattern=True` (it changes the square colours, not the corner ids).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, ClassVar

import cv2
import numpy as np

from handeye._types import Image, Points3
from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.targets import _aruco
from handeye.targets._common import check_count_pair, check_ids, check_length_m, fmt_m, to_gray
from handeye.targets.base import Detection, GridTarget
from handeye.units import mm_from_m

logger = logging.getLogger(__name__)

MIN_CORNERS = 6
"""Fewest ChArUco corners a detection needs to be usable for pose estimation."""

DEFAULT_DICTIONARY = "DICT_5X5_100"


@dataclass(frozen=True, slots=True, repr=False)
class Charuco(GridTarget):
    """A ChArUco board of `cols x rows` squares.

    Attributes:
        squares: (cols, rows) chessboard squares.
        square_size_m: Side of one chessboard square, metres.
        marker_size_m: Side of one ArUco marker (outer edge of its black border), metres.
        dictionary: OpenCV predefined dictionary name, e.g. "DICT_5X5_100".
        legacy_pattern: True for boards made by OpenCV before 4.6 (matters for even rows).
    """

    kind: ClassVar[str] = "charuco"
    grid_field: ClassVar[str] = "squares"
    squares: tuple[int, int]
    square_size_m: float
    marker_size_m: float
    dictionary: str = DEFAULT_DICTIONARY
    legacy_pattern: bool = False

    def __post_init__(self) -> None:
        cols, rows = check_count_pair(self.squares, name="charuco.squares", minimum=2)
        if (cols - 1) * (rows - 1) < MIN_CORNERS:
            msg = (
                f"charuco.squares: expected at least {MIN_CORNERS} inner corners "
                f"((cols-1)*(rows-1)), got {cols}x{rows} squares"
            )
            raise InvalidInputError(msg)
        object.__setattr__(self, "squares", (cols, rows))
        square = check_length_m(self.square_size_m, name="charuco.square_size_m")
        marker = check_length_m(self.marker_size_m, name="charuco.marker_size_m")
        if marker >= square:
            msg = (
                f"charuco.marker_size_m: expected less than square_size_m ({square:g} m), "
                f"got {marker:g} m"
            )
            raise InvalidInputError(msg)
        object.__setattr__(self, "square_size_m", square)
        object.__setattr__(self, "marker_size_m", marker)
        name = _aruco.canonical_dictionary(self.dictionary, where="charuco.dictionary")
        object.__setattr__(self, "dictionary", name)
        if not isinstance(self.legacy_pattern, bool | np.bool_):
            msg = f"charuco.legacy_pattern: expected true or false, got {self.legacy_pattern!r}"
            raise InvalidInputError(msg)
        object.__setattr__(self, "legacy_pattern", bool(self.legacy_pattern))
        n_markers = (cols * rows) // 2
        if n_markers > _aruco.dictionary_size(name):
            msg = (
                f"charuco.dictionary: {cols}x{rows} squares need {n_markers} markers, "
                f"{name} has only {_aruco.dictionary_size(name)}"
            )
            raise InvalidInputError(msg)

    @property
    def n_corners(self) -> int:
        """Number of inner chessboard corners, (cols - 1) * (rows - 1)."""
        return (self.cols - 1) * (self.rows - 1)

    @property
    def min_corners(self) -> int:
        """Fewest corners a detection needs (partial views are allowed)."""
        return MIN_CORNERS

    @property
    def size_m(self) -> tuple[float, float]:
        """Board width and height, metres."""
        return self.cols * self.square_size_m, self.rows * self.square_size_m

    def object_points(self, ids: Any) -> Points3:
        """Return ((col + 1) * s, (row + 1) * s, 0) for each corner id, metres, shape (N, 3)."""
        k = check_ids(ids, self.n_corners)
        s = self.square_size_m
        per_row = self.cols - 1
        return np.column_stack([(k % per_row + 1) * s, (k // per_row + 1) * s, np.zeros(len(k))])

    def cv_board(self) -> Any:
        """The equivalent `cv2.aruco.CharucoBoard` (a new object on every call)."""
        board = cv2.aruco.CharucoBoard(
            (self.cols, self.rows),
            self.square_size_m,
            self.marker_size_m,
            _aruco.get_dictionary(self.dictionary),
        )
        board.setLegacyPattern(self.legacy_pattern)
        return board

    def markers(self) -> tuple[tuple[int, float, float], ...]:
        """(marker id, x, y) of each marker's top-left corner (corner 0), metres."""
        board = self.cv_board()
        s, m = self.square_size_m, self.marker_size_m
        out = []
        for marker_id, corners in zip(board.getIds(), board.getObjPoints(), strict=True):
            col = int(np.floor(float(np.mean(corners[:, 0])) / s))
            row = int(np.floor(float(np.mean(corners[:, 1])) / s))
            out.append((int(marker_id), col * s + (s - m) / 2.0, row * s + (s - m) / 2.0))
        return tuple(out)

    def detect(self, image: Image) -> Detection:
        """Find the ChArUco corners (partial views allowed), refined to sub-pixel accuracy.

        Uses `cv2.aruco.CharucoDetector` with `tryRefineMarkers`, which recovers markers that
        failed to decode from the board layout.

        Args:
            image: 8-bit grey (H, W) or BGR/RGB (H, W, 3) image.

        Returns:
            The corners found, sorted by id, at least `min_corners` of them.

        Raises:
            TargetNotFoundError: If no markers, too few corners, or only collinear corners
                are found.
            InvalidInputError: If the image is not an 8-bit grey or colour array.
        """
        gray = to_gray(image)
        board = self.cv_board()
        charuco_params = cv2.aruco.CharucoParameters()
        charuco_params.tryRefineMarkers = True
        detector = cv2.aruco.CharucoDetector(
            board, charuco_params, _aruco.detector_parameters(subpixel=False)
        )
        corners, ids, _marker_corners, marker_ids = detector.detectBoard(gray)
        if marker_ids is None or len(marker_ids) == 0:
            msg = f"no ArUco markers of {self.dictionary} found (ChArUco {self.cols}x{self.rows})"
            raise TargetNotFoundError(msg)
        n = 0 if ids is None else len(ids)
        if n < self.min_corners:
            msg = (
                f"only {n} ChArUco corners found, need >= {self.min_corners} "
                f"({len(marker_ids)} markers seen)"
            )
            raise TargetNotFoundError(msg)
        ids_arr = np.asarray(ids).reshape(-1).astype(np.int64)
        if board.checkCharucoCornersCollinear(ids_arr.astype(np.int32).reshape(-1, 1)):
            msg = f"the {n} ChArUco corners found lie on one line, need corners from >= 2 rows"
            raise TargetNotFoundError(msg)
        pixels = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
        order = np.argsort(ids_arr, kind="stable")
        ids_arr, pixels = ids_arr[order], pixels[order]
        return Detection(ids_arr, pixels, self.object_points(ids_arr))

    def describe(self) -> str:
        """One line for people, e.g. 'ChArUco 12x9 squares, 60 mm squares, 45 mm markers'."""
        legacy = ", legacy pattern" if self.legacy_pattern else ""
        return (
            f"ChArUco {self.cols}x{self.rows} squares, {fmt_m(mm_from_m(self.square_size_m))} mm "
            f"squares, {fmt_m(mm_from_m(self.marker_size_m))} mm markers, {self.dictionary}{legacy}"
        )


__all__ = ["DEFAULT_DICTIONARY", "MIN_CORNERS", "Charuco"]
