"""Simulated cells: the rendered view follows the robot's true pose through the true mount."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics import PANDA, UR5E
from handeye.sim import (
    CaptureFailedError,
    RobotNoise,
    make_sim_scene,
    sample_views,
)
from helpers import assert_pose_close


def _pnp(scene, image) -> Pose:
    detection = scene.target.detect(image)
    cam = scene.camera_model
    ok, rvec, tvec = cv2.solvePnP(
        detection.object_points, detection.pixels, cam.K, cam.dist, flags=cv2.SOLVEPNP_ITERATIVE
    )
    assert ok
    return Pose.from_rotvec(rvec.reshape(3), tvec.reshape(3))


@pytest.mark.parametrize("setup", list(Setup), ids=lambda s: s.value)
@pytest.mark.parametrize("model", [UR5E, PANDA], ids=lambda m: m.name)
def test_scene_capture_shows_the_true_view(setup: Setup, model) -> None:
    rng = np.random.default_rng(11)
    scene = make_sim_scene(rng=rng, setup=setup, robot_model=model)
    for flange in sample_views(scene, 3, rng=rng):
        scene.robot.move_to_pose(flange)
        view = scene.camera.true_camera_T_target()
        # The truth chain of the scene's own conventions.
        true_flange = scene.robot.true_flange_pose()
        if setup is Setup.EYE_IN_HAND:
            expected = (true_flange @ scene.mount).inverse() @ scene.target_pose
        else:
            expected = scene.mount.inverse() @ true_flange @ scene.target_pose
        assert_pose_close(view, expected, rot_tol_rad=1e-12, trans_tol_m=1e-12)
        assert_pose_close(
            _pnp(scene, scene.camera.capture()), view, rot_tol_rad=2e-3, trans_tol_m=1e-3
        )


def test_scene_renders_from_the_true_not_the_measured_pose() -> None:
    # A large kinematic error: the image must follow the true flange, not the reported one.
    noise = RobotNoise(dh_length_sigma_m=3e-3, dh_angle_sigma_rad=5e-3)
    rng = np.random.default_rng(2)
    scene = make_sim_scene(rng=rng, robot_noise=noise)
    measured_view = scene.camera_T_target_at(scene.robot.measured_flange_pose())
    true_view = scene.camera.true_camera_T_target()
    assert true_view.translation_distance_to(measured_view) > 2e-3
    seen = _pnp(scene, scene.camera.capture())
    assert seen.translation_distance_to(true_view) < 0.5e-3
    assert seen.translation_distance_to(measured_view) > 1.5e-3


def test_scene_flange_pose_for_view_inverts_the_chain() -> None:
    for setup in Setup:
        scene = make_sim_scene(rng=np.random.default_rng(5), setup=setup)
        view = Pose.from_rotvec([0.1, -0.2, 0.3], [0.02, -0.01, 0.5])
        assert_pose_close(
            scene.camera_T_target_at(scene.flange_pose_for_view(view)),
            view,
            rot_tol_rad=1e-12,
            trans_tol_m=1e-12,
        )


def test_scene_nominal_view_sees_the_whole_target() -> None:
    for setup in Setup:
        scene = make_sim_scene(rng=np.random.default_rng(6), setup=setup)
        detection = scene.target.detect(scene.camera.capture())
        assert len(detection) == scene.target.n_corners
        distance = float(np.linalg.norm(scene.camera.true_camera_T_target().translation))
        assert 0.3 < distance < 0.7


def test_scene_camera_fails_the_first_captures_on_request() -> None:
    scene = make_sim_scene(rng=np.random.default_rng(0), fail_first=2)
    for _ in range(2):
        with pytest.raises(CaptureFailedError, match="simulated capture failure"):
            scene.camera.capture()
    assert scene.camera.capture().shape == (720, 1280)
    assert scene.camera.n_captures == 3
    with pytest.raises(InvalidInputError, match="fail_first >= 0"):
        make_sim_scene(rng=np.random.default_rng(0), fail_first=-1)


def test_scene_sample_views_reports_when_none_fit() -> None:
    scene = make_sim_scene(rng=np.random.default_rng(0))
    with pytest.raises(InvalidInputError, match="found 0 reachable views"):
        sample_views(
            scene, 2, rng=np.random.default_rng(0), distance_range_m=(5.0, 6.0), max_draws=20
        )
