"""`session.json`: a session's settings, its plan position and every attempt's outcome.

```
{"format": "handeye.session/1", "setup": "eye-in-hand", "target": {...} | null,
 "camera": {...} | null, "robot": {"model": "ur5e"} | null,
 "n_poses": 15 | null, "max_attempts": 45 | null,          # null: no limit
 "settle_s": 0.0, "camera_retries": 3, "retry_sleep_s": 0.0,
 "status": "in-progress" | "complete" | "goal-reached" | "attempts-exhausted" | "plan-exhausted",
 "stop_when": {...} | null,          # the stopping rule's settings (null: none)
 "goal_check": {"n_frames": 8, "reached": true, "summary": "...", ...} | null,  # its last answer
 "next_plan_index": 7, "n_kept": 5,
 "attempts": [{"plan_index": 0, "commanded_base_T_flange": 4x4 | "commanded_joints_rad": [...],
               "outcome": "kept" | reason, "frame": 0 | null, "detail": "...",
               "camera_failures": 0}, ...],
 "meta": {...},                      # the caller's (how to re-create the backend)
 "dataset_meta": {...}}              # merged into dataset.json's meta when it is created
```

An attempt without a commanded pose or joints is a `STAY` entry (observed where the arm was).
`target` is null for tracked-pose sessions; `camera` is set with the first kept frame.
`stop_when` and `goal_check` are absent from sessions written before the stopping rule
(`handeye.session.goal`) and read as null.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.kinematics import RobotDescription, robot_from_dict
from handeye.session.devices import SkipReason
from handeye.session.goal import GoalCheck
from handeye.session.plan import PlanEntry, entry_from_dict, entry_to_dict
from handeye.targets import Target, target_from_dict

SESSION_FILE = "session.json"
SESSION_FORMAT = "handeye.session/1"
KEPT = "kept"
"""The `outcome` of an attempt that produced a frame."""


class SessionStatus(str, Enum):
    """Where a session stands."""

    IN_PROGRESS = "in-progress"
    COMPLETE = "complete"
    GOAL_REACHED = "goal-reached"
    ATTEMPTS_EXHAUSTED = "attempts-exhausted"
    PLAN_EXHAUSTED = "plan-exhausted"


def _is_count(value: Any, low: int) -> bool:
    return (
        not isinstance(value, bool) and isinstance(value, int | np.integer) and bool(value >= low)
    )


def _is_seconds(value: Any) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, int | float)
        and math.isfinite(value)
        and value >= 0
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class CaptureSettings:
    """How each stop is taken.

    Attributes:
        settle_s: Wait after each move before observing (the arm settles), seconds.
        camera_retries: Retries after a failed capture before the stop is skipped.
        retry_sleep_s: Wait between those retries, seconds.
    """

    settle_s: float = 0.0
    camera_retries: int = 3
    retry_sleep_s: float = 0.0

    def __post_init__(self) -> None:
        if not _is_count(self.camera_retries, 0):
            msg = f"session: expected camera_retries an integer >= 0, got {self.camera_retries!r}"
            raise InvalidInputError(msg)
        for name in ("settle_s", "retry_sleep_s"):
            value = getattr(self, name)
            if not _is_seconds(value):
                msg = f"session: expected {name} a finite number of seconds >= 0, got {value!r}"
                raise InvalidInputError(msg)
            object.__setattr__(self, name, float(value))
        object.__setattr__(self, "camera_retries", int(self.camera_retries))


def check_limits(*, n_poses: Any, max_attempts: Any) -> None:
    """Validate the frame and attempt limits (None: no limit).

    Raises:
        InvalidInputError: Naming the setting, the expected and the given value.
    """
    for name, value in (("n_poses", n_poses), ("max_attempts", max_attempts)):
        if value is not None and not _is_count(value, 1):
            msg = f"session: expected {name} an integer >= 1 or none (no limit), got {value!r}"
            raise InvalidInputError(msg)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Attempt:
    """One plan entry the session tried.

    Attributes:
        plan_index: Position of the entry in the plan (0-based).
        entry: The entry (a commanded pose, a joint target or STAY).
        reason: Why it was skipped, or None when it produced a frame.
        detail: The backend's or detector's message (empty when kept).
        frame_index: Index of the frame in the data set when kept, else None.
        camera_failures: Captures that failed (and were retried) at this stop.
    """

    plan_index: int
    entry: PlanEntry
    reason: SkipReason | None = None
    detail: str = ""
    frame_index: int | None = None
    camera_failures: int = 0

    @property
    def kept(self) -> bool:
        """True when the attempt produced a frame."""
        return self.reason is None


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class SessionState:
    """The contents of `session.json`.

    Attributes:
        folder: The session folder.
        setup: Eye-in-hand or eye-to-hand.
        target: The calibration target (None: tracked poses only).
        camera: Intrinsics stored with the first kept frame, or None.
        robot: The arm's kinematic description stored in the data set, or None.
        n_poses: Frames to keep (None: until the plan ends).
        max_attempts: Plan entries to try at most (None: no limit).
        settings: Settling and camera retries.
        status: Where the session stands.
        attempts: Every attempt, in plan order (`attempts[k].plan_index == k`).
        meta: The caller's free-form block (how to re-create the backend).
        dataset_meta: Merged into the data set's `meta` when it is created.
        stop_when: The stopping rule's settings (`StopRule.as_dict`), or None.
        goal_check: The stopping rule's last answer, or None.
    """

    folder: Path
    setup: Setup
    target: Target | None
    camera: CameraModel | None
    robot: RobotDescription | None
    n_poses: int | None
    max_attempts: int | None
    settings: CaptureSettings
    status: SessionStatus
    attempts: tuple[Attempt, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=dict)
    dataset_meta: Mapping[str, Any] = field(default_factory=dict)
    stop_when: Mapping[str, Any] | None = None
    goal_check: GoalCheck | None = None

    @property
    def next_plan_index(self) -> int:
        """The plan entry the session continues with."""
        return len(self.attempts)

    @property
    def n_kept(self) -> int:
        """Frames kept so far."""
        return sum(1 for a in self.attempts if a.kept)


# ---- JSON ---------------------------------------------------------------------------------------


def _attempt_to_dict(attempt: Attempt) -> dict[str, Any]:
    return {
        "plan_index": attempt.plan_index,
        **entry_to_dict(attempt.entry),
        "outcome": KEPT if attempt.reason is None else attempt.reason.value,
        "frame": attempt.frame_index,
        "detail": attempt.detail,
        "camera_failures": attempt.camera_failures,
    }


def state_to_dict(state: SessionState) -> dict[str, Any]:
    """Serialise a session state as the `handeye.session/1` document."""
    settings = state.settings
    return {
        "format": SESSION_FORMAT,
        "setup": state.setup.value,
        "target": None if state.target is None else state.target.as_dict(),
        "camera": None if state.camera is None else state.camera.as_dict(),
        "robot": None if state.robot is None else state.robot.as_dict(),
        "n_poses": state.n_poses,
        "max_attempts": state.max_attempts,
        "settle_s": settings.settle_s,
        "camera_retries": settings.camera_retries,
        "retry_sleep_s": settings.retry_sleep_s,
        "status": state.status.value,
        "next_plan_index": state.next_plan_index,
        "n_kept": state.n_kept,
        "attempts": [_attempt_to_dict(a) for a in state.attempts],
        "meta": dict(state.meta),
        "dataset_meta": dict(state.dataset_meta),
        "stop_when": None if state.stop_when is None else dict(state.stop_when),
        "goal_check": None if state.goal_check is None else state.goal_check.as_dict(),
    }


def write_state(state: SessionState) -> Path:
    """Replace `session.json` atomically and return its path."""
    from handeye.files import atomic_write_json

    return atomic_write_json(state.folder / SESSION_FILE, state_to_dict(state))


def _field(data: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in data:
        msg = f"{where}: missing {key!r}"
        raise InvalidInputError(msg)
    return data[key]


def _reason(outcome: Any, at: str) -> SkipReason | None:
    if outcome == KEPT:
        return None
    try:
        return SkipReason(outcome)
    except ValueError:
        names = ", ".join([KEPT, *(r.value for r in SkipReason)])
        msg = f"{at}: expected outcome one of {names}, got {outcome!r}"
        raise InvalidInputError(msg) from None


def _attempt_from_dict(data: Any, index: int, where: str) -> Attempt:
    at = f"{where}: attempts[{index}]"
    data = checked_mapping(data, where=at)
    if _field(data, "plan_index", at) != index:
        msg = f"{at}: expected plan_index {index}, got {data['plan_index']!r}"
        raise InvalidInputError(msg)
    reason = _reason(_field(data, "outcome", at), at)
    frame = data.get("frame")
    if (reason is None) != isinstance(frame, int):
        msg = f"{at}: expected a frame index exactly when the outcome is 'kept', got {frame!r}"
        raise InvalidInputError(msg)
    failures = data.get("camera_failures", 0)
    if not _is_count(failures, 0):
        msg = f"{at}: expected camera_failures an integer >= 0, got {failures!r}"
        raise InvalidInputError(msg)
    return Attempt(
        plan_index=index,
        entry=entry_from_dict(data, at),
        reason=reason,
        detail=str(data.get("detail") or ""),
        frame_index=frame,
        camera_failures=int(failures),
    )


def _mapping(data: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    value = checked_mapping(data.get(key) or {}, where=f"{where}: {key}")
    return MappingProxyType(dict(value))


def _read_json(folder: Path) -> Mapping[str, Any]:
    file = folder / SESSION_FILE
    if not file.is_file():
        msg = (
            f"session: no {SESSION_FILE} in {folder} (expected a folder written by a capture "
            "session)"
        )
        raise InvalidInputError(msg)
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        msg = f"{file}: expected a JSON document, got unreadable content ({err})"
        raise InvalidInputError(msg) from None
    if not isinstance(data, Mapping) or data.get("format") != SESSION_FORMAT:
        got = data.get("format") if isinstance(data, Mapping) else type(data).__name__
        msg = f"{file}: format: expected {SESSION_FORMAT!r}, got {got!r}"
        raise InvalidInputError(msg)
    return data


def _settings(data: Mapping[str, Any], where: str) -> CaptureSettings:
    try:
        settings = CaptureSettings(
            settle_s=_field(data, "settle_s", where),
            camera_retries=_field(data, "camera_retries", where),
            retry_sleep_s=_field(data, "retry_sleep_s", where),
        )
        check_limits(n_poses=data.get("n_poses"), max_attempts=data.get("max_attempts"))
    except InvalidInputError as err:
        if str(err).startswith(where):
            raise
        msg = f"{where}: {err}"
        raise InvalidInputError(msg) from None
    return settings


def read_state(folder: Path | str) -> SessionState:
    """Read and validate `session.json` in `folder`.

    Raises:
        InvalidInputError: If the file is missing, not JSON or malformed (naming the field).
    """
    root = Path(folder)
    data = _read_json(root)
    where = str(root / SESSION_FILE)
    try:
        status = SessionStatus(_field(data, "status", where))
    except ValueError:
        names = ", ".join(s.value for s in SessionStatus)
        msg = f"{where}: status: expected one of {names}, got {data['status']!r}"
        raise InvalidInputError(msg) from None
    attempts = _field(data, "attempts", where)
    if not isinstance(attempts, list):
        msg = f"{where}: attempts: expected a list, got {type(attempts).__name__}"
        raise InvalidInputError(msg)
    target, camera, robot = data.get("target"), data.get("camera"), data.get("robot")
    stop_when, check = data.get("stop_when"), data.get("goal_check")
    return SessionState(
        folder=root,
        setup=Setup.parse(_field(data, "setup", where), where=f"{where}: setup"),
        target=None if target is None else target_from_dict(target, where=f"{where}: target"),
        camera=None if camera is None else CameraModel.from_dict(camera, where=f"{where}: camera"),
        robot=None if robot is None else robot_from_dict(robot, where=f"{where}: robot"),
        n_poses=data.get("n_poses"),
        max_attempts=data.get("max_attempts"),
        settings=_settings(data, where),
        status=status,
        attempts=tuple(_attempt_from_dict(a, i, where) for i, a in enumerate(attempts)),
        meta=_mapping(data, "meta", where),
        dataset_meta=_mapping(data, "dataset_meta", where),
        stop_when=None if stop_when is None else _mapping(data, "stop_when", where),
        goal_check=None
        if check is None
        else GoalCheck.from_dict(check, where=f"{where}: goal_check"),
    )


__all__ = [
    "KEPT",
    "SESSION_FILE",
    "SESSION_FORMAT",
    "Attempt",
    "CaptureSettings",
    "SessionState",
    "SessionStatus",
    "check_limits",
    "read_state",
    "state_to_dict",
    "write_state",
]
