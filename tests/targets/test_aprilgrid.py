"""AprilGrid: GridBoard conventions, layout, detection accuracy (full, partial, warped, blurred)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.targets import AprilGrid, render_texture
from helpers.target_views import homography_to_quad, rms_px, texture, truth_pixels, warped_view

TILTED = [[100, 80], [560, 120], [540, 420], [90, 400]]
STRONG = [[150, 60], [500, 100], [600, 430], [40, 380]]


def test_aprilgrid_object_points_match_the_opencv_grid_board():
    grid = AprilGrid((6, 5), 0.04, 0.012)
    ids = np.arange(grid.n_corners)

    expected = np.concatenate(grid.cv_board().getObjPoints())

    np.testing.assert_allclose(grid.object_points(ids), expected, atol=1e-7)
    np.testing.assert_array_equal(grid.cv_board().getIds().reshape(-1), np.arange(30))
    np.testing.assert_allclose(grid.object_points([4 * 7 + 2]), [[0.092, 0.092, 0.0]])


def test_aprilgrid_as_dict_is_the_dataset_format():
    assert AprilGrid((6, 6), 0.04, 0.012).as_dict() == {
        "type": "aprilgrid",
        "tags": [6, 6],
        "tag_size_m": 0.04,
        "tag_spacing_m": 0.012,
        "family": "tag36h11",
    }


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (((1, 1), 0.04, 0.01), "aprilgrid.tags: expected at least 2 tags, got 1x1"),
        (((6, 6), 0.04, 0.0), "aprilgrid.tag_spacing_m: expected a finite length > 0 m"),
        (
            ((6, 6), 0.04, 0.01, "tag99h1"),
            r"aprilgrid.family: expected an AprilTag family \(tag16h5, ",
        ),
        (((10, 10), 0.04, 0.01, "tag16h5"), "aprilgrid.tags: 10x10 needs 100 tags, tag16h5 has 30"),
    ],
)
def test_aprilgrid_rejects_invalid_arguments(args, match):
    with pytest.raises(InvalidInputError, match=match):
        AprilGrid(*args)


def test_aprilgrid_render_matches_opencv_generate_image():
    grid = AprilGrid((4, 3), 0.04, 0.01)
    tex = render_texture(grid, pixels_per_m=2000.0)  # 10 px bit cells, 20 px gaps

    reference = grid.cv_board().generateImage(
        (tex.width_px, tex.height_px), marginSize=0, borderBits=1
    )

    assert np.count_nonzero(np.abs(reference.astype(int) - tex.image) > 1) == 0


@pytest.mark.parametrize("blur_px", [0.0, 1.0])
def test_aprilgrid_detect_corners_sit_on_the_rendered_tag_corners(blur_px):
    grid = AprilGrid((6, 5), 0.04, 0.012)
    tex = render_texture(grid, pixels_per_m=1234.567, margin_m=0.02)
    image = cv2.GaussianBlur(tex.image, (0, 0), blur_px) if blur_px else tex.image

    detection = grid.detect(image)

    np.testing.assert_array_equal(detection.ids, np.arange(120))
    assert rms_px(detection.pixels, tex.pixels_from_points(detection.object_points)) < 0.05


@pytest.mark.parametrize(("quad", "blur_px"), [(TILTED, 0.0), (STRONG, 0.0), (TILTED, 0.8)])
def test_aprilgrid_detect_is_subpixel_accurate_on_perspective_views(quad, blur_px):
    grid = AprilGrid((6, 5), 0.04, 0.012)
    tex = texture(grid, pixels_per_m=4000.0)
    homography = homography_to_quad(tex, quad)
    image = warped_view(tex, homography, (640, 480), blur_px=blur_px)

    detection = grid.detect(image)

    assert len(detection) == grid.n_corners
    assert rms_px(detection.pixels, truth_pixels(tex, homography, detection.object_points)) <= 0.1


def test_aprilgrid_detect_accepts_a_partial_view():
    grid = AprilGrid((6, 5), 0.04, 0.012)
    tex = texture(grid, pixels_per_m=4000.0)
    homography = homography_to_quad(tex, [[-300, 60], [600, 60], [600, 420], [-300, 420]])
    image = warped_view(tex, homography, (640, 480))

    detection = grid.detect(image)

    assert grid.min_corners <= len(detection) < grid.n_corners
    assert np.all(detection.ids % 4 == np.tile(np.arange(4), len(detection) // 4))
    assert rms_px(detection.pixels, truth_pixels(tex, homography, detection.object_points)) <= 0.1


def test_aprilgrid_detect_reports_a_single_tag():
    grid = AprilGrid((3, 1), 0.04, 0.02)
    tex = render_texture(grid, pixels_per_m=2000.0, margin_m=0.02)
    one_tag = tex.image[:, : int(0.07 * 2000)].copy()

    with pytest.raises(
        TargetNotFoundError, match=r"only 1 AprilGrid tag\(s\) found \(4 corners\), need >= 8"
    ):
        grid.detect(one_tag)


def test_aprilgrid_detect_ignores_tags_outside_the_grid():
    big = AprilGrid((6, 5), 0.04, 0.012)
    image = render_texture(big, pixels_per_m=1500.0, margin_m=0.02).image

    detection = AprilGrid((3, 2), 0.04, 0.012).detect(image)

    np.testing.assert_array_equal(np.unique(detection.ids // 4), np.arange(6))


def test_aprilgrid_detect_raises_when_no_tags(rng):
    with pytest.raises(TargetNotFoundError, match="no tag36h11 tags of the AprilGrid 6x5 found"):
        AprilGrid((6, 5), 0.04, 0.012).detect(np.full((480, 640), 255, np.uint8))


def test_aprilgrid_detect_stays_accurate_on_noisy_blurred_views(rng):
    grid = AprilGrid((6, 5), 0.04, 0.012)
    tex = texture(grid, pixels_per_m=4000.0)
    homography = homography_to_quad(tex, STRONG)
    clean = warped_view(tex, homography, (640, 480), blur_px=0.7).astype(np.float64)
    image = np.clip(clean + rng.normal(0.0, 5.0, clean.shape), 0, 255).astype(np.uint8)

    detection = grid.detect(image)

    assert len(detection) == grid.n_corners
    assert rms_px(detection.pixels, truth_pixels(tex, homography, detection.object_points)) <= 0.1
