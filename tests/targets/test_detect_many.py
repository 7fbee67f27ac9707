"""detect_images: one outcome per image in order, reasons for bad frames, progress, workers."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.targets import Chessboard, DetectionOutcome, detect_images, render_texture
from helpers import shared_data

BOARD = Chessboard((9, 6), 0.025)


@pytest.fixture
def folder(tmp_path):
    image = render_texture(BOARD, pixels_per_m=1500.0, margin_m=0.03).image
    cv2.imwrite(str(tmp_path / "a.png"), image)
    cv2.imwrite(str(tmp_path / "b.png"), cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((300, 400), 255, np.uint8))
    (tmp_path / "corrupt.png").write_bytes(b"not a png at all")
    return tmp_path


def test_detect_images_gives_reasons_for_bad_frames_and_keeps_the_rest(folder):
    paths = [folder / n for n in ("a.png", "corrupt.png", "blank.png", "missing.png", "b.png")]

    outcomes = detect_images(BOARD, paths, workers=2)

    assert [o.index for o in outcomes] == [0, 1, 2, 3, 4]
    assert [o.ok for o in outcomes] == [True, False, False, False, True]
    assert len(outcomes[0].detection) == 54
    height, width = cv2.imread(str(folder / "a.png")).shape[:2]
    assert outcomes[0].image_size == (width, height)
    assert "cannot be decoded (corrupt or not an image)" in outcomes[1].reason
    assert outcomes[1].image_size is None
    assert outcomes[2].reason == "no chessboard 9x6 found"
    assert outcomes[2].image_size == (400, 300)
    assert "file not found" in outcomes[3].reason
    assert outcomes[0].reason is None
    assert outcomes[4].reason is None
    np.testing.assert_allclose(outcomes[0].detection.pixels, outcomes[4].detection.pixels)


def test_detect_images_accepts_arrays_and_reports_invalid_ones(folder):
    image = cv2.imread(str(folder / "a.png"), cv2.IMREAD_GRAYSCALE)

    outcomes = detect_images(BOARD, [image, image.astype(np.float32)], workers=1)

    assert outcomes[0].ok
    assert outcomes[0].image_size == (image.shape[1], image.shape[0])
    assert outcomes[1].reason == "image: expected dtype uint8, got float32"


def test_detect_images_calls_progress_up_to_the_total(folder):
    calls = []

    detect_images(
        BOARD, [folder / "a.png"] * 5, workers=2, progress=lambda d, t: calls.append((d, t))
    )

    assert calls[0] == (0, 5)
    assert calls[-1] == (5, 5)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_detect_images_same_outcomes_with_one_or_two_workers():
    root = shared_data("opencv_left_right_chessboard")
    paths = sorted(root.glob("left*.jpg"))
    board = Chessboard((9, 6), 1.0)

    serial = detect_images(board, paths, workers=1)
    parallel = detect_images(board, paths, workers=2)

    assert sum(o.ok for o in serial) == 13
    for a, b in zip(serial, parallel, strict=True):
        np.testing.assert_array_equal(a.detection.pixels, b.detection.pixels)


def test_detect_images_rejects_bad_worker_counts():
    with pytest.raises(InvalidInputError, match="workers: expected an integer >= 1, got 0"):
        detect_images(BOARD, [], workers=0)


def test_detection_outcome_is_frozen():
    outcome = DetectionOutcome(0, None, "no chessboard 9x6 found", None)

    with pytest.raises(dataclasses.FrozenInstanceError):
        outcome.reason = "x"  # type: ignore[misc]
    assert not outcome.ok
