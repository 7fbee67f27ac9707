"""A simulated arm: nominal controller model, true (perturbed) kinematics, noisy moves.

Conventions:
    The controller commands and reports with the nominal model: `move_to_pose` solves IK
    on it, `measured_flange_pose()` is the nominal FK of the measured joint angles (what a
    real controller reports). The arm physically sits at `true_flange_pose()`: FK of the
    true model (DH errors drawn once) at the commanded joints, composed with the move's
    repeatability error in the flange frame. Only tests and demos may read the truth.
"""

from __future__ import annotations

import logging
from typing import Any, Protocol

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from handeye._types import Vector
from handeye.geometry import Pose
from handeye.kinematics.arm import (
    ArmModel,
    IKSolution,
    UnreachablePoseError,
    UnreachableReason,
    solve_ik,
)
from handeye.sim.noise import RobotNoise

logger = logging.getLogger(__name__)

LINEAR_STEP_M = 0.005
"""Largest translation between waypoints of a Cartesian move, metres."""

LINEAR_STEP_RAD = 0.02
"""Largest rotation between waypoints of a Cartesian move, radians."""

MAX_JOINT_JUMP_RAD = 0.3
"""Largest joint change between Cartesian waypoints before the path counts as broken."""

JOINT_STEP_RAD = 0.05
"""Largest joint change between waypoints of a joint-space move, radians."""


class SimulatedArm(Protocol):
    """What the simulated cell, its camera and the session adapter need of a simulated robot.

    `SimRobot` (a DH arm) and `handeye.sim.planar.PlanarSimRobot` (a SCARA or a gantry) are two.
    """

    model: Any
    n_moves: int

    @property
    def joints_rad(self) -> Vector:
        """Commanded joints."""
        ...

    @property
    def measured_joints_rad(self) -> Vector:
        """Joints the encoders report."""
        ...

    @property
    def true_model(self) -> Any:
        """The kinematics the arm really has."""
        ...

    def measured_flange_pose(self) -> Pose:
        """`base_T_flange` as the controller reports it."""
        ...

    def true_flange_pose(self) -> Pose:
        """`base_T_flange` where the flange really is."""
        ...

    def is_reachable(self, base_T_flange: Pose) -> bool:
        """Whether the controller can reach a pose."""
        ...

    def move_to_pose(self, base_T_flange: Pose) -> Any:
        """Move so that the controller reports `base_T_flange`."""
        ...

    def move_linear(self, base_T_flange: Pose) -> tuple[Vector, ...]:
        """Move along a straight line to `base_T_flange`."""
        ...

    def move_to_joints(self, joints_rad: Any) -> tuple[Vector, ...]:
        """Move in joint space."""
        ...


class FlangeKinematics(Protocol):
    """A kinematic model: the flange pose of a joint vector."""

    def flange_pose(self, joints: Vector, /) -> Pose:
        """`base_T_flange` at `joints`."""
        ...


class SimArmBase:
    """The flange poses and the reachability test of a simulated robot, from its state.

    `SimRobot` and `handeye.sim.planar.PlanarSimRobot` set `model` (the controller's
    kinematics), `_joints` (the commanded joints) and `_repeat` (the last move's repeatability
    error, in the flange frame), and provide `true_model`, `measured_joints_rad` and `solve`.
    """

    model: FlangeKinematics
    _joints: Vector
    _repeat: Pose

    @property
    def true_model(self) -> FlangeKinematics:
        """The kinematics the arm really has."""
        raise NotImplementedError

    @property
    def measured_joints_rad(self) -> Vector:
        """Joints the encoders report."""
        raise NotImplementedError

    def solve(self, base_T_flange: Pose) -> Any:
        """The controller's joints for a flange pose, without moving.

        Raises:
            UnreachablePoseError: If the pose cannot be reached.
        """
        raise NotImplementedError

    def measured_flange_pose(self) -> Pose:
        """`base_T_flange` as the controller reports it (its model's FK of the encoders)."""
        return self.model.flange_pose(self.measured_joints_rad)

    def true_flange_pose(self) -> Pose:
        """`base_T_flange` where the flange really is (ground truth)."""
        return self.true_model.flange_pose(self._joints) @ self._repeat

    def is_reachable(self, base_T_flange: Pose) -> bool:
        """Return True when `solve` finds joints for the pose."""
        try:
            self.solve(base_T_flange)
        except UnreachablePoseError:
            return False
        return True


