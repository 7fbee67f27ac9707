"""Robot-world methods (SHAH, LI): frame mapping onto OpenCV for both setups."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handeye.choices import Method, Setup
from handeye.errors import DegenerateMotionError, InvalidInputError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers import EyeInHandResult, EyeToHandResult, pnp_candidates, solve_robot_world
from handeye.solvers.robot_world import robot_world_chain
from helpers import assert_pose_close

EXACT_TOL = 1e-8


def _scene(setup: Setup, **kwargs: float):
    return make_scene(SceneConfig(setup=setup, **kwargs), rng=np.random.default_rng(7))


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("method", [Method.SHAH, Method.LI])
def test_solve_robot_world_noise_free_recovers_mount_and_target(
    setup: Setup, method: Method
) -> None:
    scene = _scene(setup, pixel_noise_px=0.0)
    result = solve_robot_world(
        scene.base_T_flange, scene.camera_T_target_true, setup=setup, method=method
    )
    expected_type = EyeInHandResult if setup is Setup.EYE_IN_HAND else EyeToHandResult
    assert isinstance(result, expected_type)
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=EXACT_TOL, trans_tol_m=EXACT_TOL)
    assert_pose_close(
        result.target_pose, scene.target_pose, rot_tol_rad=EXACT_TOL, trans_tol_m=EXACT_TOL
    )


def test_robot_world_chain_matches_direct_opencv_mapping() -> None:
    # Eye-to-hand, mapping (a) of the industrial data set's notes: world2cam = camera_T_target,
    # base2gripper = base_T_flange as measured; outputs camera_T_base and target_T_flange.
    scene = _scene(Setup.EYE_TO_HAND, pixel_noise_px=0.0)
    r_b2w, t_b2w, r_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(
        R_world2cam=[np.array(c.rotation) for c in scene.camera_T_target_true],
        t_world2cam=[np.array(c.translation).reshape(3, 1) for c in scene.camera_T_target_true],
        R_base2gripper=[np.array(p.rotation) for p in scene.base_T_flange],
        t_base2gripper=[np.array(p.translation).reshape(3, 1) for p in scene.base_T_flange],
        method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    )
    camera_T_base = Pose(r_g2c, t_g2c.ravel())
    target_T_flange = Pose(r_b2w, t_b2w.ravel())
    chain = [p.inverse() for p in scene.base_T_flange]
    mount, target = robot_world_chain(chain, scene.camera_T_target_true, Method.SHAH)
    tol = {"rot_tol_rad": EXACT_TOL, "trans_tol_m": EXACT_TOL}
    assert_pose_close(mount, camera_T_base.inverse(), **tol)
    assert_pose_close(target, target_T_flange.inverse(), **tol)


def test_solve_robot_world_noisy_shah_beats_li_in_translation() -> None:
    # Field notes 2.3: SHAH is the best closed form in translation, LI among the worst.
    shah, li = [], []
    for seed in range(20):
        scene = make_scene(SceneConfig(pixel_noise_px=0.5), rng=np.random.default_rng(300 + seed))
        cams = [pnp_candidates(scene.camera, d).best for d in scene.detections]
        for method, errors in ((Method.SHAH, shah), (Method.LI, li)):
            result = solve_robot_world(
                scene.base_T_flange, cams, setup=Setup.EYE_IN_HAND, method=method
            )
            errors.append(result.mount.translation_distance_to(scene.mount))
    assert np.mean(shah) < np.mean(li)
    assert np.mean(shah) < 0.002


def test_solve_robot_world_rejects_hand_eye_method() -> None:
    scene = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    with pytest.raises(InvalidInputError, match=r"expected a robot-world method.*got PARK"):
        solve_robot_world(
            scene.base_T_flange, scene.camera_T_target_true, setup=Setup.EYE_IN_HAND, method="park"
        )


def test_solve_robot_world_degenerate_inputs_raise() -> None:
    scene = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    with pytest.raises(DegenerateMotionError, match="got 2") as info:
        solve_robot_world(
            scene.base_T_flange[:2], scene.camera_T_target_true[:2], setup=Setup.EYE_IN_HAND
        )
    assert info.value.n_pairs == 1
    assert info.value.rotation_spread_rad == 0.0
