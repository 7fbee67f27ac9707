"""Detect a target in many images on a thread pool, one outcome per image.

OpenCV releases the GIL in its detectors and image decoders, so threads run in parallel;
a bad image (missing, corrupt, no target) yields an outcome with a reason instead of
stopping the run.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass

import cv2
import numpy as np

from handeye._types import Image
from handeye.errors import HandEyeError, InvalidInputError
from handeye.targets.base import Detection, Target
from handeye.targets.images import image_size, load_image

logger = logging.getLogger(__name__)

ImageSource = str | os.PathLike[str] | Image
"""An image file path or an image array."""


@dataclass(frozen=True, slots=True)
class DetectionOutcome:
    """Result of detecting the target in one image.

    Attributes:
        index: Position of the image in the input sequence.
        detection: The corners found, or None when the image was not usable.
        reason: Why there is no detection (None when there is one).
        image_size: (width, height) in pixels, or None when the image could not be read.
    """

    index: int
    detection: Detection | None
    reason: str | None
    image_size: tuple[int, int] | None

    @property
    def ok(self) -> bool:
        """True when the target was detected."""
        return self.detection is not None


def _detect_one(target: Target, source: ImageSource, index: int) -> DetectionOutcome:
    size = None
    try:
        path_like = (str, os.PathLike)
        image = load_image(source) if isinstance(source, path_like) else np.asarray(source)
        size = image_size(image) if image.ndim >= 2 else None
        detection = target.detect(image)
    except HandEyeError as err:
        return DetectionOutcome(index, None, str(err), size)
    except (cv2.error, OSError, ValueError, TypeError) as err:
        reason = " ".join(f"detection failed ({type(err).__name__}: {err})".split())
        logger.warning("image %d: %s", index, reason)
        return DetectionOutcome(index, None, reason, size)
    return DetectionOutcome(index, detection, None, size)


def detect_images(
    target: Target,
    images: Sequence[ImageSource],
    *,
    workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[DetectionOutcome, ...]:
    """Detect `target` in every image; failures become outcomes with a reason.

    Args:
        target: The calibration target.
        images: Image file paths or 8-bit image arrays, in frame order.
        workers: Threads to use (1 runs in the calling thread).
        progress: Called as progress(done, total) after each image, in the calling thread.

    Returns:
        One outcome per image, in input order.

    Raises:
        InvalidInputError: If workers < 1.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        msg = f"workers: expected an integer >= 1, got {workers!r}"
        raise InvalidInputError(msg)
    sources = list(images)
    total = len(sources)
    outcomes: list[DetectionOutcome | None] = [None] * total
    if progress is not None:
        progress(0, total)
    if workers == 1 or total <= 1:
        for i, source in enumerate(sources):
            outcomes[i] = _detect_one(target, source, i)
            if progress is not None:
                progress(i + 1, total)
    else:
        with ThreadPoolExecutor(max_workers=min(workers, total)) as pool:
            futures = {pool.submit(_detect_one, target, s, i): i for i, s in enumerate(sources)}
            for done, future in enumerate(as_completed(futures), start=1):
                outcomes[futures[future]] = future.result()
                if progress is not None:
                    progress(done, total)
    result = tuple(o for o in outcomes if o is not None)
    found = sum(o.ok for o in result)
    logger.info("detected %s in %d of %d images", target.kind, found, total)
    return result


__all__ = ["DetectionOutcome", "ImageSource", "detect_images"]
