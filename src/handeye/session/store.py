"""The session folder: a valid data set at every moment plus `session.json` to resume from.

```
FOLDER/
  dataset.json      handeye.dataset/1, written with the first kept frame, one frame per keep
  images/000.png    one image per kept frame, written before the frame enters dataset.json
  session.json      handeye.session/1: settings, plan position, every attempt and its outcome
```

`session.json`:

```
{"format": "handeye.session/1", "setup": "eye-in-hand", "target": {...}, "camera": {...} | null,
 "n_poses": 15, "max_attempts": 45, "settle_s": 0.0, "camera_retries": 3, "retry_sleep_s": 0.0,
 "status": "in-progress" | "complete" | "attempts-exhausted" | "plan-exhausted",
 "next_plan_index": 7, "n_kept": 5,
 "attempts": [{"plan_index": 0, "commanded_base_T_flange": 4x4, "outcome": "kept" | reason,
               "frame": 0 | null, "detail": "...", "camera_failures": 0}, ...],
 "meta": {...}}                      # the caller's (e.g. how to re-create the simulator)
```

Write order (each file replaced atomically): image, then `dataset.json`, then `session.json`.
Each kept frame also records its `plan_index` and commanded pose in its own `meta`, so a stop
between the last two writes is repaired on resume from `dataset.json` alone: nothing taken is
lost and no plan entry is taken twice.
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

from handeye._types import Image
from handeye.camera import CameraModel
from handeye.dataset import DATASET_FILE, Frame
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.session.devices import SkipReason
from handeye.setup import Setup
from handeye.targets import Target, target_from_dict

SESSION_FILE = "session.json"
SESSION_FORMAT = "handeye.session/1"
IMAGES_DIR = "images"
KEPT = "kept"
"""The `outcome` of an attempt that produced a frame."""


class SessionStatus(str, Enum):
    """Where a session stands."""

    IN_PROGRESS = "in-progress"
    COMPLETE = "complete"
    ATTEMPTS_EXHAUSTED = "attempts-exhausted"
    PLAN_EXHAUSTED = "plan-exhausted"


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Attempt:
    """One plan entry the session tried.

    Attributes:
        plan_index: Position of the entry in the plan (0-based).
        commanded_base_T_flange: The pose the robot was sent to, metres.
        reason: Why it was skipped, or None when it produced a frame.
        detail: The backend's or detector's message (empty when kept).
        frame_index: Index of the frame in the data set when kept, else None.
        camera_failures: Captures that failed (and were retried) at this pose.
    """

    plan_index: int
    commanded_base_T_flange: Pose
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
        target: The calibration target.
        camera: Intrinsics reported by the camera at the start, or None.
        n_poses: Frames to keep.
        max_attempts: Plan entries to try at most.
        settle_s: Wait after each move before capturing, seconds.
        camera_retries: Retries after a failed capture.
        retry_sleep_s: Wait between capture retries, seconds.
        status: Where the session stands.
        attempts: Every attempt, in plan order (`attempts[k].plan_index == k`).
        meta: The caller's free-form block.
    """

    folder: Path
    setup: Setup
    target: Target
    camera: CameraModel | None
    n_poses: int
    max_attempts: int
    settle_s: float
    camera_retries: int
    retry_sleep_s: float
    status: SessionStatus
    attempts: tuple[Attempt, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=dict)

    @property
    def next_plan_index(self) -> int:
        """The plan entry the session continues with."""
        return len(self.attempts)

    @property
    def n_kept(self) -> int:
        """Frames kept so far."""
        return sum(1 for a in self.attempts if a.kept)


