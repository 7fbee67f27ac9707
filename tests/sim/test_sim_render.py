"""Rendered target images: detection by the ordinary detectors, sub-pixel accuracy, failures."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.sim import ImageNoise, camera_rays, render_target
from handeye.targets.aprilgrid import AprilGrid
from handeye.targets.base import Target
from handeye.targets.charuco import Charuco
from handeye.targets.chessboard import Chessboard
from handeye.targets.render import target_extent_m

CAMERA = CameraModel.from_focal(
    1280, 720, 900.0, 900.0, 639.5, 359.5, dist=[-0.1, 0.05, 0.0005, -0.0003, 0.0]
)
CHESSBOARD = Chessboard((9, 6), 0.03)
CHARUCO = Charuco((8, 6), 0.04, 0.03)
APRILGRID = AprilGrid((6, 4), 0.04, 0.012)


def _view(target: Target, distance_m: float, tilt_rad: float, roll_rad: float = 0.3) -> Pose:
    """Target centre straight ahead at `distance_m`, tilted about the camera x axis."""
    x0, y0, x1, y1 = target_extent_m(target)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    rotation = Pose.from_rotvec([tilt_rad, 0.1, roll_rad], np.zeros(3)).rotation
    return Pose(rotation, np.array([0.01, -0.01, distance_m]) - rotation @ centre)


def _rms_error(target: Target, image: np.ndarray, view: Pose) -> tuple[int, float]:
    detection = target.detect(image)
    truth = CAMERA.project_target(view, detection.object_points)
    return len(detection), float(np.sqrt(np.mean(np.sum((detection.pixels - truth) ** 2, axis=1))))


@pytest.mark.parametrize(
    ("target", "distance_m", "tilt_rad"),
    [
        (CHESSBOARD, 0.35, 0.0),
        (CHESSBOARD, 0.6, 0.4),
        (CHESSBOARD, 1.0, 0.7),
        (CHARUCO, 0.5, 0.0),
        (CHARUCO, 0.8, 0.5),
    ],
    ids=["chess-near", "chess-tilted", "chess-far-oblique", "charuco-near", "charuco-tilted"],
)
def test_render_sharp_views_give_corners_within_a_tenth_of_a_pixel(
    target: Target, distance_m: float, tilt_rad: float
) -> None:
    view = _view(target, distance_m, tilt_rad)
    image = render_target(target, CAMERA, view, rng=np.random.default_rng(0))
    assert image.dtype == np.uint8
    assert image.shape == (CAMERA.height, CAMERA.width)
    n, rms = _rms_error(target, image, view)
    assert n == target.n_corners
    assert rms <= 0.1


def test_render_aprilgrid_is_detected() -> None:
    view = _view(APRILGRID, 0.6, 0.3)
    n, rms = _rms_error(
        APRILGRID, render_target(APRILGRID, CAMERA, view, rng=np.random.default_rng(0)), view
    )
    assert n == APRILGRID.n_corners
    assert rms < 0.3


def test_render_realistic_noise_still_detects_with_sub_pixel_accuracy() -> None:
    view = _view(CHESSBOARD, 0.6, 0.3)
    image = render_target(
        CHESSBOARD, CAMERA, view, rng=np.random.default_rng(1), noise=ImageNoise.realistic()
    )
    n, rms = _rms_error(CHESSBOARD, image, view)
    assert n == CHESSBOARD.n_corners
    assert rms < 0.25


def test_render_noise_is_seeded_and_changes_the_image() -> None:
    view = _view(CHESSBOARD, 0.6, 0.3)
    noise = ImageNoise(read_noise_std=3.0, shot_noise_gain=0.1)
    a = render_target(CHESSBOARD, CAMERA, view, rng=np.random.default_rng(7), noise=noise)
    b = render_target(CHESSBOARD, CAMERA, view, rng=np.random.default_rng(7), noise=noise)
    sharp = render_target(CHESSBOARD, CAMERA, view, rng=np.random.default_rng(7))
    assert np.array_equal(a, b)
    diff = a.astype(float) - sharp.astype(float)
    assert 2.0 < float(np.std(diff)) < 6.0
    assert abs(float(np.mean(diff))) < 0.5


def test_render_exposure_vignetting_and_blur_act_as_named() -> None:
    view = _view(CHESSBOARD, 0.6, 0.0)
    rng = np.random.default_rng(0)
    sharp = render_target(CHESSBOARD, CAMERA, view, rng=rng).astype(float)
    dark = render_target(CHESSBOARD, CAMERA, view, rng=rng, noise=ImageNoise(exposure=0.5)).astype(
        float
    )
    assert np.allclose(dark, np.clip(np.rint(sharp * 0.5), 0, 255), atol=1.0)
    vignetted = render_target(CHESSBOARD, CAMERA, view, rng=rng, noise=ImageNoise(vignetting=0.3))
    assert vignetted[0, 0] < 0.75 * sharp[0, 0]  # background in the corner dims by ~30 %
    assert abs(float(vignetted[360, 640]) - sharp[360, 640]) <= 1.0
    blurred = render_target(CHESSBOARD, CAMERA, view, rng=rng, noise=ImageNoise(blur_sigma_px=2.0))
    gradient = lambda im: float(np.abs(np.diff(np.asarray(im, float), axis=1)).max())  # noqa: E731 - local helper
    assert gradient(blurred) < 0.6 * gradient(sharp)


def test_render_anti_aliases_a_distant_board() -> None:
    # At 3 m a 6 mm square is 1.8 px wide: without filtering the centre would alias.
    tiny = Chessboard((9, 6), 0.006)
    view = _view(tiny, 3.0, 0.0, roll_rad=0.0)
    image = render_target(tiny, CAMERA, view, rng=np.random.default_rng(0))
    centre = CAMERA.project_target(view, np.array([[0.024, 0.015, 0.0]]))[0]
    u, v = round(float(centre[0])), round(float(centre[1]))
    patch = image[v - 3 : v + 4, u - 3 : u + 4].astype(float)
    assert abs(float(patch.mean()) - 127.5) < 20.0
    assert float(patch.std()) < 40.0


def test_render_views_without_the_target_fail_detection() -> None:
    rng = np.random.default_rng(0)
    behind = Pose(np.eye(3), np.array([0.0, 0.0, -0.5]))
    image = render_target(CHESSBOARD, CAMERA, behind, rng=rng, background_level=70)
    assert np.all(image == 70)
    with pytest.raises(TargetNotFoundError):
        CHESSBOARD.detect(image)
    aside = _view(CHESSBOARD, 0.5, 0.0)
    aside = Pose(aside.rotation, aside.translation + np.array([0.6, 0.0, 0.0]))
    with pytest.raises(TargetNotFoundError):
        CHESSBOARD.detect(render_target(CHESSBOARD, CAMERA, aside, rng=rng))
    edge_on = _view(CHESSBOARD, 0.6, np.deg2rad(88.0))
    with pytest.raises(TargetNotFoundError):
        CHESSBOARD.detect(render_target(CHESSBOARD, CAMERA, edge_on, rng=rng))


def test_render_image_is_png_encodable() -> None:
    image = render_target(
        CHESSBOARD, CAMERA, _view(CHESSBOARD, 0.5, 0.2), rng=np.random.default_rng(0)
    )
    ok, buffer = cv2.imencode(".png", image)
    assert ok
    assert np.array_equal(cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED), image)


def test_render_camera_rays_invert_the_distortion() -> None:
    xs, ys = camera_rays(CAMERA)
    assert xs.shape == (CAMERA.height, CAMERA.width)
    pixels = np.array([[0, 0], [1279, 719], [640, 100], [10, 700]])
    rays = np.column_stack(
        [xs[pixels[:, 1], pixels[:, 0]], ys[pixels[:, 1], pixels[:, 0]], np.ones(4)]
    )
    assert np.allclose(CAMERA.project(rays), pixels, atol=1e-3)


def test_render_rejects_bad_settings() -> None:
    view = _view(CHESSBOARD, 0.5, 0.0)
    with pytest.raises(InvalidInputError, match="margin_m >= 0"):
        render_target(CHESSBOARD, CAMERA, view, rng=np.random.default_rng(0), margin_m=-0.01)
    with pytest.raises(InvalidInputError, match=r"background_level in 0\.\.255"):
        render_target(CHESSBOARD, CAMERA, view, rng=np.random.default_rng(0), background_level=300)
    with pytest.raises(InvalidInputError, match="vignetting"):
        ImageNoise(vignetting=1.5)
    with pytest.raises(InvalidInputError, match="blur_sigma_px"):
        ImageNoise(blur_sigma_px=-1.0)


def test_render_board_partly_behind_the_camera_shows_only_the_front_part() -> None:
    view = Pose.from_rotvec([np.deg2rad(60.0), 0.0, 0.0], [-0.12, -0.1, -0.03])
    depth = view.apply(CHESSBOARD.object_points(np.arange(CHESSBOARD.n_corners)))[:, 2]
    assert depth.min() < 0.0 < depth.max()  # the board straddles the camera plane
    image = render_target(CHESSBOARD, CAMERA, view, rng=np.random.default_rng(0))
    points = CHESSBOARD.object_points(np.arange(CHESSBOARD.n_corners))
    front = points[depth > 0.08]
    middle = front[np.argmin(np.abs(view.apply(front)[:, 0]))]
    corner = CAMERA.project_target(view, middle[None])[0]
    u, v = round(float(corner[0])), round(float(corner[1]))
    assert 5 <= u < CAMERA.width - 5
    assert 5 <= v < CAMERA.height - 5
    patch = image[v - 4 : v + 5, u - 4 : u + 5]
    assert patch.min() < 40 < 215 < patch.max()  # a chessboard corner is there
    with pytest.raises(TargetNotFoundError):
        CHESSBOARD.detect(image)
