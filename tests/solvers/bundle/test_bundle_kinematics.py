"""Kinematic calibration inside the bundle: simulated arms with DH error, scored on the truth.

Cells come from `handeye.sim.cells.kinematic_cell` (UR5e, 20 poses, 0.02 px corners,
repeatability 10 um / 2e-5 rad, DH error 0.1 mm / 0.01 deg per entry) and are scored against
the mount the data determine. Measured at the commit of this test (seed 0): nominal kinematics
0.38 mm / 0.015 deg from it, kinematic calibration 0.09 mm / 0.006 deg with a reported 1-sigma
of 0.07 mm / 0.005 deg; the Cramér-Rao bound of the model with kinematic entries is 0.08 mm.
"""

from __future__ import annotations

import numpy as np
import pytest

from handeye.geometry import Pose
from handeye.kinematics import UR5E, UR10E
from handeye.kinematics.calibration import KinematicSet
from handeye.setup import Setup
from handeye.sim.cells import KinematicCell, kinematic_cell
from handeye.sim.noise import RobotNoise
from handeye.solvers.bundle import BundleOptions, BundleResult, solve_bundle

START_ERROR = Pose.from_rotvec([0.01, -0.005, 0.0], [0.003, 0.0, -0.002])
"""The start is 0.6 deg and 4 mm off the truth (a closed form is closer)."""


def _solve(cell: KinematicCell, *, joints: bool, kinematics: str = "auto") -> BundleResult:
    return solve_bundle(
        setup=cell.setup,
        base_T_flange=cell.base_T_flange,
        observations=cell.detections,
        camera=cell.camera,
        init_mount=cell.mount @ START_ERROR,
        options=BundleOptions(kinematics=kinematics),
        robot=cell.scene.robot.model if joints else None,
        joints_rad=cell.joints_rad if joints else None,
    )


def _errors_mm_deg(result: BundleResult, cell: KinematicCell) -> tuple[float, float]:
    return (
        1e3 * result.mount.translation_distance_to(cell.mount),
        float(np.degrees(result.mount.rotation_angle_to(cell.mount))),
    )


@pytest.fixture(scope="module")
def dh_cell() -> KinematicCell:
    return kinematic_cell(rng=np.random.default_rng(0), robot_model=UR5E, n_poses=20)


def test_joints_let_the_bundle_calibrate_the_arm_and_find_the_determined_mount(
    dh_cell: KinematicCell,
) -> None:
    nominal = _solve(dh_cell, joints=False)
    calibrated = _solve(dh_cell, joints=True)
    nominal_mm, _ = _errors_mm_deg(nominal, dh_cell)
    err_mm, err_deg = _errors_mm_deg(calibrated, dh_cell)
    assert calibrated.kinematics is not None
    assert calibrated.kinematics.chosen in (KinematicSet.JOINT_OFFSETS, KinematicSet.DH)
    assert err_mm <= 0.15
    assert err_deg <= 0.01
    assert err_mm < 0.5 * nominal_mm
    # The reported 1-sigma (root sum of the axes) covers the error.
    assert err_mm <= 2.0 * 1e3 * float(np.linalg.norm(calibrated.std_trans_m))
    assert err_deg <= 2.0 * float(np.degrees(np.linalg.norm(calibrated.std_rot_rad)))
    assert calibrated.rejected_frames == ()
    # The corrections are reported with their standard deviations, gauge entries left out.
    rc = calibrated.robot_calibration
    assert rc is not None
    assert "joint1.theta_offset_rad" not in rc.names
    assert "joint6.theta_offset_rad" not in rc.names
    assert np.all(rc.std > 0.0)


def test_held_out_frames_choose_the_kinematics_and_a_random_only_robot_gets_none() -> None:
    cell = kinematic_cell(
        rng=np.random.default_rng(1),
        robot_model=UR5E,
        n_poses=20,
        robot_noise=RobotNoise(dh_length_sigma_m=0.0, dh_angle_sigma_rad=0.0),
    )
    result = _solve(cell, joints=True)
    assert result.kinematics is not None
    assert result.kinematics.chosen is KinematicSet.NONE
    assert result.robot_calibration is not None
    assert result.robot_calibration.parameters == ()
    scores = {c.kind: c.heldout_rmse_px for c in result.kinematics.candidates}
    assert set(scores) == {KinematicSet.NONE, KinematicSet.JOINT_OFFSETS, KinematicSet.DH}