def check_settings(
    *,
    n_poses: int,
    max_attempts: int,
    settle_s: float,
    camera_retries: int,
    retry_sleep_s: float,
) -> None:
    """Validate the session settings.

    Raises:
        InvalidInputError: Naming the setting, the expected and the given value.
    """
    for name, value, low in (
        ("n_poses", n_poses, 1),
        ("max_attempts", max_attempts, 1),
        ("camera_retries", camera_retries, 0),
    ):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            msg = f"session: expected {name} an integer >= {low}, got {value!r}"
            raise InvalidInputError(msg)
    for name, seconds in (("sleep_seconds", settle_s), ("retry_sleep_seconds", retry_sleep_s)):
        if not isinstance(seconds, int | float) or not math.isfinite(seconds) or seconds < 0:
            msg = f"session: expected {name} a finite number of seconds >= 0, got {seconds!r}"
            raise InvalidInputError(msg)


def _attempt_to_dict(attempt: Attempt) -> dict[str, Any]:
    return {
        "plan_index": attempt.plan_index,
        "commanded_base_T_flange": attempt.commanded_base_T_flange.as_matrix().tolist(),
        "outcome": KEPT if attempt.reason is None else attempt.reason.value,
        "frame": attempt.frame_index,
        "detail": attempt.detail,
        "camera_failures": attempt.camera_failures,
    }