class SimRobot(SimArmBase):
    """A simulated arm with a nominal controller model and a slightly different truth.

    Plain synchronous Python: every move completes before the call returns. Moves that fail
    leave the arm where it was.

    Args:
        model: Nominal kinematics the controller uses.
        rng: Source of the kinematic error (drawn here, once) and of per-move noise.
        noise: Repeatability, kinematic error and encoder noise.
        joints_rad: Start configuration (rad); the model's home when omitted.
    """

    model: ArmModel

    def __init__(
        self,
        model: ArmModel,
        *,
        rng: np.random.Generator,
        noise: RobotNoise | None = None,
        joints_rad: Any = None,
    ) -> None:
        self.model = model
        self.noise = noise if noise is not None else RobotNoise()
        self._rng = rng
        self._true_model = (
            model.with_dh_errors(
                rng=rng,
                length_sigma_m=self.noise.dh_length_sigma_m,
                angle_sigma_rad=self.noise.dh_angle_sigma_rad,
            )
            if self.noise.has_kinematic_error
            else model
        )
        start = model.home_rad if joints_rad is None else model.checked_joints(joints_rad)
        self._check_limits(start)
        self._joints = np.array(start, dtype=np.float64)
        self._measured = self._joints.copy()
        self._repeat = Pose.identity()
        self.n_moves = 0

    # ---- state --------------------------------------------------------------------------
    @property
    def joints_rad(self) -> Vector:
        """Commanded (actual) joint angles, radians, shape (n,) (a copy)."""
        return self._joints.copy()

    @property
    def measured_joints_rad(self) -> Vector:
        """Joint angles the encoders report, radians, shape (n,) (a copy)."""
        return self._measured.copy()

    @property
    def true_model(self) -> ArmModel:
        """The perturbed kinematics the arm really has (ground truth)."""
        return self._true_model

    # ---- planning -----------------------------------------------------------------------
    def solve(self, base_T_flange: Pose) -> IKSolution:
        """Solve IK on the nominal model from the current configuration without moving.

        Raises:
            UnreachablePoseError: If no configuration within the limits reaches the pose.
        """
        return solve_ik(
            self.model, base_T_flange, seeds=[self._joints, self.model.home_rad], rng=self._rng
        )

    # ---- motion -------------------------------------------------------------------------
    def move_to_pose(self, base_T_flange: Pose) -> IKSolution:
        """Move (joint-interpolated) so that the controller reports `base_T_flange`.

        Returns:
            The IK solution the controller chose.

        Raises:
            UnreachablePoseError: With the reason, if the pose cannot be reached; the arm
                does not move.
        """
        solution = self.solve(base_T_flange)
        self._arrive(solution.joints_rad)
        return solution

    def move_to_joints(self, joints_rad: Any) -> tuple[Vector, ...]:
        """Move in joint space (straight line in joint angles) to `joints_rad`.

        Returns:
            The waypoints, radians, each shape (n,), last one the goal.

        Raises:
            InvalidInputError: If the joint count differs or a value is not finite.
            UnreachablePoseError: With reason JOINT_LIMITS if the goal is outside the limits.
        """
        goal = self.model.checked_joints(joints_rad)
        self._check_limits(goal)
        span = float(np.max(np.abs(goal - self._joints)))
        n = max(1, int(np.ceil(span / JOINT_STEP_RAD)))
        path = tuple(self._joints + (goal - self._joints) * (k / n) for k in range(1, n + 1))
        self._arrive(goal)
        return path

    def move_linear(self, base_T_flange: Pose) -> tuple[Vector, ...]:
        """Move the flange along a straight line (slerped rotation) to `base_T_flange`.

        The path is planned on the nominal model from the reported pose and checked for
        continuity before the arm moves.

        Returns:
            The joint waypoints, radians, each shape (n,).

        Raises:
            UnreachablePoseError: If a waypoint is unreachable (its reason) or the joints
                jump by more than MAX_JOINT_JUMP_RAD between waypoints (PATH_DISCONTINUOUS);
                the arm does not move.
        """
        start = self.model.flange_pose(self._joints)
        distance = start.translation_distance_to(base_T_flange)
        angle = start.rotation_angle_to(base_T_flange)
        n = max(1, int(np.ceil(max(distance / LINEAR_STEP_M, angle / LINEAR_STEP_RAD))))
        slerp = Slerp(
            [0.0, 1.0],
            Rotation.from_matrix(np.stack([start.rotation, base_T_flange.rotation])),
        )
        q = self._joints.copy()
        path: list[Vector] = []
        for k in range(1, n + 1):
            s = k / n
            waypoint = Pose(
                slerp([s]).as_matrix()[0],
                (1.0 - s) * start.translation + s * base_T_flange.translation,
            )
            solution = solve_ik(self.model, waypoint, seeds=[q], rng=self._rng, restarts=0)
            jump = float(np.max(np.abs(solution.joints_rad - q)))
            if jump > MAX_JOINT_JUMP_RAD:
                msg = (
                    f"{self.model.name}: straight-line path breaks at {s:.0%} (joint jump "
                    f"{jump:.2f} rad, expected <= {MAX_JOINT_JUMP_RAD} rad)"
                )
                raise UnreachablePoseError(msg, reason=UnreachableReason.PATH_DISCONTINUOUS)
            q = np.array(solution.joints_rad)
            path.append(q)
        self._arrive(q)
        return tuple(path)

    def _check_limits(self, joints: Vector) -> None:
        if not self.model.within_limits(joints):
            msg = (
                f"{self.model.name}: joint angles {np.round(joints, 4).tolist()} rad outside the "
                f"limits {self.model.joint_lower_rad.tolist()} .. {self.model.joint_upper_rad.tolist()}"
            )
            raise UnreachablePoseError(msg, reason=UnreachableReason.JOINT_LIMITS)

    def _arrive(self, joints: Vector) -> None:
        noise = self.noise
        self._joints = np.array(joints, dtype=np.float64)
        self._measured = self._joints + (
            self._rng.normal(0.0, noise.encoder_sigma_rad, self._joints.shape)
            if noise.encoder_sigma_rad > 0
            else 0.0
        )
        if noise.repeatability_trans_sigma_m > 0 or noise.repeatability_rot_sigma_rad > 0:
            self._repeat = Pose.from_rotvec(
                self._rng.normal(0.0, noise.repeatability_rot_sigma_rad, 3),
                self._rng.normal(0.0, noise.repeatability_trans_sigma_m, 3),
            )
        else:
            self._repeat = Pose.identity()
        self.n_moves += 1
        logger.debug("%s: move %d done", self.model.name, self.n_moves)

    def __repr__(self) -> str:
        return f"SimRobot({self.model.name}, joints={np.round(self._joints, 4).tolist()})"


__all__ = ["SimRobot", "SimulatedArm"]
