"""Joint angles from reported flange poses: the nominal arm's inverse kinematics, per branch.

A data set that names its arm (`"robot"`) but records no `joints_rad` still carries what the
kinematic calibration needs, as long as the controller computed each reported pose as the
nominal forward kinematics of its joints: those joints are an inverse-kinematics solution of
the pose on the nominal model. A 6-joint arm has a few such solutions per pose (the
configuration branches: shoulder, elbow, wrist); which one the arm was in is a property of the
session, not of one pose.

`session_branches` makes one candidate per branch: each distinct solution of the first frame
starts one, and it follows the frames in capture order by continuation (the flange pose
interpolated between consecutive frames in `CONTINUATION_STEPS` steps, each solved from the
previous joints), so it keeps its configuration unless it passes near a singularity; a joint
step larger than `BRANCH_JUMP_RAD` there marks the frame (`JointBranch.jumps`). Which candidate
is the session's is decided by the data: `handeye.calibration.fit` calibrates the arm on each
and keeps the one whose calibrated arm predicts held-out frames best.

An arm with more than 6 joints has a continuum of solutions per pose (its self-motion): the
joints are not determined by the poses and no candidates are made (`joints_from_poses_reason`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel, UnreachablePoseError, solve_ik

CONTINUATION_STEPS = 12
"""Interpolated flange poses between consecutive frames when a branch is followed."""

FIRST_FRAME_STARTS = 48
"""Random starts of the first frame's inverse kinematics (each distinct solution is a branch)."""

BRANCH_JUMP_RAD = 0.5
"""A joint step larger than this between two interpolated poses (a twelfth of the way between
frames, a few centimetres and degrees) passes near a singularity: the configuration may change."""

SAME_SOLUTION_RAD = 1e-3
"""Two solutions whose joints agree to this (modulo a full turn) are the same."""

MAX_BRANCHES = 8
"""Most candidates kept (a 6R arm has at most 16 solutions, industrial wrists 8)."""

DETERMINED_JOINTS = 6
"""Most joints a flange pose determines up to a finite set of branches."""


@dataclass(frozen=True, slots=True, kw_only=True)
class JointBranch:
    """One configuration branch's joint angles for every frame.

    Attributes:
        joints_rad: Per frame, the joint angles (rad) whose nominal pose is the reported one.
        jumps: Frames reached through a joint step above `BRANCH_JUMP_RAD` (the configuration
            may have changed on the way there from the previous frame).
    """

    joints_rad: tuple[tuple[float, ...], ...]
    jumps: tuple[int, ...] = ()


def joints_from_poses_reason(model: ArmModel) -> str | None:
    """Why the poses do not determine the joints of `model` (None: they do, up to branches)."""
    if model.n_joints > DETERMINED_JOINTS:
        return (
            f"{model.name} has {model.n_joints} joints: a flange pose leaves its self-motion "
            "open, so the joints cannot be recovered from the poses (record joints_rad)"
        )
    return None


def _wrapped(delta: np.ndarray) -> np.ndarray:
    return (delta + np.pi) % (2.0 * np.pi) - np.pi


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.max(np.abs(_wrapped(a - b))) < SAME_SOLUTION_RAD)


def _first_solutions(model: ArmModel, pose: Pose, rng: np.random.Generator) -> list[np.ndarray]:
    """The distinct inverse-kinematics solutions of one pose, in a fixed order."""
    found: list[np.ndarray] = []
    for _ in range(FIRST_FRAME_STARTS):
        try:
            q = np.asarray(solve_ik(model, pose, seeds=[], rng=rng, restarts=1).joints_rad)
        except UnreachablePoseError:
            continue
        if not any(_same(q, p) for p in found):
            found.append(q)
    return sorted(found, key=lambda q: tuple(np.round(_wrapped(q), 3)))


def _between(a: Pose, b: Pose, steps: int) -> list[Pose]:
    rotations = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a.rotation, b.rotation])))
    fractions = np.linspace(0.0, 1.0, steps + 1)[1:]
    matrices = rotations(fractions).as_matrix()
    return [
        Pose(m, (1.0 - t) * a.translation + t * b.translation)
        for m, t in zip(matrices, fractions, strict=True)
    ]


