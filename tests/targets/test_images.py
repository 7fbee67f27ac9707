"""load_image: colour/grey decoding, clear errors, files left untouched."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.targets import load_image


def test_load_image_keeps_grey_images_single_channel_and_colour_as_bgr(tmp_path, rng):
    gray = rng.integers(0, 256, (40, 60), dtype=np.uint8)
    bgr = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), gray)
    cv2.imwrite(str(tmp_path / "c.png"), bgr)

    np.testing.assert_array_equal(load_image(tmp_path / "g.png"), gray)
    np.testing.assert_array_equal(load_image(str(tmp_path / "c.png")), bgr)


def test_load_image_drops_alpha_and_reduces_16_bit(tmp_path):
    bgra = np.zeros((10, 12, 4), np.uint8)
    bgra[..., 2] = 200
    cv2.imwrite(str(tmp_path / "a.png"), bgra)
    cv2.imwrite(str(tmp_path / "w.png"), np.full((10, 12), 65535, np.uint16))

    assert load_image(tmp_path / "a.png").shape == (10, 12, 3)
    wide = load_image(tmp_path / "w.png")
    assert wide.dtype == np.uint8
    assert wide.max() == 255


def test_load_image_reports_missing_corrupt_and_directory_paths(tmp_path):
    corrupt = tmp_path / "x.png"
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 10)
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")

    with pytest.raises(InvalidInputError, match=r"^image '.*nope\.png': file not found$"):
        load_image(tmp_path / "nope.png")
    with pytest.raises(
        InvalidInputError, match=r"image '.*x\.png': cannot be decoded \(corrupt or not an image\)"
    ):
        load_image(corrupt)
    with pytest.raises(InvalidInputError, match="cannot be decoded"):
        load_image(empty)
    with pytest.raises(InvalidInputError, match="is a directory, expected an image file"):
        load_image(tmp_path)


def test_load_image_never_alters_the_file(tmp_path, rng):
    path = tmp_path / "g.png"
    cv2.imwrite(str(path), rng.integers(0, 256, (20, 20), dtype=np.uint8))
    before, stat = path.read_bytes(), os.stat(path)

    load_image(path)

    assert path.read_bytes() == before
    assert os.stat(path).st_mtime_ns == stat.st_mtime_ns
