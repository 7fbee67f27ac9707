"""Chessboard: conventions, validation, detection accuracy, symmetric flips, real images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.targets import Chessboard, Detection, render_texture
from helpers import shared_data
from helpers.target_views import homography_to_quad, rms_px, texture, truth_pixels, warped_view

PLAIN_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
TILTED = [[100, 80], [560, 120], [540, 420], [90, 400]]
STRONG = [[150, 60], [500, 100], [600, 430], [40, 380]]


def _plain(gray: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
    ok, corners = cv2.findChessboardCorners(gray, size, flags=PLAIN_FLAGS)
    if not ok:
        return None
    return cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), SUBPIX_CRITERIA).reshape(-1, 2)


# ---- conventions ---------------------------------------------------------------------------
def test_chessboard_object_points_follow_column_row_convention():
    board = Chessboard((9, 6), 0.025)

    points = board.object_points([0, 1, 8, 9, 53])

    expected = [[0, 0, 0], [0.025, 0, 0], [0.2, 0, 0], [0, 0.025, 0], [0.2, 0.125, 0]]
    np.testing.assert_allclose(points, expected, atol=1e-15)
    assert board.n_corners == 54
    assert board.kind == "chessboard"


def test_chessboard_as_dict_is_the_dataset_format():
    assert Chessboard(inner_corners=(9, 6), square_size_m=0.025).as_dict() == {
        "type": "chessboard",
        "inner_corners": [9, 6],
        "square_size_m": 0.025,
    }


def test_chessboard_equal_specs_compare_equal_and_hash_alike():
    assert Chessboard((9, 6), 0.025) == Chessboard([9, 6], 0.025)
    assert len({Chessboard((9, 6), 0.025), Chessboard((9, 6), 0.025)}) == 1
    assert Chessboard((9, 6), 0.025) != Chessboard((6, 9), 0.025)


@pytest.mark.parametrize(
    ("size", "symmetric"), [((9, 6), False), ((8, 9), False), ((8, 6), True), ((9, 7), True)]
)
def test_chessboard_symmetric_when_counts_have_equal_parity(size, symmetric):
    assert Chessboard(size, 0.02).symmetric is symmetric


def test_chessboard_flip_detection_renumbers_from_the_other_end():
    board = Chessboard((8, 6), 0.03)
    ids = np.array([0, 5, 47])
    pixels = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    detection = board.detection_from_corners(ids, pixels)

    flipped = board.flip_detection(detection)

    np.testing.assert_array_equal(flipped.ids, [47, 42, 0])
    np.testing.assert_array_equal(flipped.pixels, pixels)
    np.testing.assert_allclose(flipped.object_points, board.object_points([47, 42, 0]))
    np.testing.assert_array_equal(board.flip_detection(flipped).ids, ids)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (((9,), 0.025), "inner_corners: expected a pair"),
        (((9, 1), 0.025), "inner_corners: expected a pair .* integers in 2"),
        (((9.5, 6), 0.025), "inner_corners: expected a pair"),
        (((9, 6), 0.0), r"square_size_m: expected a finite length > 0 m, got 0\.0"),
        (((9, 6), float("nan")), "square_size_m: expected a finite length"),
        (((9, 6), 25), r"square_size_m: expected metres .* 25 mm is 0\.025 m"),
        (((9, 6), "0.025"), "square_size_m: expected a length in metres"),
    ],
)
def test_chessboard_rejects_invalid_arguments(args, match):
    with pytest.raises(InvalidInputError, match=match):
        Chessboard(*args)


def test_chessboard_object_points_reject_out_of_range_ids():
    with pytest.raises(
        InvalidInputError, match=r"corner ids: expected integers in 0\.\.53, got \[54\]"
    ):
        Chessboard((9, 6), 0.025).object_points([0, 54])


# ---- detection on rendered images -----------------------------------------------------------
def test_chessboard_detect_finds_rendered_corners_where_the_texture_mapping_says():
    board = Chessboard((9, 6), 0.025)
    tex = render_texture(board, pixels_per_m=1234.567, margin_m=0.03)

    detection = board.detect(tex.image)

    np.testing.assert_array_equal(detection.ids, np.arange(54))
    truth = tex.pixels_from_points(detection.object_points)
    assert rms_px(detection.pixels, truth) < 0.05


@pytest.mark.parametrize("quad", [TILTED, STRONG])
def test_chessboard_detect_is_subpixel_accurate_on_perspective_views(quad):
    board = Chessboard((9, 6), 0.025)
    tex = texture(board, pixels_per_m=4000.0)
    homography = homography_to_quad(tex, quad)
    image = warped_view(tex, homography, (640, 480))

    detection = board.detect(image)

    assert len(detection) == 54
    assert rms_px(detection.pixels, truth_pixels(tex, homography, detection.object_points)) <= 0.1


def test_chessboard_detect_refines_a_large_image_at_full_resolution():
    board = Chessboard((9, 6), 0.025)
    tex = texture(board, pixels_per_m=12000.0)
    quad = [[400, 300], [2100, 420], [2050, 1600], [350, 1500]]
    homography = homography_to_quad(tex, quad)
    image = warped_view(tex, homography, (2400, 1800), blur_px=0.8)

    detection = board.detect(image)

    assert rms_px(detection.pixels, truth_pixels(tex, homography, detection.object_points)) <= 0.1


@pytest.mark.parametrize("turns", [1, 2, 3])
def test_chessboard_detect_numbers_an_asymmetric_board_the_same_in_any_orientation(turns):
    board = Chessboard((9, 6), 0.025)
    tex = render_texture(board, pixels_per_m=2000.0, margin_m=0.03)
    h, w = tex.image.shape
    image = np.rot90(tex.image, turns).copy()

    detection = board.detect(image)

    truth = tex.pixels_from_points(detection.object_points)
    for _ in range(turns):  # rot90 (counter-clockwise) maps (u, v) -> (v, w' - 1 - u)
        truth = np.column_stack([truth[:, 1], w - 1 - truth[:, 0]])
        w, h = h, w
    assert rms_px(detection.pixels, truth) < 0.1


def test_chessboard_flip_detection_repairs_a_symmetric_board_turned_half_way():
    board = Chessboard((8, 6), 0.03)
    tex = render_texture(board, pixels_per_m=1500.0, margin_m=0.04)
    h, w = tex.image.shape
    turned = tex.image[::-1, ::-1].copy()  # 180° turn: (u, v) -> (w - 1 - u, h - 1 - v)

    detection = board.detect(turned)

    truth = tex.pixels_from_points(detection.object_points)
    truth_turned = np.column_stack([w - 1 - truth[:, 0], h - 1 - truth[:, 1]])
    assert rms_px(detection.pixels, truth_turned) > 10.0  # numbered from the other end
    flipped = board.flip_detection(detection)
    truth = tex.pixels_from_points(flipped.object_points)
    truth_turned = np.column_stack([w - 1 - truth[:, 0], h - 1 - truth[:, 1]])
    assert rms_px(flipped.pixels, truth_turned) < 0.1


def test_chessboard_detect_accepts_grey_bgr_and_rgb_images():
    board = Chessboard((9, 6), 0.025)
    gray = render_texture(board, pixels_per_m=1500.0, margin_m=0.03).image
    bgr = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)

    results = [board.detect(img) for img in (gray, bgr, bgr[:, :, ::-1].copy(), gray[:, :, None])]

    for result in results[1:]:
        np.testing.assert_allclose(result.pixels, results[0].pixels, atol=1e-6)


def test_chessboard_detect_raises_with_reason_when_no_board(rng):
    board = Chessboard((9, 6), 0.025)
    noise = rng.integers(0, 256, (480, 640), dtype=np.uint8)

    with pytest.raises(TargetNotFoundError, match=r"^no chessboard 9x6 found$"):
        board.detect(noise)
    with pytest.raises(TargetNotFoundError, match="no chessboard 9x6 found"):
        board.detect(np.full((480, 640), 200, np.uint8))


def test_chessboard_detect_rejects_a_board_of_another_size():
    image = render_texture(Chessboard((7, 5), 0.03), pixels_per_m=1500, margin_m=0.03).image

    with pytest.raises(TargetNotFoundError, match="no chessboard 9x6 found"):
        Chessboard((9, 6), 0.03).detect(image)


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((100, 100), np.float32), "image: expected dtype uint8, got float32"),
        (np.zeros((100, 100, 2), np.uint8), r"image: expected shape .* got \(100, 100, 2\)"),
        (np.zeros((4, 100), np.uint8), "image: expected at least 8x8 pixels"),
    ],
)
def test_chessboard_detect_rejects_invalid_images(image, match):
    with pytest.raises(InvalidInputError, match=match):
        Chessboard((9, 6), 0.025).detect(image)


def test_chessboard_detect_returns_a_detection_for_low_contrast_images():
    board = Chessboard((9, 6), 0.025)
    tex = render_texture(board, pixels_per_m=1500.0, margin_m=0.03)
    dim = (40 + tex.image.astype(np.float64) * (50 / 255)).astype(np.uint8)  # greys 40..90

    detection = board.detect(dim)

    assert isinstance(detection, Detection)
    assert rms_px(detection.pixels, tex.pixels_from_points(detection.object_points)) < 0.1


# ---- real data ------------------------------------------------------------------------------
def test_chessboard_detects_all_88_tabb_images_numbered_like_plain_opencv():
    root = shared_data("tabb_rwhec_ds1")
    board = Chessboard((8, 6), 0.0285)
    max_diff = []
    for k in range(88):
        gray = cv2.imread(str(root / f"image{k:02d}.png"), cv2.IMREAD_GRAYSCALE)
        detection = board.detect(gray)
        plain = _plain(gray, (8, 6))
        assert plain is not None
        assert len(detection) == 48
        # Same numbering as OpenCV's full-resolution detector (no extra flips).
        max_diff.append(np.abs(detection.pixels - plain).max())
    assert max(max_diff) < 1.0
    assert np.median(max_diff) < 0.3


def test_chessboard_detects_all_13_opencv_left_images():
    root = shared_data("opencv_left_right_chessboard")
    board = Chessboard((9, 6), 1.0)
    found = 0
    for k in (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14):
        gray = cv2.imread(str(root / f"left{k:02d}.jpg"), cv2.IMREAD_GRAYSCALE)
        detection = board.detect(gray)
        plain = _plain(gray, (9, 6))
        assert plain is not None
        assert np.abs(detection.pixels - plain).max() < 1.0
        found += 1
    assert found == 13


def test_chessboard_detect_rejects_a_real_image_cropped_off_the_board():
    root = shared_data("opencv_left_right_chessboard")
    gray = cv2.imread(str(root / "left01.jpg"), cv2.IMREAD_GRAYSCALE)

    with pytest.raises(TargetNotFoundError, match="no chessboard 9x6 found"):
        Chessboard((9, 6), 1.0).detect(gray[:, :200].copy())
