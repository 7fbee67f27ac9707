"""CameraModel: projection against OpenCV, rescaling convention, serialisation, validation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose

CAMERA = CameraModel.from_focal(
    640, 480, 610.0, 612.0, 318.5, 242.25, dist=[-0.12, 0.08, 0.0007, -0.0004, -0.02]
)


def _points_in_front(rng: np.random.Generator, n: int) -> np.ndarray:
    xy = rng.uniform(-0.3, 0.3, size=(n, 2))
    z = rng.uniform(0.5, 2.0, size=(n, 1))
    return np.hstack([xy * z, z])


def test_camera_project_matches_cv2_project_points(rng: np.random.Generator):
    points = _points_in_front(rng, 50)
    expected, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), CAMERA.K, CAMERA.dist)
    np.testing.assert_allclose(CAMERA.project(points), expected.reshape(-1, 2), atol=1e-9)
    assert CAMERA.project(np.zeros((0, 3))).shape == (0, 2)


def test_camera_project_target_matches_cv2_with_rvec_tvec(rng: np.random.Generator):
    camera_T_target = Pose.from_rotvec([0.2, -0.3, 0.1], [0.05, -0.02, 0.8])
    object_points = np.column_stack([rng.uniform(-0.1, 0.1, (30, 2)), np.zeros(30)])
    expected, _ = cv2.projectPoints(
        object_points, camera_T_target.rotvec, camera_T_target.translation, CAMERA.K, CAMERA.dist
    )
    np.testing.assert_allclose(
        CAMERA.project_target(camera_T_target, object_points), expected.reshape(-1, 2), atol=1e-9
    )


def test_camera_undistort_inverts_project(rng: np.random.Generator):
    points = _points_in_front(rng, 40)
    normalised = CAMERA.undistort_points(CAMERA.project(points))
    np.testing.assert_allclose(normalised, points[:, :2] / points[:, 2:], atol=1e-6)


@pytest.mark.parametrize(
    ("scale", "width", "height"), [(2, 1280, 960), (0.5, 320, 240), (3, 1920, 1440)]
)
def test_camera_rescaled_uses_pixel_centre_convention(scale: float, width: int, height: int):
    scaled = CAMERA.rescaled(width, height)

    assert (scaled.width, scaled.height) == (width, height)
    assert scaled.fx == pytest.approx(CAMERA.fx * scale)
    assert scaled.fy == pytest.approx(CAMERA.fy * scale)
    assert scaled.cx == pytest.approx((CAMERA.cx + 0.5) * scale - 0.5)
    assert scaled.cy == pytest.approx((CAMERA.cy + 0.5) * scale - 0.5)
    np.testing.assert_array_equal(scaled.dist, CAMERA.dist)
    # The same ray lands on the same physical spot: (u + 0.5) * s - 0.5.
    points = _points_in_front(np.random.default_rng(7), 25)
    np.testing.assert_allclose(
        scaled.project(points), (CAMERA.project(points) + 0.5) * scale - 0.5, atol=1e-9
    )


def test_camera_rescaled_doubles_k_by_hand():
    camera = CameraModel.from_focal(640, 480, 500.0, 500.0, 319.5, 239.5)
    doubled = camera.rescaled(1280, 960)
    np.testing.assert_allclose(
        doubled.K, [[1000.0, 0.0, 639.5], [0.0, 1000.0, 479.5], [0.0, 0.0, 1.0]], atol=1e-12
    )
    back = doubled.rescaled(640, 480)
    np.testing.assert_allclose(back.K, camera.K, atol=1e-12)


def test_camera_rescaled_rejects_aspect_change():
    with pytest.raises(
        InvalidInputError, match=r"cannot rescale .*640x480 to 1280x480.*equal x/y scale factors"
    ):
        CAMERA.rescaled(1280, 480)


def test_camera_dict_round_trip():
    data = CAMERA.as_dict()
    assert set(data) == {"width", "height", "K", "dist"}
    back = CameraModel.from_dict(data)
    assert (back.width, back.height) == (640, 480)
    np.testing.assert_array_equal(back.K, CAMERA.K)
    np.testing.assert_array_equal(back.dist, CAMERA.dist)
    without_dist = CameraModel.from_dict({k: v for k, v in data.items() if k != "dist"})
    assert without_dist.dist.shape == (0,)


def test_camera_accessors_and_dist5():
    assert (CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy) == (610.0, 612.0, 318.5, 242.25)
    four = CameraModel.from_focal(640, 480, 500.0, 500.0, 320.0, 240.0, dist=[0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(four.dist5, [0.1, 0.2, 0.3, 0.4, 0.0])
    eight = CameraModel.from_focal(640, 480, 500.0, 500.0, 320.0, 240.0, dist=np.arange(8.0))
    np.testing.assert_array_equal(eight.dist5, np.arange(8.0))
    assert not CAMERA.K.flags.writeable
    assert not CAMERA.dist.flags.writeable


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width": 0}, r"camera: expected positive width and height, got 0x480"),
        ({"K": np.eye(2)}, r"camera.K: expected a finite 3x3 matrix, got shape \(2, 2\)"),
        ({"K": np.full((3, 3), np.nan)}, r"camera.K: expected a finite 3x3 matrix"),
        ({"K": np.diag([-1.0, 1.0, 1.0])}, r"camera.K: expected .*fx, fy > 0"),
        ({"K": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.5, 1.0]]}, r"camera.K: expected"),
        ({"K": np.diag([1.0, 1.0, 2.0])}, r"camera.K: expected"),
        ({"dist": [0.1, 0.2, 0.3]}, r"camera.dist: expected \(0, 4, 5, 8, 12, 14\)"),
        ({"dist": [0.1, np.inf, 0.0, 0.0]}, r"camera.dist: expected .* finite"),
    ],
)
def test_camera_rejects_invalid(kwargs: dict[str, object], match: str):
    args: dict[str, object] = {
        "width": 640,
        "height": 480,
        "K": np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]]),
        "dist": np.zeros(5),
    }
    args.update(kwargs)
    with pytest.raises(InvalidInputError, match=match):
        CameraModel(**args)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ([1, 2, 3], r"^intrinsics: expected an object with width, height, K, dist, got list"),
        ({"width": 640, "height": 480}, r"^intrinsics\.K: missing"),
        (
            {"width": "wide", "height": 480, "K": np.eye(3).tolist()},
            r"^intrinsics: invalid literal",
        ),
    ],
)
def test_camera_from_dict_names_where(data: object, match: str):
    with pytest.raises(InvalidInputError, match=match):
        CameraModel.from_dict(data, where="intrinsics")  # type: ignore[arg-type]
