"""Texture rendering: exact area coverage and the pixel mapping of TargetTexture."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.targets import AprilGrid, Charuco, Chessboard, TargetTexture, render_texture
from handeye.targets.render import MAX_TEXTURE_PIXELS, rasterize, target_extent_m
from helpers.target_views import rms_px

PPM = 1234.567  # deliberately not a divisor of any square size: edges fall inside pixels


def test_render_texture_places_the_board_origin_by_the_documented_mapping():
    board = Chessboard((9, 6), 0.025)

    tex = render_texture(board, pixels_per_m=PPM, margin_m=0.01)

    assert tex.origin_m == pytest.approx((-0.035, -0.035))
    assert tex.pixels_per_m == PPM
    np.testing.assert_allclose(
        tex.pixels_from_points([[0.0, 0.0, 0.0], [0.2, 0.125, 0.0]]),
        [[0.035 * PPM - 0.5, 0.035 * PPM - 0.5], [0.235 * PPM - 0.5, 0.16 * PPM - 0.5]],
    )
    assert tex.width_px == int(np.ceil(0.27 * PPM))
    assert tex.size_m[0] >= 0.27


def test_render_texture_edges_are_exact_to_the_grey_level_quantisation():
    board = Chessboard((9, 6), 0.025)
    tex = render_texture(board, pixels_per_m=PPM, margin_m=0.01)
    image = tex.image.astype(np.float64) / 255.0
    row = round((-0.0125 - tex.origin_m[1]) * PPM)  # middle of the first row of squares

    darkness = 1.0 - image[row]
    # Left edge of the first (black) square at x = -s: pixel k holds k + 1 - e of black.
    edge = (-0.025 - tex.origin_m[0]) * PPM
    k = int(np.floor(edge))
    assert k + 1 - darkness[k] == pytest.approx(edge, abs=1 / 255)
    # Total black length along the row: 5 black squares of 25 mm.
    assert darkness.sum() == pytest.approx(5 * 0.025 * PPM, abs=len(darkness) / 510)


@pytest.mark.parametrize(
    "target",
    [
        Chessboard((9, 6), 0.025),
        Chessboard((8, 6), 0.0285),
        Charuco((12, 9), 0.06, 0.045),
        Charuco((5, 7), 0.036195, 0.018256, "DICT_6X6_250"),
        AprilGrid((6, 5), 0.04, 0.012),
    ],
    ids=repr,
)
def test_render_texture_detected_corners_sit_where_the_mapping_says(target):
    tex = render_texture(target, pixels_per_m=PPM * 3, margin_m=0.02)
    # A light blur removes cornerSubPix's bias on perfectly sharp edges; it moves no corner.
    image = cv2.GaussianBlur(tex.image, (0, 0), 1.5)

    detection = target.detect(image)

    assert len(detection) == target.n_corners
    assert rms_px(detection.pixels, tex.pixels_from_points(detection.object_points)) < 0.05


def test_render_texture_covers_the_target_extent_plus_margin():
    grid = AprilGrid((3, 2), 0.04, 0.01)

    extent = target_extent_m(grid)
    tex = render_texture(grid, pixels_per_m=1000.0, margin_m=0.005)

    assert extent == pytest.approx((0.0, 0.0, 0.14, 0.09))
    assert tex.image.shape == (100, 150)
    assert tex.image[:5].min() == 255
    assert tex.image[:, :5].min() == 255
    assert tex.image[5:10, 5:10].max() == 0  # tag 0's black border starts at the margin


def test_target_texture_is_read_only_and_validated():
    tex = render_texture(Chessboard((3, 3), 0.01), pixels_per_m=1000.0)

    with pytest.raises(ValueError, match="read-only"):
        tex.image[0, 0] = 1
    with pytest.raises(
        InvalidInputError, match=r"texture\.pixels_per_m: expected a finite value > 0"
    ):
        TargetTexture(tex.image, 0.0, (0.0, 0.0))
    with pytest.raises(InvalidInputError, match=r"texture.image: expected a grey \(H, W\) image"):
        TargetTexture(np.zeros((4, 4, 3), np.uint8), 1.0, (0.0, 0.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pixels_per_m": -1.0}, "pixels_per_m: expected a finite number > 0"),
        ({"pixels_per_m": 1000.0, "margin_m": -0.1}, "margin_m: expected a finite length >= 0"),
        ({"pixels_per_m": 1e7}, f"exceeds {MAX_TEXTURE_PIXELS} pixels"),
    ],
)
def test_render_texture_rejects_invalid_arguments(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        render_texture(Chessboard((9, 6), 0.025), **kwargs)


def test_rasterize_overlapping_rectangles_do_not_double_darken():
    rects = np.array([[0.0, 0.0, 2.0, 2.0], [1.0, 1.0, 3.0, 3.0]])

    image = rasterize(rects, origin_m=(0.0, 0.0), pixels_per_m=2.0, width_px=8, height_px=8)

    assert image.min() == 0
    assert image[0, :4].tolist() == [0, 0, 0, 0]
    assert image[3, 5] == 0
    assert image[0, 5] == 255
    assert image[7, 7] == 255
