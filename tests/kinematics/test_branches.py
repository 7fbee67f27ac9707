"""Joints from the reported poses of a named arm: the nominal IK per configuration branch.

The joints a controller reports and the pose it computes from them are the nominal forward
kinematics of each other; with no joints recorded, one configuration branch of the nominal
inverse kinematics gives them back, and the fit chooses it by held-out corners. Seeds 7601-7612
are used by no other test.
"""

from __future__ import annotations

import numpy as np
import pytest

from handeye.calibration import calibrate_prepared, fit_prepared
from handeye.calibration.prepare import prepare_frames, subset
from handeye.choices import Setup
from handeye.io.results import calibration_document
from handeye.kinematics import PANDA, UR5E
from handeye.kinematics.branches import (
    JointBranch,
    joints_from_poses_reason,
    matched_branches,
    session_branches,
)
from handeye.sim.cells import KinematicCell, kinematic_cell
from handeye.sim.noise import RobotNoise

DH_ERROR = RobotNoise(dh_length_sigma_m=2e-4, dh_angle_sigma_rad=float(np.deg2rad(0.02)))


def _wrapped(delta: np.ndarray) -> np.ndarray:
    return (delta + np.pi) % (2.0 * np.pi) - np.pi


def _cell(seed: int, setup: Setup = Setup.EYE_IN_HAND, n: int = 15) -> KinematicCell:
    return kinematic_cell(
        rng=np.random.default_rng(seed),
        setup=setup,
        robot_model=UR5E,
        n_poses=n,
        pixel_noise_px=0.2,
        robot_noise=DH_ERROR,
    )


def test_one_branch_gives_back_the_recorded_joints_and_every_branch_the_poses() -> None:
    cell = _cell(7601)
    branches = session_branches(UR5E, cell.base_T_flange)
    assert len(branches) >= 2  # a UR arm reaches these poses in more than one configuration
    recorded = np.asarray(cell.joints_rad)
    matches = [
        float(np.max(np.abs(_wrapped(np.asarray(b.joints_rad) - recorded)))) for b in branches
    ]
    assert min(matches) < 1e-6
    for branch in branches:
        for q, pose in zip(branch.joints_rad, cell.base_T_flange, strict=True):
            reached = UR5E.flange_pose(q)
            assert reached.translation_distance_to(pose) < 1e-8
            assert reached.rotation_angle_to(pose) < 1e-8


def test_an_arm_with_more_than_six_joints_is_not_solved_from_its_poses() -> None:
    reason = joints_from_poses_reason(PANDA)
    assert reason is not None
    assert "7 joints" in reason
    assert session_branches(PANDA, [PANDA.flange_pose(PANDA.home_rad)]) == ()
    assert joints_from_poses_reason(UR5E) is None


def test_branches_keep_their_place_when_the_poses_move() -> None:
    a = JointBranch(joints_rad=((0.0, 1.0),))
    b = JointBranch(joints_rad=((3.0, -1.0),))
    moved_a = JointBranch(joints_rad=((0.01, 1.0),))
    moved_b = JointBranch(joints_rad=((3.01, -1.0),))
    assert matched_branches((a, b), (moved_b, moved_a)) == (moved_a, moved_b)


