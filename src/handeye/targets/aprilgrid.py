"""AprilGrid target: a grid of AprilTags (OpenCV `cv2.aruco.GridBoard` layout).

Conventions:
    Target frame of `cv2.aruco.GridBoard` (OpenCV >= 4.7): origin at the top-left corner of
    tag 0, x along the `cols` tags, y along the `rows` tags (down in the board image), z into
    the board. Tag t sits at column t mod cols, row t div cols; its top-left corner is at
    (col * (a + g), row * (a + g), 0) for tag size a and gap g. Corner id = 4 * t + c with c
    the index in OpenCV's marker corner order (0 top-left, 1 top-right, 2 bottom-right,
    3 bottom-left as drawn). This is not Kalibr's AprilGrid frame or numbering, and the grid
    has no black squares between the tags.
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
from handeye.targets._edges import refine_quad_corners
from handeye.targets.base import Detection, GridTarget
from handeye.units import mm_from_m

logger = logging.getLogger(__name__)

MIN_CORNERS = 8
"""Fewest corners (two tags) a detection needs to be usable for pose estimation."""

CORNER_OFFSETS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
"""Marker corners in OpenCV order, in units of the tag size from the tag's top-left corner."""

DEFAULT_FAMILY = "tag36h11"


@dataclass(frozen=True, slots=True, repr=False)
class AprilGrid(GridTarget):
    """A grid of `cols x rows` AprilTags with ids 0 .. cols * rows - 1 in row-major order.

    Attributes:
        tags: (cols, rows) tags.
        tag_size_m: Side of one tag (outer edge of its black border), metres.
        tag_spacing_m: Gap between adjacent tags, metres (not Kalibr's spacing ratio).
        family: AprilTag family, e.g. "tag36h11".
    """

    kind: ClassVar[str] = "aprilgrid"
    grid_field: ClassVar[str] = "tags"
    tags: tuple[int, int]
    tag_size_m: float
    tag_spacing_m: float
    family: str = DEFAULT_FAMILY

    def __post_init__(self) -> None:
        cols, rows = check_count_pair(self.tags, name="aprilgrid.tags", minimum=1)
        if cols * rows < 2:
            msg = f"aprilgrid.tags: expected at least 2 tags, got {cols}x{rows}"
            raise InvalidInputError(msg)
        object.__setattr__(self, "tags", (cols, rows))
        size = check_length_m(self.tag_size_m, name="aprilgrid.tag_size_m")
        gap = check_length_m(self.tag_spacing_m, name="aprilgrid.tag_spacing_m")
        object.__setattr__(self, "tag_size_m", size)
        object.__setattr__(self, "tag_spacing_m", gap)
        family = _aruco.canonical_family(self.family, where="aprilgrid.family")
        object.__setattr__(self, "family", family)
        available = _aruco.dictionary_size(self.dictionary)
        if cols * rows > available:
            msg = (
                f"aprilgrid.tags: {cols}x{rows} needs {cols * rows} tags, {family} has {available}"
            )
            raise InvalidInputError(msg)

    @property
    def n_tags(self) -> int:
        """Number of tags."""
        return self.cols * self.rows

    @property
    def n_corners(self) -> int:
        """Number of tag corners, 4 per tag."""
        return 4 * self.n_tags

    @property
    def min_corners(self) -> int:
        """Fewest corners a detection needs (partial views are allowed)."""
        return MIN_CORNERS

    @property
    def dictionary(self) -> str:
        """OpenCV dictionary of the family, e.g. "DICT_APRILTAG_36h11"."""
        return _aruco.APRILTAG_FAMILIES[self.family]

    @property
    def pitch_m(self) -> float:
        """Distance between the corners of adjacent tags, tag size plus gap, metres."""
        return self.tag_size_m + self.tag_spacing_m

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height from the first to the last tag edge, metres."""
        a, g = self.tag_size_m, self.tag_spacing_m
        return self.cols * a + (self.cols - 1) * g, self.rows * a + (self.rows - 1) * g

    def tag_origin(self, tag_id: int) -> tuple[float, float]:
        """Top-left corner (corner 0) of a tag, metres."""
        col, row = tag_id % self.cols, tag_id // self.cols
        return col * self.pitch_m, row * self.pitch_m

    def object_points(self, ids: Any) -> Points3:
        """Return the position of each corner id 4 * tag + c, metres, shape (N, 3)."""
        k = check_ids(ids, self.n_corners)
        tag, corner = k // 4, k % 4
        x = (tag % self.cols) * self.pitch_m + CORNER_OFFSETS[corner, 0] * self.tag_size_m
        y = (tag // self.cols) * self.pitch_m + CORNER_OFFSETS[corner, 1] * self.tag_size_m
        return np.column_stack([x, y, np.zeros(len(k))])

    def cv_board(self) -> Any:
        """The equivalent `cv2.aruco.GridBoard` (a new object on every call)."""
        return cv2.aruco.GridBoard(
            (self.cols, self.rows),
            self.tag_size_m,
            self.tag_spacing_m,
            _aruco.get_dictionary(self.dictionary),
        )

    def detect(self, image: Image) -> Detection:
        """Find the tag corners of this grid (partial views allowed), sub-pixel refined.

        Tags are detected with `cv2.aruco.ArucoDetector` (corner refinement by cornerSubPix),
        tags missed at first are recovered from the grid layout (`refineDetectedMarkers`) and
        tags of the family that do not belong to the grid are ignored.

        Args:
            image: 8-bit grey (H, W) or BGR/RGB (H, W, 3) image.

        Returns:
            The corners found, sorted by id, at least `min_corners` of them.

        Raises:
            TargetNotFoundError: If fewer than `min_corners` corners of the grid are found.
            InvalidInputError: If the image is not an 8-bit grey or colour array.
        """
        gray = to_gray(image)
        board = self.cv_board()
        detector = cv2.aruco.ArucoDetector(
            _aruco.get_dictionary(self.dictionary),
            _aruco.detector_parameters(subpixel=True),
            cv2.aruco.RefineParameters(),
        )
        corners, ids, rejected = detector.detectMarkers(gray)
        if ids is not None and len(ids) and len(rejected):
            corners, ids, rejected, _ = detector.refineDetectedMarkers(
                gray, board, corners, ids, rejected
            )
        tag_ids: list[int] = []
        tag_pixels: list[np.ndarray[Any, Any]] = []
        if ids is not None:
            for tag, quad in zip(np.asarray(ids).reshape(-1), corners, strict=True):
                if 0 <= int(tag) < self.n_tags and int(tag) not in tag_ids:
                    tag_ids.append(int(tag))
                    tag_pixels.append(np.asarray(quad, dtype=np.float64).reshape(4, 2))
        if not tag_ids:
            msg = f"no {self.family} tags of the AprilGrid {self.cols}x{self.rows} found"
            raise TargetNotFoundError(msg)
        if 4 * len(tag_ids) < self.min_corners:
            msg = (
                f"only {len(tag_ids)} AprilGrid tag(s) found ({4 * len(tag_ids)} corners), "
                f"need >= {self.min_corners} corners"
            )
            raise TargetNotFoundError(msg)
        order = np.argsort(tag_ids)
        tags = np.asarray(tag_ids, dtype=np.int64)[order]
        quads = refine_quad_corners(
            gray,
            np.stack([tag_pixels[i] for i in order]),
            cell_fraction=1.0 / (_aruco.marker_cells_count(self.dictionary)),
            clear_fraction=self.tag_spacing_m / self.tag_size_m,
        )
        ids_arr = (4 * tags[:, None] + np.arange(4)[None, :]).reshape(-1)
        pixels = quads.reshape(-1, 2)
        return Detection(ids_arr, pixels, self.object_points(ids_arr))

    def describe(self) -> str:
        """One line for people, e.g. 'AprilGrid 6x6 tag36h11 tags, 40 mm tags, 12 mm gaps'."""
        return (
            f"AprilGrid {self.cols}x{self.rows} {self.family} tags, "
            f"{fmt_m(mm_from_m(self.tag_size_m))} mm tags, "
            f"{fmt_m(mm_from_m(self.tag_spacing_m))} mm gaps"
        )


__all__ = ["DEFAULT_FAMILY", "MIN_CORNERS", "AprilGrid"]
