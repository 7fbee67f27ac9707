"""Arm models, forward/inverse kinematics, reachability and the simulated robot's noise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics import (
    PANDA,
    UR3E,
    UR5E,
    UR10E,
    UR16E,
    ArmModel,
    ArmName,
    UnreachablePoseError,
    UnreachableReason,
    arm_model,
    solve_ik,
)
from handeye.sim import RobotNoise, SimRobot
from helpers import assert_pose_close

ROBOTS = [UR3E, UR5E, UR10E, UR16E, PANDA]
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])


def _random_joints(model: ArmModel, rng: np.random.Generator) -> np.ndarray:
    lower = np.maximum(model.joint_lower_rad, -np.pi)
    upper = np.minimum(model.joint_upper_rad, np.pi)
    inset = 0.05 * (upper - lower)
    return rng.uniform(lower + inset, upper - inset)


def test_kinematics_zero_configuration_matches_published_geometry() -> None:
    # UR e-Series at q = 0: tool0 at (a2 + a3, -(d4 + d6), d1 - d5).
    assert np.allclose(UR5E.flange_pose(np.zeros(6)).translation, [-0.8172, -0.2329, 0.0628])
    assert np.allclose(UR10E.flange_pose(np.zeros(6)).translation, [-1.18425, -0.2907, 0.06085])
    # Panda at q = 0: flange 0.088 m forward, 0.333 + 0.316 + 0.384 - 0.107 m up, pointing down.
    panda = PANDA.flange_pose(np.zeros(7))
    assert np.allclose(panda.translation, [0.088, 0.0, 0.926], atol=1e-12)
    assert np.allclose(panda.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-12)


@pytest.mark.parametrize("model", ROBOTS, ids=lambda m: m.name)
def test_kinematics_fk_ik_round_trip(model: ArmModel) -> None:
    rng = np.random.default_rng(4)
    for _ in range(8):
        goal = model.flange_pose(_random_joints(model, rng))
        solution = solve_ik(model, goal, seeds=[model.home_rad], rng=rng)
        assert model.within_limits(solution.joints_rad)
        assert_pose_close(
            model.flange_pose(solution.joints_rad), goal, rot_tol_rad=1e-8, trans_tol_m=1e-8
        )


@pytest.mark.parametrize("model", ROBOTS, ids=lambda m: m.name)
def test_kinematics_jacobian_matches_finite_differences(model: ArmModel) -> None:
    q = _random_joints(model, np.random.default_rng(1))
    jac = model.jacobian(q)
    base = model.flange_pose(q)
    h = 1e-7
    for i in range(model.n_joints):
        dq = np.zeros(model.n_joints)
        dq[i] = h
        moved = model.flange_pose(q + dq)
        linear = (moved.translation - base.translation) / h
        angular = Pose(moved.rotation @ base.rotation.T, np.zeros(3)).rotvec / h
        assert np.allclose(jac[:3, i], linear, atol=1e-6)
        assert np.allclose(jac[3:, i], angular, atol=1e-6)


def test_kinematics_panda_solutions_respect_joint_limits() -> None:
    rng = np.random.default_rng(8)
    for _ in range(10):
        goal = PANDA.flange_pose(_random_joints(PANDA, rng))
        # A seed far outside the limits must not leak into the answer.
        seed = PANDA.home_rad + 4.0
        q = solve_ik(PANDA, goal, seeds=[seed], rng=rng).joints_rad
        assert np.all(q >= PANDA.joint_lower_rad)
        assert np.all(q <= PANDA.joint_upper_rad)


def test_kinematics_unreachable_poses_report_a_reason() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(UnreachablePoseError, match="out of reach") as far:
        solve_ik(UR5E, Pose(TOOL_DOWN, [2.0, 0.0, 0.5]), seeds=[], rng=rng)
    assert far.value.reason is UnreachableReason.OUT_OF_REACH
    with pytest.raises(UnreachablePoseError, match="no joint configuration") as high:
        solve_ik(UR5E, Pose(TOOL_DOWN, [0.0, 0.0, 1.15]), seeds=[UR5E.home_rad], rng=rng)
    assert high.value.reason is UnreachableReason.NO_SOLUTION
    narrow = replace(
        UR5E,
        joint_lower_rad=np.array([-0.1] + [-2 * np.pi] * 5),
        joint_upper_rad=np.array([0.1] + [2 * np.pi] * 5),
    )
    with pytest.raises(UnreachablePoseError, match="outside the joint limits") as limits:
        solve_ik(narrow, Pose(TOOL_DOWN, [0.0, 0.4, 0.3]), seeds=[narrow.home_rad], rng=rng)
    assert limits.value.reason is UnreachableReason.JOINT_LIMITS


def test_kinematics_models_validate_their_tables() -> None:
    with pytest.raises(InvalidInputError, match="joint_lower_rad < joint_upper_rad"):
        replace(UR5E, joint_lower_rad=np.zeros(6), joint_upper_rad=np.zeros(6))
    with pytest.raises(InvalidInputError, match="expected 6 values"):
        replace(UR5E, d_m=np.zeros(5))
    with pytest.raises(InvalidInputError, match="expected 6 finite joint angles"):
        UR5E.flange_pose([0.0, 0.0, np.nan, 0.0, 0.0, 0.0])
    with pytest.raises(
        InvalidInputError, match="expected one of 'ur3e', 'ur5e', 'ur10e', 'ur16e', 'panda'"
    ):
        arm_model("kuka")
    assert arm_model("panda") is PANDA
    assert [arm_model(n).name for n in ArmName] == ["ur3e", "ur5e", "ur10e", "ur16e", "panda"]


def test_sim_robot_measured_pose_differs_from_truth_by_a_bounded_amount() -> None:
    rng = np.random.default_rng(3)
    robot = SimRobot(
        UR5E,
        rng=rng,
        noise=RobotNoise(repeatability_trans_sigma_m=0.0, repeatability_rot_sigma_rad=0.0),
    )
    errors = []
    for _ in range(6):
        goal = UR5E.flange_pose(_random_joints(UR5E, rng))
        robot.move_to_pose(goal)
        assert_pose_close(robot.measured_flange_pose(), goal, rot_tol_rad=1e-8, trans_tol_m=1e-8)
        errors.append(robot.measured_flange_pose().inverse() @ robot.true_flange_pose())
    distances = [e.translation_distance_to(Pose.identity()) for e in errors]
    assert min(distances) > 1e-5  # the kinematic error is visible ...
    assert max(distances) < 3e-3  # ... and millimetre-class
    # Configuration-dependent: the error transform is not one constant offset.
    spread = max(errors[0].translation_distance_to(e) for e in errors[1:])
    assert spread > 1e-5


def test_sim_robot_without_noise_reports_the_truth() -> None:
    robot = SimRobot(PANDA, rng=np.random.default_rng(0), noise=RobotNoise.none())
    goal = PANDA.flange_pose(PANDA.home_rad + 0.2)
    robot.move_to_pose(goal)
    assert_pose_close(
        robot.true_flange_pose(), robot.measured_flange_pose(), rot_tol_rad=1e-12, trans_tol_m=1e-12
    )


def test_sim_robot_repeatability_scatters_the_true_pose_per_move() -> None:
    sigma = 1e-5
    noise = RobotNoise(
        repeatability_trans_sigma_m=sigma,
        repeatability_rot_sigma_rad=0.0,
        dh_length_sigma_m=0.0,
        dh_angle_sigma_rad=0.0,
    )
    robot = SimRobot(UR5E, rng=np.random.default_rng(5), noise=noise)
    goal = UR5E.flange_pose(UR5E.home_rad)
    offsets = []
    for _ in range(200):
        robot.move_to_pose(goal)
        offsets.append(
            robot.true_flange_pose().translation - robot.measured_flange_pose().translation
        )
    std = np.std(np.array(offsets), axis=0)
    assert np.all((0.8 * sigma < std) & (std < 1.2 * sigma))
    assert robot.n_moves == 200


def test_sim_robot_failed_move_leaves_the_arm_in_place() -> None:
    robot = SimRobot(UR5E, rng=np.random.default_rng(0))
    before = robot.joints_rad
    with pytest.raises(UnreachablePoseError) as err:
        robot.move_to_pose(Pose(TOOL_DOWN, [3.0, 0.0, 0.0]))
    assert err.value.reason is UnreachableReason.OUT_OF_REACH
    assert np.array_equal(robot.joints_rad, before)
    assert not robot.is_reachable(Pose(TOOL_DOWN, [3.0, 0.0, 0.0]))
    with pytest.raises(UnreachablePoseError, match="outside the limits") as limits:
        SimRobot(PANDA, rng=np.random.default_rng(0)).move_to_joints(np.zeros(7))
    assert limits.value.reason is UnreachableReason.JOINT_LIMITS


def test_sim_robot_joint_move_interpolates_in_joint_space() -> None:
    robot = SimRobot(UR5E, rng=np.random.default_rng(0), noise=RobotNoise.none())
    goal = UR5E.home_rad + np.array([0.5, -0.2, 0.1, 0.0, 0.3, -0.4])
    path = robot.move_to_joints(goal)
    assert np.allclose(path[-1], goal)
    steps = np.diff(np.array([UR5E.home_rad, *path]), axis=0)
    assert np.max(np.abs(steps)) <= 0.05 + 1e-12
    # Every step is the same fraction of the whole move: a straight line in joint space.
    assert np.allclose(steps, steps[0])
    assert np.allclose(robot.joints_rad, goal)


def test_sim_robot_linear_move_follows_a_straight_line() -> None:
    robot = SimRobot(UR5E, rng=np.random.default_rng(0), noise=RobotNoise.none())
    start = robot.measured_flange_pose()
    goal = Pose.from_rotvec([0.0, 0.2, 0.1], [0.0, 0.0, 0.0])
    goal = Pose(start.rotation @ goal.rotation, start.translation + np.array([0.1, 0.05, -0.08]))
    path = robot.move_linear(goal)
    direction = (goal.translation - start.translation) / np.linalg.norm(
        goal.translation - start.translation
    )
    for q in path:
        offset = UR5E.flange_pose(q).translation - start.translation
        assert np.linalg.norm(offset - (offset @ direction) * direction) < 1e-7
    assert_pose_close(robot.measured_flange_pose(), goal, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert len(path) >= int(np.ceil(np.linalg.norm(goal.translation - start.translation) / 0.005))
