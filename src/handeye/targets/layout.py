"""Find the board layout the images show when it is not the one the data set gives.

A chessboard given with the wrong number of inner corners is never found, and a detector that
searches hard for it spends seconds per image before giving up. `probe_chessboard_layout`
looks at a few images with OpenCV's sector-based detector allowed to grow past a small seed
pattern (`findChessboardCornersSBWithMeta` with `CALIB_CB_LARGER`), which reports the grid it
found, and with the given layout; when the images agree on another layout the caller can say
so at once ("found a 9x6 board in 3 of 3 images; the data set says 8x5").
"""

from __future__ import annotations

import dataclasses
import logging
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2

from handeye.targets.chessboard import Chessboard
from handeye.targets.detect_many import ImageSource
from handeye.targets.images import most_agree, readable_grays

logger = logging.getLogger(__name__)

PROBE_IMAGES = 5
"""Images looked at (the first ones that can be read): the grown detector sometimes stops
short of the board's edge, so the layout is the one most of them agree on."""

SEED_PATTERN = (3, 3)
"""The smallest grid the grown detector starts from."""

PROBE_WIDTH_PX = 800
"""Wider images are halved (repeatedly) before probing: the layout does not need detail."""

_GROWN_FLAGS = cv2.CALIB_CB_LARGER | cv2.CALIB_CB_EXHAUSTIVE
_CLASSIC_FLAGS = (
    cv2.CALIB_CB_FAST_CHECK | cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
)


@dataclass(frozen=True, slots=True, kw_only=True)
class LayoutProbe:
    """What the probe saw.

    Attributes:
        given: The data set's (cols, rows) inner corners.
        found: The layout most probed images show, oriented like `given`, or None.
        n_found: Images showing `found`.
        n_seen: Images showing some layout other than the given one.
        n_given: Images where the given layout was found.
        n_probed: Images looked at.
        n_larger: Images where `found`, a larger board that contains the given one, is also
            found by the classic detector (so the given layout is only part of the board).
    """

    given: tuple[int, int]
    found: tuple[int, int] | None
    n_found: int
    n_seen: int
    n_given: int
    n_probed: int
    n_larger: int = 0

    @property
    def contains_given(self) -> bool:
        """Whether `found` is a larger board than the given one, which it contains."""
        f, g = self.found, self.given
        return f is not None and f != g and f[0] >= g[0] and f[1] >= g[1]

    @property
    def mismatch(self) -> bool:
        """True when the images agree on another layout and the given one is absent or a part.

        Most images that show a layout agree on another one than the given, and either none
        shows the given one or the given one is only part of the board shown. A board of n columns also shows every smaller one, never a larger one: when both the
        given layout and a larger one are found (and the larger one is confirmed by the
        classic detector in at least two images), the larger one is the board.
        """
        agreed = (
            self.found is not None
            and sorted(self.found) != sorted(self.given)
            and most_agree(self.n_found, self.n_seen)
        )
        part = self.contains_given and self.n_larger >= 2
        return agreed and (self.n_given == 0 or part)


def _grown_layout(gray: Any) -> tuple[int, int] | None:
    ok, _, meta = cv2.findChessboardCornersSBWithMeta(gray, SEED_PATTERN, _GROWN_FLAGS)
    if not ok or meta is None:
        return None
    rows, cols = meta.shape[:2]
    if (rows, cols) == SEED_PATTERN:
        return None  # it did not grow: no layout seen
    return int(cols), int(rows)


def _reduced(gray: Any) -> Any:
    while gray.shape[1] > PROBE_WIDTH_PX:
        gray = cv2.pyrDown(gray)
    return gray


def _has_layout(gray: Any, layout: tuple[int, int]) -> bool:
    ok, _ = cv2.findChessboardCorners(gray, layout, flags=_CLASSIC_FLAGS)
    return bool(ok)


def _oriented(found: tuple[int, int], given: tuple[int, int]) -> tuple[int, int]:
    """`found` with its larger count where `given` has its larger count."""
    big, small = max(found), min(found)
    return (big, small) if given[0] >= given[1] else (small, big)


def probe_chessboard_layout(
    target: Chessboard, images: Sequence[ImageSource], *, max_images: int = PROBE_IMAGES
) -> LayoutProbe:
    """Look at the first readable images for the given layout and for the layout they show.

    Args:
        target: The chessboard the data set gives.
        images: Image paths or arrays, in data set order.
        max_images: How many readable images to look at.

    Returns:
        The probe; `mismatch` says whether the layout looks wrong.
    """
    given = target.inner_corners
    grown: list[tuple[tuple[int, int], Any]] = []
    n_given = n_probed = 0
    for gray in readable_grays(images, max_images):
        n_probed += 1
        small = _reduced(gray)
        layout = _grown_layout(small)
        if layout is not None and sorted(layout) == sorted(given):
            n_given += 1
        elif layout is not None:
            grown.append((_oriented(layout, given), small))
    layouts = [layout for layout, _ in grown]
    if n_given == 0:
        # The grown detector can overshoot by a row or stop short of the board's edge: confirm
        # that the given layout is absent (slower, so only when the layout looks wrong).
        for _, small in grown:
            if _has_layout(small, given):
                n_given += 1
                break
    counts = Counter(tuple(sorted(layout)) for layout in layouts)
    common, n_found = counts.most_common(1)[0] if counts else (None, 0)
    found = None if common is None else _oriented((common[1], common[0]), given)
    probe = LayoutProbe(
        given=given,
        found=found,
        n_found=n_found,
        n_seen=len(layouts),
        n_given=n_given,
        n_probed=n_probed,
    )
    if probe.contains_given and found is not None:  # confirm the larger board (no overshoot)
        n_larger = sum(
            1 for layout, small in grown if layout == found and _has_layout(small, found)
        )
        probe = dataclasses.replace(probe, n_larger=n_larger)
    logger.debug("chessboard layout probe: %s", probe)
    return probe


__all__ = ["PROBE_IMAGES", "LayoutProbe", "probe_chessboard_layout"]
