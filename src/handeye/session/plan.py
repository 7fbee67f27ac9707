"""Plan entries: where the capture engine sends the robot before each observation.

A plan is any iterable of entries, tried in order:

- a `Pose`: a commanded `base_T_flange` (metres), moved to with `Robot.move_to_pose`;
- a `JointTarget`: a joint configuration (radians), moved to with `Robot.move_to_joints`;
- `STAY`: no move; observe where the arm is (an operator moved it, as with the ROS capture
  node, or it is already there).

Each attempt records its entry (`session.json`, and the kept frame's `meta`), so a resumed
session can check that it walks the same plan again.

Conventions:
    Poses in metres, joint positions in radians, as everywhere in the core.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.session.devices import Robot

MATCH_ROT_TOL_RAD = 1e-9
"""A replayed pose entry must match the recorded commanded rotation within this angle."""

MATCH_TRANS_TOL_M = 1e-9
"""A replayed pose entry must match the recorded commanded position within this distance."""

MATCH_JOINT_TOL_RAD = 1e-9
"""A replayed joint entry must match the recorded joints within this angle, per joint."""

POSE_KEY = "commanded_base_T_flange"
"""Key of a pose entry in `session.json` attempts and in a kept frame's `meta` (4x4, metres)."""

JOINTS_KEY = "commanded_joints_rad"
"""Key of a joint entry (radians)."""


@dataclass(frozen=True, slots=True)
class JointTarget:
    """A plan entry in joint space.

    Attributes:
        joints_rad: The joint configuration, radians (one value per joint).
    """

    joints_rad: tuple[float, ...]

    def __post_init__(self) -> None:
        values = tuple(float(v) for v in self.joints_rad)
        if not values or not all(math.isfinite(v) for v in values):
            msg = f"joint target: expected finite joint positions in radians, got {self.joints_rad!r:.80}"
            raise InvalidInputError(msg)
        object.__setattr__(self, "joints_rad", values)


@dataclass(frozen=True, slots=True)
class Stay:
    """A plan entry that does not move the robot (use the `STAY` constant)."""


STAY = Stay()
"""Observe where the robot is, without moving it."""

PlanEntry = Pose | JointTarget | Stay
"""What a plan yields."""


def checked_entry(entry: Any, plan_index: int) -> PlanEntry:
    """Return `entry` if it is a plan entry.

    Raises:
        InvalidInputError: Naming the plan position and the type given.
    """
    if not isinstance(entry, Pose | JointTarget | Stay):
        msg = (
            f"plan entry {plan_index}: expected a Pose, JointTarget or STAY, "
            f"got {type(entry).__name__}"
        )
        raise InvalidInputError(msg)
    return entry


def move_to(robot: Robot, entry: PlanEntry) -> None:
    """Send the robot to a plan entry (nothing for `STAY`).

    Raises:
        PoseUnreachableError: If the robot cannot reach it.
        MotionPlanningError: If no acceptable path is found.
    """
    if isinstance(entry, Pose):
        robot.move_to_pose(entry)
    elif isinstance(entry, JointTarget):
        robot.move_to_joints(entry.joints_rad)


def entry_to_dict(entry: PlanEntry) -> dict[str, Any]:
    """The JSON keys that record an entry (none for `STAY`)."""
    if isinstance(entry, Pose):
        return {POSE_KEY: entry.as_matrix().tolist()}
    if isinstance(entry, JointTarget):
        return {JOINTS_KEY: list(entry.joints_rad)}
    return {}


def entry_from_dict(data: Mapping[str, Any], where: str) -> PlanEntry:
    """Read the entry recorded by `entry_to_dict` (`STAY` when neither key is set).

    Raises:
        InvalidInputError: If a recorded value is malformed.
    """
    pose, joints = data.get(POSE_KEY), data.get(JOINTS_KEY)
    try:
        if pose is not None:
            return Pose.from_matrix(pose)
        if joints is not None:
            if not isinstance(joints, list | tuple):
                msg = f"expected a list of radians, got {joints!r:.60}"
                raise InvalidInputError(msg)
            return JointTarget(tuple(joints))
    except (InvalidInputError, TypeError, ValueError) as err:
        key = POSE_KEY if pose is not None else JOINTS_KEY
        msg = f"{where}: {key}: {err}"
        raise InvalidInputError(msg) from None
    return STAY


def describe_entry(entry: PlanEntry) -> str:
    """A few words about an entry, for messages."""
    if isinstance(entry, Pose):
        return "a pose"
    if isinstance(entry, JointTarget):
        return f"joints {[round(v, 4) for v in entry.joints_rad]} rad"
    return "STAY"


def entries_match(entry: PlanEntry, recorded: PlanEntry) -> bool:
    """True when a replayed entry is the one the session tried before."""
    if isinstance(entry, Pose) and isinstance(recorded, Pose):
        return entry.is_close(
            recorded, rot_tol_rad=MATCH_ROT_TOL_RAD, trans_tol_m=MATCH_TRANS_TOL_M
        )
    if isinstance(entry, JointTarget) and isinstance(recorded, JointTarget):
        return len(entry.joints_rad) == len(recorded.joints_rad) and all(
            abs(a - b) <= MATCH_JOINT_TOL_RAD
            for a, b in zip(entry.joints_rad, recorded.joints_rad, strict=True)
        )
    return isinstance(entry, Stay) and isinstance(recorded, Stay)


def check_replayed(entry: PlanEntry, recorded: PlanEntry, plan_index: int) -> None:
    """Refuse a replayed entry that is not the one the session tried at `plan_index`.

    Raises:
        InvalidInputError: Saying how far the entry is from the recorded one.
    """
    if not entries_match(entry, recorded):
        msg = (
            f"plan entry {plan_index}: expected the pose the session commanded "
            f"before (resume with the same plan), got {mismatch_detail(entry, recorded)}"
        )
        raise InvalidInputError(msg)


def mismatch_detail(entry: PlanEntry, recorded: PlanEntry) -> str:
    """How far a replayed entry is from the recorded one."""
    if isinstance(entry, Pose) and isinstance(recorded, Pose):
        return (
            f"one {entry.translation_distance_to(recorded):.3g} m / "
            f"{entry.rotation_angle_to(recorded):.3g} rad away"
        )
    return f"{describe_entry(entry)} instead of {describe_entry(recorded)}"


__all__ = [
    "JOINTS_KEY",
    "MATCH_JOINT_TOL_RAD",
    "MATCH_ROT_TOL_RAD",
    "MATCH_TRANS_TOL_M",
    "POSE_KEY",
    "STAY",
    "JointTarget",
    "PlanEntry",
    "Stay",
    "check_replayed",
    "checked_entry",
    "describe_entry",
    "entries_match",
    "entry_from_dict",
    "entry_to_dict",
    "mismatch_detail",
    "move_to",
]
