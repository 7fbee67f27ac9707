"""Serial-arm kinematics from Denavit-Hartenberg tables: forward, Jacobian, inverse.

Conventions:
    Joint angles in radians, lengths in metres. `flange_pose(q)` returns `base_T_flange`.
    Standard DH (Universal Robots): `T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`, joint i
    turns about z of frame i-1. Modified DH (Craig; Franka): `T_i = Rx(alpha_{i-1})
    Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`, joint i turns about z of frame i; row i of the table holds
    (a_{i-1}, d_i, alpha_{i-1}). `theta_i = q_i + theta_offset_i`. A fixed `flange` transform
    follows the last joint frame (Franka's 0.107 m; identity for UR).
    The geometric Jacobian maps joint rates to (linear velocity of the flange origin,
    angular velocity), both in the base frame: shape (6, n).
    Inverse kinematics is numerical (damped least squares on the position error and the
    base-frame rotation error `rotvec(R_goal R^T)`), restarted from further seeds.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any

import numpy as np

from handeye._arrays import checked_values
from handeye._types import FloatArray, Mat3, Mat4, Vector
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.geometry.rotations import rotvec_from_matrix

logger = logging.getLogger(__name__)

IK_POSITION_TOL_M = 1e-9
"""IK convergence: largest accepted flange position error, metres."""

IK_ROTATION_TOL_RAD = 1e-9
"""IK convergence: largest accepted flange rotation error, radians."""

IK_MAX_ITERATIONS = 150
"""Damped-least-squares iterations per restart."""

IK_STALL_ITERATIONS = 25
"""A start is abandoned when its error has not halved for this many iterations."""

IK_DEFAULT_RESTARTS = 12
"""Random restarts after the given seeds before a pose is declared unreachable."""

IK_DAMPING = 0.05
"""Damping factor of the damped least squares step (scaled by the error norm)."""

IK_MAX_STEP_RAD = 0.4
"""Largest joint step per IK iteration, radians (keeps the linearisation honest)."""

IK_ROTATION_WEIGHT_M = 0.3
"""Length that converts rotation errors (rad) into metres when mixing them with positions."""


class DHConvention(str, Enum):
    """Which Denavit-Hartenberg convention a table uses."""

    STANDARD = "standard"
    MODIFIED = "modified"


class UnreachableReason(str, Enum):
    """Why inverse kinematics found no configuration for a flange pose."""

    OUT_OF_REACH = "out-of-reach"
    JOINT_LIMITS = "joint-limits"
    NO_SOLUTION = "no-solution"
    PATH_DISCONTINUOUS = "path-discontinuous"


class UnreachablePoseError(HandEyeError):
    """No joint configuration within the limits reaches a flange pose; `reason` says why."""

    def __init__(self, msg: str, *, reason: UnreachableReason) -> None:
        super().__init__(msg)
        self.reason = reason


def _readonly(values: Any, size: int | None = None, name: str = "values") -> FloatArray:
    return checked_values(values, size=size, name=name)


@dataclass(frozen=True, slots=True, kw_only=True)
class ArmModel:
    """A revolute serial arm: DH table, joint limits and flange offset.

    Attributes:
        name: Human-readable model name ("ur5e", ...).
        convention: Standard or modified DH.
        a_m: Link lengths, metres, shape (n,).
        d_m: Link offsets, metres, shape (n,).
        alpha_rad: Link twists, radians, shape (n,).
        theta_offset_rad: Joint zero offsets, radians, shape (n,).
        joint_lower_rad: Lower joint limits, radians, shape (n,).
        joint_upper_rad: Upper joint limits, radians, shape (n,).
        flange: Fixed transform from the last joint frame to the flange.
        home_rad: A comfortable configuration inside the limits, radians, shape (n,).
    """

    name: str
    convention: DHConvention
    a_m: Vector
    d_m: Vector
    alpha_rad: Vector
    theta_offset_rad: Vector
    joint_lower_rad: Vector
    joint_upper_rad: Vector
    home_rad: Vector
    flange: Pose = field(default_factory=Pose.identity)

    def __post_init__(self) -> None:
        n = np.asarray(self.a_m).size
        for name in (
            "a_m",
            "d_m",
            "alpha_rad",
            "theta_offset_rad",
            "joint_lower_rad",
            "joint_upper_rad",
            "home_rad",
        ):
            object.__setattr__(self, name, _readonly(getattr(self, name), n, f"{self.name}.{name}"))
        if np.any(self.joint_lower_rad >= self.joint_upper_rad):
            msg = (
                f"{self.name}: expected joint_lower_rad < joint_upper_rad for every joint, got "
                f"{self.joint_lower_rad.tolist()} and {self.joint_upper_rad.tolist()}"
            )
            raise InvalidInputError(msg)
        if not self.within_limits(self.home_rad):
            msg = f"{self.name}: expected home_rad within the joint limits, got {self.home_rad.tolist()}"
            raise InvalidInputError(msg)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.a_m.size)

    @property
    def reach_m(self) -> float:
        """Upper bound of the flange's distance from the base origin, metres."""
        links = float(np.sum(np.hypot(self.a_m, self.d_m)))
        return links + float(np.linalg.norm(self.flange.translation))

    def checked_joints(self, joints: Any) -> Vector:
        """Return `joints` as a (n,) float array, validating count and finiteness.

        Raises:
            InvalidInputError: If the count differs from `n_joints` or a value is not finite.
        """
        q = np.asarray(joints, dtype=np.float64).reshape(-1)
        if q.shape != (self.n_joints,) or not np.all(np.isfinite(q)):
            msg = f"{self.name}: expected {self.n_joints} finite joint angles (rad), got {np.asarray(joints).tolist()}"
            raise InvalidInputError(msg)
        return q

    def within_limits(self, joints: Any) -> bool:
        """Return True when every joint angle lies within its limits."""
        q = np.asarray(joints, dtype=np.float64).reshape(-1)
        return bool(np.all(q >= self.joint_lower_rad) and np.all(q <= self.joint_upper_rad))

    def _joint_frames(self, q: Vector) -> tuple[list[Mat4], Mat4]:
        """Return the frame each joint turns in (z = axis) and base_T_flange as matrices."""
        frames: list[Mat4] = []
        current = np.eye(4)
        theta = q + self.theta_offset_rad
        ct, st = np.cos(theta), np.sin(theta)
        ca, sa = np.cos(self.alpha_rad), np.sin(self.alpha_rad)
        link = np.eye(4)
        for i in range(self.n_joints):
            a, d = self.a_m[i], self.d_m[i]
            if self.convention is DHConvention.STANDARD:
                # Rz(theta) Tz(d) Tx(a) Rx(alpha)
                frames.append(current)
                link[0] = (ct[i], -st[i] * ca[i], st[i] * sa[i], a * ct[i])
                link[1] = (st[i], ct[i] * ca[i], -ct[i] * sa[i], a * st[i])
                link[2] = (0.0, sa[i], ca[i], d)
                current = current @ link
            else:
                # Rx(alpha) Tx(a), the joint frame, then Rz(theta) Tz(d)
                fixed = np.array(
                    [
                        [1.0, 0.0, 0.0, a],
                        [0.0, ca[i], -sa[i], 0.0],
                        [0.0, sa[i], ca[i], 0.0],
                        [0, 0, 0, 1.0],
                    ]
                )
                current = current @ fixed
                frames.append(current)
                link[0] = (ct[i], -st[i], 0.0, 0.0)
                link[1] = (st[i], ct[i], 0.0, 0.0)
                link[2] = (0.0, 0.0, 1.0, d)
                current = current @ link
        return frames, current @ self.flange.as_matrix()

    def link_matrices(self, joints: Any) -> FloatArray:
        """Every link's transform at m configurations `joints` (m, n): (m, n, 4, 4).

        Standard DH `Rz(theta) Tz(d) Tx(a) Rx(alpha)`, modified `Rx(alpha) Tx(a) Rz(theta)
        Tz(d)`, with `theta = q + theta_offset`; their product followed by `flange` is
        `flange_matrix`.
        """
        q = np.asarray(joints, dtype=np.float64).reshape(-1, self.n_joints)
        theta = q + self.theta_offset_rad
        ct, st = np.cos(theta), np.sin(theta)
        ca, sa = np.cos(self.alpha_rad), np.sin(self.alpha_rad)
        a, d = self.a_m, self.d_m
        out = np.zeros((*q.shape, 4, 4))
        out[..., 3, 3] = 1.0
        zero = np.zeros_like(theta)
        if self.convention is DHConvention.STANDARD:
            rows = (
                (ct, -st * ca, st * sa, a * ct),
                (st, ct * ca, -ct * sa, a * st),
                (zero, sa + zero, ca + zero, d + zero),
            )
        else:
            rows = (
                (ct, -st, zero, a + zero),
                (ca * st, ca * ct, zero - sa, zero - sa * d),
                (sa * st, sa * ct, ca + zero, ca * d + zero),
            )
        for i, row in enumerate(rows):
            out[..., i, :] = np.stack(row, axis=-1)
        return out

    def flange_matrix(self, joints: Any) -> Mat4:
        """Forward kinematics as a 4x4 matrix (fast path for inner loops)."""
        return self._joint_frames(self.checked_joints(joints))[1]

    def flange_pose(self, joints: Any) -> Pose:
        """Forward kinematics: `base_T_flange` for joint angles (rad), shape (n,).

        Raises:
            InvalidInputError: If the joint count differs or a value is not finite.
        """
        return Pose.from_matrix(self.flange_matrix(joints))

    def jacobian(self, joints: Any) -> FloatArray:
        """Geometric Jacobian of the flange origin in the base frame, shape (6, n).

        Rows 0-2 are linear velocity (m/s per rad/s), rows 3-5 angular velocity.
        """
        return self._jacobian_and_tip(self.checked_joints(joints))[0]

    def _jacobian_and_tip(self, q: Vector) -> tuple[FloatArray, Mat4]:
        frames, tip = self._joint_frames(q)
        axes = np.array([f[:3, 2] for f in frames])
        origins = np.array([f[:3, 3] for f in frames])
        jac = np.empty((6, self.n_joints))
        jac[:3] = np.cross(axes, tip[:3, 3] - origins).T
        jac[3:] = axes.T
        return jac, tip

    def with_dh_errors(
        self,
        *,
        rng: np.random.Generator,
        length_sigma_m: float,
        angle_sigma_rad: float,
    ) -> ArmModel:
        """Return this model with every DH parameter perturbed once (a kinematic error).

        Args:
            rng: Source of the perturbation.
            length_sigma_m: Standard deviation added to each `a_m` and `d_m`, metres.
            angle_sigma_rad: Standard deviation added to each `alpha_rad` and
                `theta_offset_rad` (the joint zero, as an encoder offset), radians.

        Returns:
            The perturbed model, named "<name>+dh-error"; joint limits are unchanged.
        """
        n = self.n_joints
        return replace(
            self,
            name=f"{self.name}+dh-error",
            a_m=self.a_m + rng.normal(0.0, length_sigma_m, n),
            d_m=self.d_m + rng.normal(0.0, length_sigma_m, n),
            alpha_rad=self.alpha_rad + rng.normal(0.0, angle_sigma_rad, n),
            theta_offset_rad=self.theta_offset_rad + rng.normal(0.0, angle_sigma_rad, n),
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class IKSolution:
    """A joint configuration that reaches a flange pose.

    Attributes:
        joints_rad: Joint angles, radians, shape (n,), within the limits.
        position_error_m: Remaining flange position error, metres.
        rotation_error_rad: Remaining flange rotation error, radians.
        iterations: DLS iterations of the successful restart.
        restarts: Seeds tried before the successful one.
    """

    joints_rad: Vector
    position_error_m: float
    rotation_error_rad: float
    iterations: int
    restarts: int


def _rotation_log(r: Mat3) -> FloatArray:
    """Rotation vector of a rotation matrix (fast path; SciPy near pi)."""
    cos = 0.5 * (float(r[0, 0] + r[1, 1] + r[2, 2]) - 1.0)
    vee = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if cos > 0.999999:
        return 0.5 * vee
    if cos < -0.99:
        return rotvec_from_matrix(r)
    angle = math.acos(cos)
    return vee * (angle / (2.0 * math.sin(angle)))


def _pose_error(current: Mat4, goal: Mat4) -> FloatArray:
    err = np.empty(6)
    err[:3] = goal[:3, 3] - current[:3, 3]
    err[3:] = _rotation_log(goal[:3, :3] @ current[:3, :3].T)
    return err


def _dls_step(jac: FloatArray, e: FloatArray, lam2: float) -> FloatArray:
    return np.asarray(jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), e))


