"""Reading calibration images from disk (read-only: files are never modified)."""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from handeye._types import Image
from handeye.errors import InvalidInputError


def load_image(path: str | os.PathLike[str]) -> Image:
    """Read an image file as 8-bit grey (H, W) or BGR (H, W, 3).

    Grey files stay single-channel; colour files are returned in OpenCV's BGR order with any
    alpha channel dropped; 16-bit files are reduced to 8 bits. The file is only read.

    Args:
        path: Image file (PNG, JPEG, TIFF, BMP, ... anything OpenCV decodes).

    Returns:
        The image as a uint8 array.

    Raises:
        InvalidInputError: If the file does not exist, is a directory, cannot be read, or
            cannot be decoded.
    """
    p = Path(path)
    if not p.exists():
        msg = f"image '{path}': file not found"
        raise InvalidInputError(msg)
    if p.is_dir():
        msg = f"image '{path}': is a directory, expected an image file"
        raise InvalidInputError(msg)
    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as err:
        msg = f"image '{path}': cannot be read ({err.strerror or err})"
        raise InvalidInputError(msg) from None
    image = None
    if data.size:
        try:
            image = cv2.imdecode(data, cv2.IMREAD_ANYCOLOR)
        except cv2.error:
            image = None
    if image is None or image.size == 0:
        msg = f"image '{path}': cannot be decoded (corrupt or not an image)"
        raise InvalidInputError(msg)
    # IMREAD_ANYCOLOR without IMREAD_ANYDEPTH always decodes to 8 bits per channel.
    return np.asarray(image, dtype=np.uint8)


def readable_grays(sources: Sequence[Any], limit: int) -> Iterator[np.ndarray]:
    """The first `limit` sources (paths or arrays) that read as images, in grey.

    A source that cannot be read (missing, not an image) is passed over: a probe looks at
    the images there are.
    """
    from handeye.errors import HandEyeError
    from handeye.targets._common import to_gray

    n = 0
    for source in sources:
        if n >= limit:
            return
        try:
            image = load_image(source) if isinstance(source, str | os.PathLike) else source
            gray = to_gray(np.asarray(image))
        except HandEyeError:
            continue
        n += 1
        yield gray


def most_agree(n_agreeing: int, n_probed: int) -> bool:
    """True when at least two of the `n_probed` images a probe read, and more than half, agree."""
    return n_agreeing >= 2 and 2 * n_agreeing > n_probed


def image_size(image: Image) -> tuple[int, int]:
    """(width, height) of an image array, pixels."""
    return int(image.shape[1]), int(image.shape[0])


__all__ = ["image_size", "load_image", "most_agree", "readable_grays"]