@pytest.mark.slow
def test_a_named_arm_without_joints_is_calibrated_as_with_recorded_joints() -> None:
    """The fit on IK joints reaches the recorded joints' mount; the result says where they came
    from and which branch the held-out corners chose."""
    cell = _cell(7602, n=20)
    common = {
        "setup": cell.setup,
        "target": cell.scene.target,
        "camera": cell.camera,
        "base_T_flange": list(cell.base_T_flange),
        "corners": list(cell.detections),
    }
    recorded = fit_prepared(
        prepare_frames(**common, robot=UR5E, joints_rad=[list(q) for q in cell.joints_rad])
    )
    prepared = prepare_frames(**common, robot=UR5E)
    assert prepared.joints_source == "inverse_kinematics"
    cal = calibrate_prepared(prepared)
    calibration = cal.bundle.robot_calibration
    assert calibration is not None
    assert calibration.joints_source == "inverse_kinematics"
    scores = calibration.branch_heldout_rmse_px
    assert calibration.branch == int(np.nanargmin(scores))
    assert np.isfinite(calibration.branch_fit_rmse_px[calibration.branch])
    assert len(scores) == len(prepared.joint_branches)
    # The chosen branch is the recorded one or a twin the corners cannot tell from it.
    sigma = np.sqrt(np.trace(np.asarray(recorded.covariance)[3:, 3:]))
    assert cal.mount.translation_distance_to(recorded.mount) < 0.5 * sigma
    assert cal.mount.translation_distance_to(cell.mount) < 3.0 * sigma
    assert cal.prepared.joints_rad == prepared.joint_branches[calibration.branch].joints_rad
    block = calibration_document(cal)["robot_calibration"]
    assert block["joints_source"] == "inverse_kinematics"
    assert [b["chosen"] for b in block["joints_branches"]].count(True) == 1
    # A fold of the frames keeps every branch, frame for frame.
    fold = subset(prepared, [0, 2, 4])
    assert [b.joints_rad for b in fold.joint_branches] == [
        tuple(b.joints_rad[k] for k in (0, 2, 4)) for b in prepared.joint_branches
    ]


@pytest.mark.slow
def test_poses_from_a_controller_with_calibrated_kinematics_give_the_physical_mount() -> None:
    """A controller that reports the true flange pose: the nominal IK's joints are not the
    encoders', but the poses need no correction, and the mount is the physical one."""
    cell = _cell(7603, Setup.EYE_TO_HAND, n=20)
    prepared = prepare_frames(
        setup=cell.setup,
        target=cell.scene.target,
        camera=cell.camera,
        base_T_flange=list(cell.true_base_T_flange),
        corners=list(cell.detections),
        robot=UR5E,
    )
    fit = fit_prepared(prepared)
    sigma = np.sqrt(np.diag(np.asarray(fit.covariance)))
    error = fit.mount.translation - cell.scene.mount.translation
    assert np.all(np.abs(error) < 3.0 * sigma[3:])


@pytest.mark.slow
def test_verify_on_other_frames_of_a_named_arm_picks_their_branch() -> None:
    """A result calibrated on IK joints, verified on other frames of the same arm and mount
    (their branches found and numbered on their own): the branch that predicts the corners
    best is used, and it predicts them to the calibration's own held-out level."""
    from handeye.cli.verify import _verify_foreign
    from handeye.io.results import parse_result

    cell = _cell(7604, n=22)
    frames = {
        "setup": cell.setup,
        "target": cell.scene.target,
        "camera": cell.camera,
        "robot": UR5E,
    }
    fit_part, check_part = slice(0, 16), slice(16, 22)
    cal = calibrate_prepared(
        prepare_frames(
            **frames,
            base_T_flange=list(cell.base_T_flange[fit_part]),
            corners=list(cell.detections[fit_part]),
        )
    )
    result = parse_result(calibration_document(cal))
    other = prepare_frames(
        **frames,
        base_T_flange=list(cell.base_T_flange[check_part]),
        corners=list(cell.detections[check_part]),
    )
    assert len(other.joint_branches) >= 2
    verification = _verify_foreign(other, result)
    assert verification.rmse_px is not None
    assert verification.rmse_px <= 1.5 * cal.bundle.heldout_rmse_px


def test_the_screen_calibrates_one_of_each_pair_of_twin_branches_in_full() -> None:
    """A wrist turned half a turn each way fits alike: the second full calibration goes to the
    next different branch, not to the twin."""
    from handeye.calibration.fit import _distinct_best

    twins = [0.4964, 0.4964, 0.4961, 0.4961 * (1 + 1e-13), 0.4954, 0.4954 * (1 - 1e-13)]
    assert _distinct_best(twins) == [5, 2]
    assert _distinct_best([float("inf"), 0.3]) == [1]