def _solve_from(
    model: ArmModel,
    goal: Mat4,
    seed: Vector,
    *,
    enforce_limits: bool,
    max_iterations: int,
) -> tuple[Vector, FloatArray, int]:
    lower, upper = model.joint_lower_rad, model.joint_upper_rad
    q = np.clip(seed, lower, upper) if enforce_limits else seed.copy()
    weights = np.array(
        [1.0, 1.0, 1.0, IK_ROTATION_WEIGHT_M, IK_ROTATION_WEIGHT_M, IK_ROTATION_WEIGHT_M]
    )
    n = model.n_joints
    best = np.inf
    since_best = 0
    for iteration in range(max_iterations + 1):
        jac, tip = model._jacobian_and_tip(q)
        err = _pose_error(tip, goal)
        if (
            np.linalg.norm(err[:3]) <= IK_POSITION_TOL_M
            and np.linalg.norm(err[3:]) <= IK_ROTATION_TOL_RAD
        ):
            return q, err, iteration
        e = err * weights
        norm = float(np.linalg.norm(e))
        if norm < 0.5 * best:
            best, since_best = norm, 0
        else:
            since_best += 1
            if since_best > IK_STALL_ITERATIONS:
                break
        if iteration == max_iterations:
            break
        jac *= weights[:, None]
        lam2 = (IK_DAMPING * min(1.0, norm)) ** 2
        free = np.ones(n, dtype=bool)
        dq = _dls_step(jac, e, lam2)
        if enforce_limits:
            # Active set: joints at a limit that the step pushes further are frozen.
            for _ in range(n):
                blocked = free & (
                    ((q <= lower + 1e-12) & (dq < 0)) | ((q >= upper - 1e-12) & (dq > 0))
                )
                if not blocked.any():
                    break
                free &= ~blocked
                dq = np.zeros(n)
                dq[free] = _dls_step(jac[:, free], e, lam2)
        step = float(np.max(np.abs(dq)))
        if step > IK_MAX_STEP_RAD:
            dq *= IK_MAX_STEP_RAD / step
        q = q + dq
        if enforce_limits:
            q = np.clip(q, lower, upper)
    return q, err, max_iterations