def test_a_requested_set_is_fitted_and_missing_joints_turn_calibration_off(
    dh_cell: KinematicCell,
) -> None:
    offsets = _solve(dh_cell, joints=True, kinematics="joint-offsets")
    assert offsets.kinematics is not None
    assert offsets.kinematics.folds == 0
    assert offsets.robot_calibration is not None
    assert offsets.robot_calibration.names == tuple(
        f"joint{j}.theta_offset_rad" for j in (2, 3, 4, 5)
    )
    joints = list(dh_cell.joints_rad)
    joints[3] = None  # type: ignore[call-overload]
    result = solve_bundle(
        setup=Setup.EYE_IN_HAND,
        base_T_flange=dh_cell.base_T_flange,
        observations=dh_cell.detections,
        camera=dh_cell.camera,
        init_mount=dh_cell.mount @ START_ERROR,
        robot=UR5E,
        joints_rad=joints,
    )
    assert result.robot_calibration is None
    assert result.kinematics is None


def test_joints_that_do_not_give_the_reported_poses_are_refused_with_a_warning(
    dh_cell: KinematicCell,
) -> None:
    # The wrong arm model, or the joints in another order: the tool between the model's
    # forward kinematics and the reported pose varies from frame to frame.
    for robot, joints in (
        (UR10E, list(dh_cell.joints_rad)),
        (UR5E, [q[::-1] for q in dh_cell.joints_rad]),
    ):
        result = solve_bundle(
            setup=Setup.EYE_IN_HAND,
            base_T_flange=dh_cell.base_T_flange,
            observations=dh_cell.detections,
            camera=dh_cell.camera,
            init_mount=dh_cell.mount @ START_ERROR,
            robot=robot,
            joints_rad=joints,
        )
        assert result.kinematics is None
        assert any(
            w.startswith(f"kinematics not calibrated: base_T_flange is not the {robot.name} model")
            for w in result.warnings
        )


def test_an_outlier_frame_does_not_switch_the_kinematic_calibration_off(
    dh_cell: KinematicCell,
) -> None:
    # Frame 5's robot reading belongs to another instant than its image: its joints (and the
    # pose the controller computes from them) moved 0.002 rad on joint 2.
    joints = [np.array(q) for q in dh_cell.joints_rad]
    joints[5] = joints[5] + np.array([0.0, 0.002, 0.0, 0.0, 0.0, 0.0])
    poses = list(dh_cell.base_T_flange)
    poses[5] = UR5E.flange_pose(joints[5])
    result = solve_bundle(
        setup=Setup.EYE_IN_HAND,
        base_T_flange=poses,
        observations=dh_cell.detections,
        camera=dh_cell.camera,
        init_mount=dh_cell.mount @ START_ERROR,
        robot=UR5E,
        joints_rad=joints,
    )
    assert 5 in result.rejected_frames
    assert result.kinematics is not None
    assert result.kinematics.chosen is not KinematicSet.NONE
    err_mm, _ = _errors_mm_deg(result, dh_cell)
    assert err_mm <= 0.15
    assert err_mm <= 2.0 * 1e3 * float(np.linalg.norm(result.std_trans_m))


def test_one_frame_whose_pose_disagrees_with_its_joints_is_named_not_fatal(
    dh_cell: KinematicCell,
) -> None:
    poses = list(dh_cell.base_T_flange)
    poses[7] = poses[7] @ Pose.from_rotvec([0.0, 0.0, 0.0], [3e-4, 0.0, 0.0])
    result = solve_bundle(
        setup=Setup.EYE_IN_HAND,
        base_T_flange=poses,
        observations=dh_cell.detections,
        camera=dh_cell.camera,
        init_mount=dh_cell.mount @ START_ERROR,
        robot=UR5E,
        joints_rad=dh_cell.joints_rad,
    )
    assert result.kinematics is not None
    assert result.kinematics.chosen is not KinematicSet.NONE
    assert any(w.startswith("frames 7: base_T_flange disagrees") for w in result.warnings)
