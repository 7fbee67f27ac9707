"""ArUco/AprilTag dictionaries by name, marker bit patterns and detector parameters."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import cv2
import numpy as np

from handeye.errors import InvalidInputError

MARKER_BORDER_BITS = 1
"""Black border width of every marker, in bit cells (OpenCV's default)."""

APRILTAG_FAMILIES: dict[str, str] = {
    "tag16h5": "DICT_APRILTAG_16h5",
    "tag25h9": "DICT_APRILTAG_25h9",
    "tag36h10": "DICT_APRILTAG_36h10",
    "tag36h11": "DICT_APRILTAG_36h11",
}
"""AprilTag family names and the OpenCV dictionary holding each."""


@lru_cache(maxsize=1)
def _dictionary_names() -> dict[str, str]:
    """Upper-cased name -> canonical OpenCV spelling (lower-case 'h' for AprilTag families)."""
    names: dict[str, str] = {}
    for name in sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")):
        key = name.upper()
        if key not in names or any(c.islower() for c in name):
            names[key] = name
    return names


def dictionary_names() -> tuple[str, ...]:
    """Canonical names of OpenCV's predefined dictionaries."""
    return tuple(sorted(set(_dictionary_names().values())))


def canonical_dictionary(name: Any, *, where: str) -> str:
    """Return the canonical OpenCV name of a predefined dictionary (case-insensitive).

    Raises:
        InvalidInputError: If `name` is not a predefined dictionary.
    """
    if isinstance(name, str) and name.upper() in _dictionary_names():
        return _dictionary_names()[name.upper()]
    msg = f"{where}: expected an OpenCV dictionary name like 'DICT_5X5_100', got {name!r}"
    raise InvalidInputError(msg)


def canonical_family(name: Any, *, where: str) -> str:
    """Return the AprilTag family name ('tag36h11', ...) (case-insensitive).

    Raises:
        InvalidInputError: If `name` is not one of APRILTAG_FAMILIES.
    """
    if isinstance(name, str) and name.lower() in APRILTAG_FAMILIES:
        return name.lower()
    allowed = ", ".join(APRILTAG_FAMILIES)
    msg = f"{where}: expected an AprilTag family ({allowed}), got {name!r}"
    raise InvalidInputError(msg)


def get_dictionary(name: str) -> Any:
    """The cv2.aruco.Dictionary for a canonical name."""
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


@lru_cache(maxsize=64)
def dictionary_size(name: str) -> int:
    """Number of markers in a predefined dictionary."""
    return int(get_dictionary(name).bytesList.shape[0])


@lru_cache(maxsize=64)
def marker_cells_count(name: str) -> int:
    """Cells along one side of a marker, data bits plus both borders."""
    return int(get_dictionary(name).markerSize) + 2 * MARKER_BORDER_BITS


def marker_cells(name: str, marker_id: int) -> np.ndarray[Any, np.dtype[np.bool_]]:
    """Black cells of one marker including its border, shape (n, n), True = black.

    Row 0 is the top of the marker as drawn on a board (corner 0 at the top left).
    """
    dictionary = get_dictionary(name)
    n = int(dictionary.markerSize) + 2 * MARKER_BORDER_BITS
    image = cv2.aruco.generateImageMarker(
        dictionary, int(marker_id), n, borderBits=MARKER_BORDER_BITS
    )
    return np.asarray(image) < 128


def detector_parameters(*, subpixel: bool) -> Any:
    """Marker detector parameters; `subpixel` refines marker corners with cornerSubPix."""
    params = cv2.aruco.DetectorParameters()
    if subpixel:
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return params


__all__ = [
    "APRILTAG_FAMILIES",
    "MARKER_BORDER_BITS",
    "canonical_dictionary",
    "canonical_family",
    "detector_parameters",
    "dictionary_names",
    "dictionary_size",
    "get_dictionary",
    "marker_cells",
    "marker_cells_count",
]