def _random_configuration(model: ArmModel, rng: np.random.Generator) -> Vector:
    # Stay within +-pi where the limits allow it: wide (+-2 pi) limits add no new poses.
    lower = np.maximum(model.joint_lower_rad, -np.pi)
    upper = np.minimum(model.joint_upper_rad, np.pi)
    inset = 0.05 * (upper - lower)
    return rng.uniform(lower + inset, upper - inset)


def solve_ik(
    model: ArmModel,
    base_T_flange: Pose,
    *,
    seeds: Sequence[Any],
    rng: np.random.Generator,
    restarts: int = IK_DEFAULT_RESTARTS,
    max_iterations: int = IK_MAX_ITERATIONS,
) -> IKSolution:
    """Find joint angles within the limits that place the flange at `base_T_flange`.

    Tries each seed in order, then `restarts` random configurations drawn from `rng`, and
    returns the first converged solution (so a seed near the current configuration yields
    a nearby solution).

    Args:
        model: The arm.
        base_T_flange: Goal flange pose in the base frame.
        seeds: Starting configurations (rad), each shape (n,), tried first; may be empty.
        rng: Source of the random restarts.
        restarts: Random restarts after the seeds.
        max_iterations: DLS iterations per start.

    Returns:
        The solution.

    Raises:
        UnreachablePoseError: With `reason` OUT_OF_REACH when the position is beyond the
            arm's reach, JOINT_LIMITS when a solution exists only outside the limits,
            NO_SOLUTION otherwise.
    """
    goal = base_T_flange.as_matrix()
    distance = float(np.linalg.norm(goal[:3, 3]))
    if distance > model.reach_m:
        msg = (
            f"{model.name}: flange position at {distance:.3f} m from the base is out of reach "
            f"(expected <= {model.reach_m:.3f} m)"
        )
        raise UnreachablePoseError(msg, reason=UnreachableReason.OUT_OF_REACH)
    starts = [model.checked_joints(s) for s in seeds]
    starts += [_random_configuration(model, rng) for _ in range(restarts)]
    best_err = np.inf
    for index, start in enumerate(starts):
        q, err, iterations = _solve_from(
            model, goal, start, enforce_limits=True, max_iterations=max_iterations
        )
        pos_err, rot_err = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
        if pos_err <= IK_POSITION_TOL_M and rot_err <= IK_ROTATION_TOL_RAD:
            logger.debug("%s: IK converged after %d restarts", model.name, index)
            return IKSolution(
                joints_rad=_readonly(q),
                position_error_m=pos_err,
                rotation_error_rad=rot_err,
                iterations=iterations,
                restarts=index,
            )
        best_err = min(best_err, pos_err + IK_ROTATION_WEIGHT_M * rot_err)
    # Diagnose: would the pose be reachable without the limits?
    for start in starts[: max(1, len(seeds)) + 3]:
        _, err, _ = _solve_from(
            model, goal, start, enforce_limits=False, max_iterations=max_iterations
        )
        if (
            np.linalg.norm(err[:3]) <= IK_POSITION_TOL_M
            and np.linalg.norm(err[3:]) <= IK_ROTATION_TOL_RAD
        ):
            msg = (
                f"{model.name}: flange pose reachable only outside the joint limits "
                f"(tried {len(starts)} starts)"
            )
            raise UnreachablePoseError(msg, reason=UnreachableReason.JOINT_LIMITS)
    msg = (
        f"{model.name}: no joint configuration reaches the flange pose (best residual "
        f"{best_err:.2e} m after {len(starts)} starts; expected <= {IK_POSITION_TOL_M:g} m)"
    )
    raise UnreachablePoseError(msg, reason=UnreachableReason.NO_SOLUTION)


__all__ = [
    "IK_POSITION_TOL_M",
    "IK_ROTATION_TOL_RAD",
    "ArmModel",
    "DHConvention",
    "IKSolution",
    "UnreachablePoseError",
    "UnreachableReason",
    "solve_ik",
]