def _step(model: ArmModel, goal: Pose, q: np.ndarray) -> np.ndarray | None:
    """The solution nearest `q` of one pose: from `q` itself, else the nearest of fresh starts."""
    try:
        return np.asarray(solve_ik(model, goal, seeds=[q], rng=_NO_RESTARTS, restarts=0).joints_rad)
    except UnreachablePoseError:
        pass
    found = _first_solutions(model, goal, np.random.default_rng(1))
    if not found:
        return None
    return min(found, key=lambda s: float(np.sum(np.abs(_wrapped(s - q)))))


_NO_RESTARTS = np.random.default_rng(0)
"""The generator `solve_ik` asks for; with no restarts it draws nothing."""


def _follow(model: ArmModel, poses: Sequence[Pose], start: np.ndarray) -> JointBranch | None:
    """Follow one branch through the frames by continuation (None: a frame it cannot reach).

    An interpolated pose the solver does not reach from the previous joints (outside the
    limits, or at a singularity) is stepped over; a frame it does not reach from there takes
    the nearest of its solutions, and counts as a jump.
    """
    q = start
    joints = [tuple(float(v) for v in start)]
    jumps: list[int] = []
    for k in range(1, len(poses)):
        jumped = False
        path = _between(poses[k - 1], poses[k], CONTINUATION_STEPS)
        for goal in path[:-1]:
            try:
                nxt = np.asarray(
                    solve_ik(model, goal, seeds=[q], rng=_NO_RESTARTS, restarts=0).joints_rad
                )
            except UnreachablePoseError:
                continue
            jumped |= bool(np.max(np.abs(nxt - q)) > BRANCH_JUMP_RAD)
            q = nxt
        reached = _step(model, path[-1], q)
        if reached is None:
            return None
        jumped |= bool(np.max(np.abs(reached - q)) > BRANCH_JUMP_RAD)
        q = reached
        joints.append(tuple(float(v) for v in q))
        if jumped:
            jumps.append(k)
    return JointBranch(joints_rad=tuple(joints), jumps=tuple(jumps))


def session_branches(model: ArmModel, base_T_flange: Sequence[Pose]) -> tuple[JointBranch, ...]:
    """The candidate joint angles of a session, one per configuration branch (module docstring).

    Args:
        model: The nominal arm (what the controller computes `base_T_flange` with).
        base_T_flange: The reported flange poses, in capture order.

    Returns:
        Distinct branches that reach every frame within the joint limits, at most
        `MAX_BRANCHES`, those without jumps first; empty when the arm's joints are not
        determined by its poses (`joints_from_poses_reason`) or no branch reaches every frame.
    """
    if joints_from_poses_reason(model) is not None or not base_T_flange:
        return ()
    poses = list(base_T_flange)
    starts = _first_solutions(model, poses[0], np.random.default_rng(0))
    branches: list[JointBranch] = []
    for start in starts:
        branch = _follow(model, poses, start)
        if branch is None or any(
            all(
                _same(np.asarray(a), np.asarray(b))
                for a, b in zip(branch.joints_rad, o.joints_rad, strict=True)
            )
            for o in branches
        ):
            continue
        branches.append(branch)
    branches.sort(key=lambda b: len(b.jumps))
    return tuple(branches[:MAX_BRANCHES])


def matched_branches(
    before: Sequence[JointBranch], after: Sequence[JointBranch]
) -> tuple[JointBranch, ...]:
    """`after` ordered like `before`: each old branch's place taken by the nearest new one.

    Poses that moved a little (a clock offset applied) give the same branches in maybe
    another order; a fit refers to its branch by place. Unmatched new branches follow.
    """
    left = list(after)
    out: list[JointBranch] = []
    for old in before:
        if not left:
            break
        cost = [
            float(np.sum(np.abs(_wrapped(np.asarray(b.joints_rad) - np.asarray(old.joints_rad)))))
            if len(b.joints_rad) == len(old.joints_rad)
            else math.inf
            for b in left
        ]
        out.append(left.pop(int(np.argmin(cost))))
    return (*out, *left)


__all__ = [
    "BRANCH_JUMP_RAD",
    "CONTINUATION_STEPS",
    "JointBranch",
    "joints_from_poses_reason",
    "matched_branches",
    "session_branches",
]
