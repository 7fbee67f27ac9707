"""Find the ChArUco board a data set's images show when it is not the one given.

A ChArUco board given with the wrong dictionary decodes no marker in any image, so every frame
fails and the solve asks for more poses. `probe_dictionary` decodes a few of those images with
the largest dictionary of each marker family; when most of them show markers of one other
family, the caller can name it ("markers of the 5x5 family in 3 of 3 images").

A board given with its squares the other way round ([7, 5] for [5, 7]) or the other square
colouring (`legacy_pattern`) decodes its markers but interpolates no corner between them.
`probe_charuco_layout` detects a few of those images with each of these variants; when most of
them show the board only in one variant, the caller names it.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from handeye.errors import TargetNotFoundError
from handeye.targets import _aruco
from handeye.targets.charuco import Charuco
from handeye.targets.detect_many import ImageSource
from handeye.targets.images import most_agree, readable_grays

PROBE_IMAGES = 5
"""Images decoded with every family (the first ones that can be read)."""

MIN_MARKERS = 4
"""Markers of one family an image must show to count for it (a few spurious decodes do not)."""

FAMILIES = (
    "DICT_4X4_1000",
    "DICT_5X5_1000",
    "DICT_6X6_1000",
    "DICT_7X7_1000",
    "DICT_ARUCO_ORIGINAL",
    "DICT_APRILTAG_16h5",
    "DICT_APRILTAG_25h9",
    "DICT_APRILTAG_36h10",
    "DICT_APRILTAG_36h11",
)
"""The largest dictionary of each marker family: a smaller one holds its first markers."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DictionaryProbe:
    """What the probe saw.

    Attributes:
        given: The data set's dictionary.
        found: The dictionary to use: the smallest of the family most images show that holds
            the board's markers and every id seen, or None.
        n_found: Images showing that family.
        n_probed: Images decoded.
    """

    given: str
    found: str | None
    n_found: int
    n_probed: int

    @property
    def mismatch(self) -> bool:
        """True when most probed images, at least two, show markers of another family."""
        return (
            self.found is not None
            and _family(self.found) != _family(self.given)
            and most_agree(self.n_found, self.n_probed)
        )


def _family(name: str) -> str:
    """`DICT_5X5_100` -> `DICT_5X5`; single-size families are their own."""
    head, _, size = name.rpartition("_")
    return head if size.isdigit() else name


def _ids(gray: np.ndarray, name: str) -> np.ndarray:
    detector = cv2.aruco.ArucoDetector(
        _aruco.get_dictionary(name), _aruco.detector_parameters(subpixel=False)
    )
    _, ids, _ = detector.detectMarkers(gray)
    return np.zeros(0, dtype=int) if ids is None else ids.reshape(-1)


def _smallest(family: str, needed: int) -> str:
    """The smallest dictionary of `family` with at least `needed` markers."""
    names = [n for n in _aruco.dictionary_names() if _family(n) == family]
    fits = [n for n in names if _aruco.dictionary_size(n) >= needed]
    return min(fits or names, key=_aruco.dictionary_size)


def probe_dictionary(
    target: Charuco, images: Sequence[ImageSource], *, max_images: int = PROBE_IMAGES
) -> DictionaryProbe:
    """Decode the first readable images with each marker family (module docstring)."""
    seen: Counter[str] = Counter()
    top_id: dict[str, int] = {}
    n_probed = 0
    for gray in readable_grays(images, max_images):
        n_probed += 1
        for name in FAMILIES:
            ids = _ids(gray, name)
            if len(ids) >= MIN_MARKERS:
                seen[name] += 1
                top_id[name] = max(top_id.get(name, 0), int(ids.max()))
    if not seen:
        return DictionaryProbe(given=target.dictionary, found=None, n_found=0, n_probed=n_probed)
    best, n_found = seen.most_common(1)[0]
    needed = max((target.cols * target.rows) // 2, top_id[best] + 1)
    return DictionaryProbe(
        given=target.dictionary,
        found=_smallest(_family(best), needed),
        n_found=n_found,
        n_probed=n_probed,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class CharucoLayoutProbe:
    """What the layout probe saw.

    Attributes:
        found: The variant of the given board that most probed images show, or None.
        n_found: Images where `found` was detected.
        n_given: Images where the given board was detected.
        n_probed: Images detected.
    """

    found: Charuco | None
    n_found: int
    n_given: int
    n_probed: int

    @property
    def mismatch(self) -> bool:
        """True when most probed images, at least two, show only the other variant."""
        return (
            self.found is not None
            and most_agree(self.n_found, self.n_probed)
            and self.n_given < self.n_found
        )


def _variants(target: Charuco) -> list[Charuco]:
    """The given board with its squares swapped, its other colouring, and both."""
    swapped = (target.rows, target.cols)
    return [
        dataclasses.replace(target, squares=swapped),
        dataclasses.replace(target, legacy_pattern=not target.legacy_pattern),
        dataclasses.replace(target, squares=swapped, legacy_pattern=not target.legacy_pattern),
    ]


def _detects(target: Charuco, gray: np.ndarray) -> bool:
    try:
        target.detect(gray)
    except TargetNotFoundError:
        return False
    return True


def probe_charuco_layout(
    target: Charuco, images: Sequence[ImageSource], *, max_images: int = PROBE_IMAGES
) -> CharucoLayoutProbe:
    """Detect the first readable images with the given board and its variants (docstring)."""
    counts: Counter[int] = Counter()
    n_given = n_probed = 0
    variants = _variants(target)
    for gray in readable_grays(images, max_images):
        n_probed += 1
        n_given += _detects(target, gray)
        for k, variant in enumerate(variants):
            counts[k] += _detects(variant, gray)
    if not counts or counts.most_common(1)[0][1] == 0:
        return CharucoLayoutProbe(found=None, n_found=0, n_given=n_given, n_probed=n_probed)
    k, n_found = counts.most_common(1)[0]
    return CharucoLayoutProbe(
        found=variants[k], n_found=n_found, n_given=n_given, n_probed=n_probed
    )


__all__ = [
    "PROBE_IMAGES",
    "CharucoLayoutProbe",
    "DictionaryProbe",
    "probe_charuco_layout",
    "probe_dictionary",
]
