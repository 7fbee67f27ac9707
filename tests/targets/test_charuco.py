"""ChArUco: OpenCV board conventions, layout, detection (full, partial, warped), real images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.targets import Charuco, render_texture
from helpers import shared_data
from helpers.target_views import homography_to_quad, rms_px, texture, truth_pixels, warped_view

TILTED = [[100, 80], [560, 120], [540, 420], [90, 400]]
FRONTAL = [[60, 60], [600, 60], [600, 420], [60, 420]]


def test_charuco_object_points_match_the_opencv_board():
    board = Charuco((12, 9), 0.06, 0.045)
    ids = np.arange(board.n_corners)

    expected = board.cv_board().getChessboardCorners()

    np.testing.assert_allclose(board.object_points(ids), expected, atol=1e-7)
    np.testing.assert_allclose(
        board.object_points([0, 10, 11]), [[0.06, 0.06, 0], [0.66, 0.06, 0], [0.06, 0.12, 0]]
    )
    assert board.n_corners == 88


def test_charuco_as_dict_is_the_dataset_format():
    board = Charuco((12, 9), 0.06, 0.045, "DICT_5X5_100")

    assert board.as_dict() == {
        "type": "charuco",
        "squares": [12, 9],
        "square_size_m": 0.06,
        "marker_size_m": 0.045,
        "dictionary": "DICT_5X5_100",
        "legacy_pattern": False,
    }


def test_charuco_dictionary_names_are_case_insensitive():
    assert Charuco((5, 7), 0.04, 0.03, "dict_6x6_250").dictionary == "DICT_6X6_250"


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (((3, 3), 0.04, 0.03), r"charuco.squares: expected at least 6 inner corners"),
        (
            ((5, 7), 0.04, 0.04),
            r"charuco.marker_size_m: expected less than square_size_m \(0.04 m\), got 0.04 m",
        ),
        (
            ((5, 7), 0.04, 0.03, "DICT_9X9_1"),
            "charuco.dictionary: expected an OpenCV dictionary name",
        ),
        (
            ((20, 20), 0.04, 0.03, "DICT_4X4_50"),
            "charuco.dictionary: 20x20 squares need 200 markers, DICT_4X4_50 has only 50",
        ),
        (((5, 7), 0.04, -0.03), "charuco.marker_size_m: expected a finite length > 0 m"),
    ],
)
def test_charuco_rejects_invalid_arguments(args, match):
    with pytest.raises(InvalidInputError, match=match):
        Charuco(*args)


@pytest.mark.parametrize("legacy", [False, True])
def test_charuco_render_matches_opencv_generate_image(legacy):
    # 140 px squares and 70 px markers of 7 cells: every edge on a pixel boundary.
    board = Charuco((6, 8), 0.04, 0.02, "DICT_5X5_100", legacy)
    tex = render_texture(board, pixels_per_m=3500.0)

    reference = board.cv_board().generateImage(
        (tex.width_px, tex.height_px), marginSize=0, borderBits=1
    )

    assert tex.image.shape == (1120, 840)
    assert np.count_nonzero(np.abs(reference.astype(int) - tex.image) > 1) == 0


def test_charuco_detect_finds_all_corners_of_a_rendered_board():
    board = Charuco((12, 9), 0.06, 0.045)
    tex = render_texture(board, pixels_per_m=1234.567, margin_m=0.02)

    detection = board.detect(tex.image)

    np.testing.assert_array_equal(detection.ids, np.arange(88))
    assert rms_px(detection.pixels, tex.pixels_from_points(detection.object_points)) < 0.15


@pytest.mark.parametrize("quad", [TILTED, FRONTAL])
def test_charuco_detect_is_subpixel_accurate_on_perspective_views(quad):
    board = Charuco((8, 6), 0.04, 0.03)
    tex = texture(board, pixels_per_m=5000.0)
    homography = homography_to_quad(tex, quad)
    image = warped_view(tex, homography, (640, 480))

    detection = board.detect(image)

    assert len(detection) == board.n_corners
    assert rms_px(detection.pixels, truth_pixels(tex, homography, detection.object_points)) <= 0.1


def test_charuco_detect_accepts_a_partial_view():
    board = Charuco((8, 6), 0.04, 0.03)
    tex = texture(board, pixels_per_m=5000.0)
    homography = homography_to_quad(tex, [[-250, 60], [600, 60], [600, 420], [-250, 420]])
    image = warped_view(tex, homography, (640, 480))

    detection = board.detect(image)

    assert board.min_corners <= len(detection) < board.n_corners
    assert np.all(detection.pixels[:, 0] >= 0)
    assert rms_px(detection.pixels, truth_pixels(tex, homography, detection.object_points)) <= 0.1


def test_charuco_detect_reports_too_few_corners():
    board = Charuco((8, 6), 0.04, 0.03)
    tex = render_texture(board, pixels_per_m=3000.0, margin_m=0.02)
    # Keep the left-most two columns of squares: markers but at most 5 inner corners.
    crop = tex.image[:, : int((0.02 + 0.095) * 3000)].copy()

    with pytest.raises(TargetNotFoundError, match=r"only \d ChArUco corners found, need >= 6"):
        board.detect(crop)


def test_charuco_detect_rejects_corners_on_one_line():
    board = Charuco((12, 9), 0.04, 0.03)
    tex = render_texture(board, pixels_per_m=3000.0, margin_m=0.02)
    strip = tex.image[: int((0.02 + 0.08) * 3000)].copy()  # the first two rows of squares

    with pytest.raises(TargetNotFoundError, match="the 11 ChArUco corners found lie on one line"):
        board.detect(strip)


def test_charuco_detect_raises_when_no_markers(rng):
    with pytest.raises(TargetNotFoundError, match="no ArUco markers of DICT_5X5_100 found"):
        Charuco((8, 6), 0.04, 0.03).detect(rng.integers(0, 256, (480, 640), dtype=np.uint8))


def test_charuco_detect_finds_nothing_with_the_wrong_dictionary():
    image = render_texture(
        Charuco((8, 6), 0.04, 0.03, "DICT_4X4_50"), pixels_per_m=3000, margin_m=0.02
    ).image

    with pytest.raises(TargetNotFoundError, match="DICT_6X6_250"):
        Charuco((8, 6), 0.04, 0.03, "DICT_6X6_250").detect(image)


def test_charuco_detects_all_16_industrial_images_with_382_corners():
    root = shared_data("industrial_calibration_charuco_eye_to_hand")
    board = Charuco((5, 7), 0.036195, 0.018256, "DICT_6X6_250")

    counts = []
    for k in range(16):
        image = cv2.imread(str(root / "images" / f"{k}.png"), cv2.IMREAD_COLOR)
        counts.append(len(board.detect(image)))

    assert len(counts) == 16
    assert sum(counts) == 382
    assert counts[14] == 22