def state_to_dict(state: SessionState) -> dict[str, Any]:
    """Serialise a session state as the `handeye.session/1` document."""
    return {
        "format": SESSION_FORMAT,
        "setup": state.setup.value,
        "target": state.target.as_dict(),
        "camera": None if state.camera is None else state.camera.as_dict(),
        "n_poses": int(state.n_poses),
        "max_attempts": int(state.max_attempts),
        "settle_s": float(state.settle_s),
        "camera_retries": int(state.camera_retries),
        "retry_sleep_s": float(state.retry_sleep_s),
        "status": state.status.value,
        "next_plan_index": state.next_plan_index,
        "n_kept": state.n_kept,
        "attempts": [_attempt_to_dict(a) for a in state.attempts],
        "meta": dict(state.meta),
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


def _attempt_from_dict(data: Any, index: int, where: str) -> Attempt:
    at = f"{where}: attempts[{index}]"
    if not isinstance(data, Mapping):
        msg = f"{at}: expected an object, got {type(data).__name__}"
        raise InvalidInputError(msg)
    if _field(data, "plan_index", at) != index:
        msg = f"{at}: expected plan_index {index}, got {data['plan_index']!r}"
        raise InvalidInputError(msg)
    outcome = _field(data, "outcome", at)
    reason: SkipReason | None = None
    if outcome != KEPT:
        try:
            reason = SkipReason(outcome)
        except ValueError:
            names = ", ".join([KEPT, *(r.value for r in SkipReason)])
            msg = f"{at}: expected outcome one of {names}, got {outcome!r}"
            raise InvalidInputError(msg) from None
    frame = data.get("frame")
    if (reason is None) != isinstance(frame, int):
        msg = f"{at}: expected a frame index exactly when the outcome is 'kept', got {frame!r}"
        raise InvalidInputError(msg)
    try:
        commanded = Pose.from_matrix(_field(data, "commanded_base_T_flange", at))
    except InvalidInputError as err:
        msg = f"{at}: commanded_base_T_flange: {err}"
        raise InvalidInputError(msg) from None
    failures = data.get("camera_failures", 0)
    if isinstance(failures, bool) or not isinstance(failures, int) or failures < 0:
        msg = f"{at}: expected camera_failures an integer >= 0, got {failures!r}"
        raise InvalidInputError(msg)
    return Attempt(
        plan_index=index,
        commanded_base_T_flange=commanded,
        reason=reason,
        detail=str(data.get("detail") or ""),
        frame_index=frame,
        camera_failures=failures,
    )


def read_state(folder: Path | str) -> SessionState:
    """Read and validate `session.json` in `folder`.

    Raises:
        InvalidInputError: If the file is missing, not JSON or malformed (naming the field).
    """
    root = Path(folder)
    file = root / SESSION_FILE
    if not file.is_file():
        msg = (
            f"session: no {SESSION_FILE} in {root} (expected a folder written by a capture session)"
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
    where = str(file)
    try:
        status = SessionStatus(_field(data, "status", where))
    except ValueError:
        names = ", ".join(s.value for s in SessionStatus)
        msg = f"{where}: status: expected one of {names}, got {data['status']!r}"
        raise InvalidInputError(msg) from None
    attempts_data = _field(data, "attempts", where)
    if not isinstance(attempts_data, list):
        msg = f"{where}: attempts: expected a list, got {type(attempts_data).__name__}"
        raise InvalidInputError(msg)
    camera_data = data.get("camera")
    meta = data.get("meta") or {}
    if not isinstance(meta, Mapping):
        msg = f"{where}: meta: expected an object, got {type(meta).__name__}"
        raise InvalidInputError(msg)
    state = SessionState(
        folder=root,
        setup=Setup.parse(_field(data, "setup", where), where=f"{where}: setup"),
        target=target_from_dict(_field(data, "target", where), where=f"{where}: target"),
        camera=None
        if camera_data is None
        else CameraModel.from_dict(camera_data, where=f"{where}: camera"),
        n_poses=_field(data, "n_poses", where),
        max_attempts=_field(data, "max_attempts", where),
        settle_s=_field(data, "settle_s", where),
        camera_retries=_field(data, "camera_retries", where),
        retry_sleep_s=_field(data, "retry_sleep_s", where),
        status=status,
        attempts=tuple(_attempt_from_dict(a, i, where) for i, a in enumerate(attempts_data)),
        meta=MappingProxyType(dict(meta)),
    )
    try:
        check_settings(
            n_poses=state.n_poses,
            max_attempts=state.max_attempts,
            settle_s=state.settle_s,
            camera_retries=state.camera_retries,
            retry_sleep_s=state.retry_sleep_s,
        )
    except InvalidInputError as err:
        msg = f"{where}: {err}"
        raise InvalidInputError(msg) from None
    return state


def image_name(frame_index: int) -> str:
    """Relative path of a kept frame's image inside the session folder."""
    return f"{IMAGES_DIR}/{frame_index:03d}.png"


def write_image(folder: Path, frame_index: int, image: Image) -> str:
    """Encode `image` as PNG into the session folder atomically; return its relative path.

    Raises:
        InvalidInputError: If the image cannot be encoded.
    """
    import cv2

    from handeye.files import atomic_write_bytes

    ok, buffer = cv2.imencode(".png", image)
    if not ok:
        msg = f"frame {frame_index}: expected an image OpenCV can encode as PNG, got shape {image.shape}"
        raise InvalidInputError(msg)
    name = image_name(frame_index)
    atomic_write_bytes(folder / name, buffer.tobytes())
    return name


def frame_plan_index(frame: Frame, index: int) -> int:
    """The plan entry a kept frame came from (from its `meta`).

    Raises:
        InvalidInputError: If the frame carries no plan index (not written by a session).
    """
    value = frame.meta.get("plan_index")
    if isinstance(value, bool) or not isinstance(value, int):
        msg = (
            f"{DATASET_FILE}: frame {index}: expected meta.plan_index (an integer written by "
            f"the capture session), got {value!r}"
        )
        raise InvalidInputError(msg)
    return value


def frame_commanded_pose(frame: Frame, index: int) -> Pose:
    """The commanded pose recorded in a kept frame's `meta` (the measured one if absent)."""
    value = frame.meta.get("commanded_base_T_flange")
    if value is None:
        return frame.base_T_flange
    try:
        return Pose.from_matrix(value)
    except InvalidInputError as err:
        msg = f"{DATASET_FILE}: frame {index}: meta.commanded_base_T_flange: {err}"
        raise InvalidInputError(msg) from None


__all__ = [
    "IMAGES_DIR",
    "KEPT",
    "SESSION_FILE",
    "SESSION_FORMAT",
    "Attempt",
    "SessionState",
    "SessionStatus",
    "check_settings",
    "frame_commanded_pose",
    "frame_plan_index",
    "image_name",
    "read_state",
    "state_to_dict",
    "write_image",
]
