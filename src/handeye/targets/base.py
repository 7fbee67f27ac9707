"""Target interface and the detection value every detector returns."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from handeye._arrays import readonly
from handeye._types import Image, IntArray, Points2, Points3
from handeye.errors import InvalidInputError


@dataclass(frozen=True, slots=True, eq=False)
class Detection:
    """Target corners found in one image (or given pre-detected).

    Attributes:
        ids: Corner ids in the target's numbering, shape (N,), unique.
        pixels: Sub-pixel corner positions, pixels, shape (N, 2).
        object_points: The same corners in the target frame, metres, shape (N, 3).
    """

    ids: IntArray
    pixels: Points2
    object_points: Points3

    def __post_init__(self) -> None:
        ids = np.asarray(self.ids).reshape(-1)
        pixels = np.asarray(self.pixels, dtype=np.float64).reshape(-1, 2)
        points = np.asarray(self.object_points, dtype=np.float64).reshape(-1, 3)
        if not (len(ids) == len(pixels) == len(points)):
            msg = (
                f"detection: expected equal counts of ids, pixels and object points, got "
                f"{len(ids)}, {len(pixels)}, {len(points)}"
            )
            raise InvalidInputError(msg)
        if len(np.unique(ids)) != len(ids):
            values, counts = np.unique(ids, return_counts=True)
            msg = f"detection: expected unique corner ids, got duplicates {values[counts > 1].tolist()}"
            raise InvalidInputError(msg)
        if not (np.all(np.isfinite(pixels)) and np.all(np.isfinite(points))):
            msg = "detection: expected finite pixels and object points, got NaN or inf"
            raise InvalidInputError(msg)
        object.__setattr__(self, "ids", readonly(ids, np.int64))
        object.__setattr__(self, "pixels", readonly(pixels, np.float64))
        object.__setattr__(self, "object_points", readonly(points, np.float64))

    def __len__(self) -> int:
        return len(self.ids)


class Target(ABC):
    """A planar calibration target: geometry, detection and serialisation.

    Conventions:
        Object points lie in the target plane z = 0, metres, in OpenCV's frame for that target
        (chessboard: corner id k at column k mod cols, row k div cols; ChArUco: OpenCV >= 4.7
        board frame; AprilGrid: id = 4 * tag id + corner index in OpenCV's marker corner order).
    """

    @property
    @abstractmethod
    def kind(self) -> str:
        """Type name in the data set format: 'chessboard', 'charuco' or 'aprilgrid'."""

    @property
    @abstractmethod
    def n_corners(self) -> int:
        """Number of corner ids the target defines (ids are 0 .. n_corners - 1)."""

    @property
    @abstractmethod
    def min_corners(self) -> int:
        """Fewest corners a detection needs to be usable for pose estimation."""

    @abstractmethod
    def object_points(self, ids: Any) -> Points3:
        """Return the target-frame position (metres) of each corner id, shape (N, 3).

        Raises:
            InvalidInputError: If an id is outside 0 .. n_corners - 1.
        """

    @abstractmethod
    def detect(self, image: Image) -> Detection:
        """Find the target in an 8-bit grey or BGR image.

        Raises:
            TargetNotFoundError: With the reason, when the target is not found.
        """

    @abstractmethod
    def as_dict(self) -> dict[str, Any]:
        """Serialise as the data set format's `target` object."""

    @property
    def symmetric(self) -> bool:
        """True when the target looks the same after a 180° turn (see Chessboard)."""
        return False

    def describe(self) -> str:
        """One line for people, e.g. 'chessboard 9x6 inner corners, 25 mm squares'."""
        return repr(self)

    def detection_from_corners(self, ids: Any, pixels: Any) -> Detection:
        """Build a detection from pre-detected ids and pixels (the data set's `corners`)."""
        ids_arr = np.asarray(ids).reshape(-1)
        return Detection(ids_arr, np.asarray(pixels, dtype=np.float64), self.object_points(ids_arr))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.as_dict()})"


@dataclass(frozen=True, slots=True, repr=False)
class GridTarget(Target):
    """A target laid out on a (cols, rows) grid: of inner corners, squares or tags.

    Subclasses name their `kind` and the field holding the grid (`grid_field`); the data set
    format's object is the kind as `type` and every field, in order (pairs as lists).
    """

    kind: ClassVar[str]
    grid_field: ClassVar[str]

    @property
    def cols(self) -> int:
        """Grid count along the board's x axis."""
        return int(getattr(self, self.grid_field)[0])

    @property
    def rows(self) -> int:
        """Grid count along the board's y axis."""
        return int(getattr(self, self.grid_field)[1])

    def as_dict(self) -> dict[str, Any]:
        """Serialise as the data set format's target object: `type` and the fields."""
        out: dict[str, Any] = {"type": self.kind}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out


__all__ = ["Detection", "GridTarget", "Target"]
