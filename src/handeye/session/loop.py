"""The capture loop a real run shares with the simulated one: move, settle, capture, detect, keep.

`run_session` walks a pose plan: for each entry it moves the robot, waits `sleep_seconds`,
captures (retrying failed captures), detects the target and either keeps the frame (image
file plus the measured robot pose, written to the session folder at once) or logs why the
entry was skipped. It stops after `n_poses` kept frames, `max_attempts` plan entries, or at
the end of the plan. The folder is a valid data set from the first kept frame on; an
interrupted session continues with `resume_session` at the first plan entry without a
recorded outcome (see `handeye.session.store` for the folder layout and write order).

Plans are iterables of commanded `base_T_flange` poses (a list, or a generator that yields
candidates). Resuming needs the same plan again: the entries already tried are compared
with the recorded ones and skipped.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handeye._types import Image
from handeye.camera import CameraModel
from handeye.dataset import DATASET_FILE, Dataset, Frame, append_frame, load_dataset, save_dataset
from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.session.devices import (
    Camera,
    CaptureError,
    MotionPlanningError,
    PoseUnreachableError,
    Robot,
    SkipReason,
)
from handeye.session.store import (
    SESSION_FILE,
    Attempt,
    SessionState,
    SessionStatus,
    check_settings,
    frame_commanded_pose,
    frame_plan_index,
    read_state,
    write_image,
    write_state,
)
from handeye.setup import Setup
from handeye.targets import Target

logger = logging.getLogger(__name__)

PLAN_MATCH_ROT_TOL_RAD = 1e-9
"""A resumed plan entry must match the recorded commanded rotation within this angle."""

PLAN_MATCH_TRANS_TOL_M = 1e-9
"""A resumed plan entry must match the recorded commanded position within this distance."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class SessionProgress:
    """What a progress callback receives after each attempt (and once at the start).

    Attributes:
        kept: Frames kept so far (`done`).
        n_poses: Frames wanted (`total`).
        attempts: Plan entries tried so far.
        max_attempts: Cap on plan entries.
        attempt: The attempt just finished; None for the report at the start.
    """

    kept: int
    n_poses: int
    attempts: int
    max_attempts: int
    attempt: Attempt | None = None

    @property
    def done(self) -> int:
        """Frames kept so far."""
        return self.kept

    @property
    def total(self) -> int:
        """Frames wanted."""
        return self.n_poses


SessionCallback = Callable[[SessionProgress], None]


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class SessionResult:
    """The outcome of a (possibly resumed) capture session.

    Attributes:
        folder: The session folder (a data set when any frame was kept).
        setup: Eye-in-hand or eye-to-hand.
        frames: Every kept frame, in data set order (image paths relative to `folder`).
        attempts: Every plan entry tried, in plan order, kept or skipped with a reason.
        status: Why the session stopped.
        n_poses: Frames wanted.
        max_attempts: Cap on plan entries.
    """

    folder: Path
    setup: Setup
    frames: tuple[Frame, ...]
    attempts: tuple[Attempt, ...]
    status: SessionStatus
    n_poses: int
    max_attempts: int

    @property
    def skipped(self) -> tuple[Attempt, ...]:
        """The attempts that produced no frame, each with its reason."""
        return tuple(a for a in self.attempts if not a.kept)

    @property
    def complete(self) -> bool:
        """True when `n_poses` frames were kept."""
        return self.status is SessionStatus.COMPLETE

    @property
    def next_plan_index(self) -> int:
        """The plan entry a resumed session would continue with."""
        return len(self.attempts)

    @property
    def dataset_path(self) -> Path:
        """The data set file (exists once a frame was kept)."""
        return self.folder / DATASET_FILE


# ---- one attempt ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class _Capture:
    image: Image | None
    failures: int
    detail: str


def _checked_image(image: Any) -> Image:
    array = np.asarray(image)
    ok_shape = array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (1, 3))
    if array.dtype != np.uint8 or not ok_shape or array.size == 0:
        msg = (
            f"camera: expected an 8-bit image of shape (H, W) or (H, W, 3), got dtype "
            f"{array.dtype} shape {array.shape}"
        )
        raise CaptureError(msg)
    return array


def _capture(
    camera: Camera, *, retries: int, retry_sleep_s: float, sleep: Callable[[float], None]
) -> _Capture:
    failures = 0
    while True:
        try:
            return _Capture(image=_checked_image(camera.capture()), failures=failures, detail="")
        except CaptureError as err:
            failures += 1
            logger.info("capture failed (%d of %d tries): %s", failures, retries + 1, err)
            if failures > retries:
                detail = f"{failures} captures failed; last: {err}"
                return _Capture(image=None, failures=failures, detail=detail)
            if retry_sleep_s > 0:
                sleep(retry_sleep_s)


class _Session:
    """The loop's mutable working state (private; results are frozen values)."""

    def __init__(
        self,
        state: SessionState,
        robot: Robot,
        camera: Camera,
        *,
        frames: tuple[Frame, ...],
        progress: SessionCallback | None,
        sleep: Callable[[float], None],
    ) -> None:
        self.state = state
        self.robot = robot
        self.camera = camera
        self.frames = frames
        self.progress = progress
        self.sleep = sleep

    def report(self, attempt: Attempt | None) -> None:
        if self.progress is not None:
            self.progress(
                SessionProgress(
                    kept=len(self.frames),
                    n_poses=self.state.n_poses,
                    attempts=len(self.state.attempts),
                    max_attempts=self.state.max_attempts,
                    attempt=attempt,
                )
            )

    def attempt(self, plan_index: int, commanded: Pose) -> Attempt:
        state = self.state
        try:
            self.robot.move_to_pose(commanded)
        except PoseUnreachableError as err:
            return self._skip(plan_index, commanded, SkipReason.UNREACHABLE, str(err))
        except MotionPlanningError as err:
            return self._skip(plan_index, commanded, SkipReason.PLANNING_FAILED, str(err))
        if state.settle_s > 0:
            self.sleep(state.settle_s)
        shot = _capture(
            self.camera,
            retries=state.camera_retries,
            retry_sleep_s=state.retry_sleep_s,
            sleep=self.sleep,
        )
        if shot.image is None:
            return self._skip(
                plan_index, commanded, SkipReason.CAMERA_ERROR, shot.detail, shot.failures
            )
        measured = self.robot.flange_pose()
        try:
            detection = state.target.detect(shot.image)
        except TargetNotFoundError as err:
            return self._skip(
                plan_index, commanded, SkipReason.TARGET_NOT_VISIBLE, str(err), shot.failures
            )
        if len(detection) < state.target.min_corners:
            detail = f"only {len(detection)} corners found, need >= {state.target.min_corners}"
            return self._skip(
                plan_index, commanded, SkipReason.TARGET_NOT_VISIBLE, detail, shot.failures
            )
        return self._keep(plan_index, commanded, measured, shot)

    def _skip(
        self,
        plan_index: int,
        commanded: Pose,
        reason: SkipReason,
        detail: str,
        failures: int = 0,
    ) -> Attempt:
        logger.info("plan pose %d skipped (%s): %s", plan_index, reason.value, detail)
        attempt = Attempt(
            plan_index=plan_index,
            commanded_base_T_flange=commanded,
            reason=reason,
            detail=" ".join(detail.split()),
            camera_failures=failures,
        )
        self._record(attempt)
        return attempt

    def _keep(self, plan_index: int, commanded: Pose, measured: Pose, shot: _Capture) -> Attempt:
        state = self.state
        index = len(self.frames)
        if shot.image is None:  # pragma: no cover - the caller checks
            msg = "internal: keep without an image"
            raise InvalidInputError(msg)
        name = write_image(state.folder, index, shot.image)
        frame = Frame(
            base_T_flange=measured,
            image=name,
            name=f"{index:03d}",
            meta={
                "plan_index": plan_index,
                "commanded_base_T_flange": commanded.as_matrix().tolist(),
            },
        )
        if index == 0:
            save_dataset(
                Dataset(
                    setup=state.setup,
                    target=state.target,
                    camera=state.camera,
                    frames=(frame,),
                    root=state.folder,
                    meta={"created_by": "handeye.session", "session": SESSION_FILE},
                ),
                state.folder,
            )
        else:
            append_frame(state.folder, frame)
        self.frames = (*self.frames, frame)
        logger.info("plan pose %d kept as frame %d", plan_index, index)
        attempt = Attempt(
            plan_index=plan_index,
            commanded_base_T_flange=commanded,
            frame_index=index,
            camera_failures=shot.failures,
        )
        self._record(attempt)
        return attempt

    def _record(self, attempt: Attempt) -> None:
        self.state = dataclasses.replace(self.state, attempts=(*self.state.attempts, attempt))
        write_state(self.state)

    def finish(self, status: SessionStatus) -> SessionResult:
        self.state = dataclasses.replace(self.state, status=status)
        write_state(self.state)
        logger.info(
            "session %s: %d/%d frames kept after %d attempts (%s)",
            self.state.folder,
            len(self.frames),
            self.state.n_poses,
            len(self.state.attempts),
            status.value,
        )
        return SessionResult(
            folder=self.state.folder,
            setup=self.state.setup,
            frames=self.frames,
            attempts=self.state.attempts,
            status=status,
            n_poses=self.state.n_poses,
            max_attempts=self.state.max_attempts,
        )

    def run(self, plan: Iterator[Pose], start: int) -> SessionResult:
        self.report(None)
        plan_index = start
        while True:
            if len(self.frames) >= self.state.n_poses:
                return self.finish(SessionStatus.COMPLETE)
            if len(self.state.attempts) >= self.state.max_attempts:
                return self.finish(SessionStatus.ATTEMPTS_EXHAUSTED)
            commanded = next(plan, None)
            if commanded is None:
                return self.finish(SessionStatus.PLAN_EXHAUSTED)
            if not isinstance(commanded, Pose):
                msg = f"plan entry {plan_index}: expected a Pose, got {type(commanded).__name__}"
                raise InvalidInputError(msg)
            attempt = self.attempt(plan_index, commanded)
            self.report(attempt)
            plan_index += 1


# ---- entry points -----------------------------------------------------------------------------


def _fresh_folder(folder: Path) -> None:
    if folder.exists() and not folder.is_dir():
        msg = f"session folder: expected a folder, got the file {folder}"
        raise InvalidInputError(msg)
    for name in (SESSION_FILE, DATASET_FILE):
        if (folder / name).exists():
            msg = (
                f"session folder: {folder} already holds {name}; resume that session or choose "
                f"an empty folder"
            )
            raise InvalidInputError(msg)


def run_session(
    robot: Robot,
    camera: Camera,
    plan: Iterable[Pose],
    *,
    target: Target,
    setup: Setup | str,
    folder: Path | str,
    n_poses: int,
    max_attempts: int,
    sleep_seconds: float = 0.0,
    camera_retries: int = 3,
    retry_sleep_seconds: float = 0.0,
    progress: SessionCallback | None = None,
    sleep: Callable[[float], None] = time.sleep,
    meta: Mapping[str, Any] | None = None,
) -> SessionResult:
    """Capture a data set by walking a pose plan, persisting every kept frame as it is taken.

    Args:
        robot: The arm (see `Robot`).
        camera: The camera (see `Camera`); its `intrinsics()` are stored in the data set.
        plan: Commanded `base_T_flange` poses, metres, in the order to try them.
        target: The calibration target to detect.
        setup: Eye-in-hand or eye-to-hand.
        folder: Session folder (created; must not already hold a session or a data set).
        n_poses: Frames to keep.
        max_attempts: Plan entries to try at most (kept or skipped).
        sleep_seconds: Wait after each move before capturing (settling), seconds.
        camera_retries: Retries after a failed capture before the pose is skipped.
        retry_sleep_seconds: Wait between capture retries, seconds.
        progress: Called once at the start and after every attempt.
        sleep: The sleep function (injected for tests).
        meta: Free-form JSON-able block stored in `session.json` (e.g. how to re-create the
            backend for `resume_session`).

    Returns:
        The kept frames, every attempt with its outcome, and why the session stopped.

    Raises:
        InvalidInputError: If a setting is invalid, the folder already holds a session, or a
            plan entry is not a Pose.
        Exception: Whatever the robot or camera raise besides the skip errors (a lost
            connection, KeyboardInterrupt): the folder keeps everything taken so far.
    """
    check_settings(
        n_poses=n_poses,
        max_attempts=max_attempts,
        settle_s=sleep_seconds,
        camera_retries=camera_retries,
        retry_sleep_s=retry_sleep_seconds,
    )
    if not isinstance(target, Target):
        msg = f"session: expected target a Target, got {type(target).__name__}"
        raise InvalidInputError(msg)
    root = Path(folder)
    _fresh_folder(root)
    intrinsics = camera.intrinsics()
    if intrinsics is not None and not isinstance(intrinsics, CameraModel):
        msg = (
            f"camera.intrinsics(): expected a CameraModel or None, got {type(intrinsics).__name__}"
        )
        raise InvalidInputError(msg)
    root.mkdir(parents=True, exist_ok=True)
    state = SessionState(
        folder=root,
        setup=Setup.parse(setup),
        target=target,
        camera=intrinsics,
        n_poses=int(n_poses),
        max_attempts=int(max_attempts),
        settle_s=float(sleep_seconds),
        camera_retries=int(camera_retries),
        retry_sleep_s=float(retry_sleep_seconds),
        status=SessionStatus.IN_PROGRESS,
        meta=dict(meta or {}),
    )
    write_state(state)
    logger.info("session %s: %d poses wanted, %d attempts at most", root, n_poses, max_attempts)
    loop = _Session(state, robot, camera, frames=(), progress=progress, sleep=sleep)
    return loop.run(iter(plan), 0)


def _reconciled(state: SessionState) -> tuple[SessionState, tuple[Frame, ...]]:
    """Match `session.json` with `dataset.json`; add kept frames the session file missed."""
    folder = state.folder
    frames: tuple[Frame, ...] = ()
    if (folder / DATASET_FILE).is_file():
        dataset = load_dataset(folder)
        if dataset.setup is not state.setup:
            msg = (
                f"{folder / DATASET_FILE}: setup: expected {state.setup.value} as in "
                f"{SESSION_FILE}, got {dataset.setup.value}"
            )
            raise InvalidInputError(msg)
        frames = dataset.frames
    attempts = list(state.attempts)
    kept = [a for a in attempts if a.kept]
    if len(kept) > len(frames):
        msg = (
            f"session folder {folder}: {SESSION_FILE} records {len(kept)} kept frames but "
            f"{DATASET_FILE} holds {len(frames)}; the folder was edited by hand"
        )
        raise InvalidInputError(msg)
    for index, (attempt, frame) in enumerate(zip(kept, frames, strict=False)):
        if attempt.frame_index != index or frame_plan_index(frame, index) != attempt.plan_index:
            msg = (
                f"session folder {folder}: frame {index} of {DATASET_FILE} does not match the "
                f"kept attempt of plan entry {attempt.plan_index} in {SESSION_FILE}"
            )
            raise InvalidInputError(msg)
    for index in range(len(kept), len(frames)):
        # Written to dataset.json, stopped before session.json: recover the attempt.
        plan_index = frame_plan_index(frames[index], index)
        if plan_index != len(attempts):
            msg = (
                f"session folder {folder}: frame {index} comes from plan entry {plan_index}, "
                f"expected {len(attempts)} (the next one {SESSION_FILE} has no outcome for)"
            )
            raise InvalidInputError(msg)
        attempts.append(
            Attempt(
                plan_index=plan_index,
                commanded_base_T_flange=frame_commanded_pose(frames[index], index),
                frame_index=index,
            )
        )
        logger.info("session %s: recovered kept frame %d from %s", folder, index, DATASET_FILE)
    return dataclasses.replace(state, attempts=tuple(attempts)), frames


def _replayed(plan: Iterable[Pose], attempts: tuple[Attempt, ...]) -> Iterator[Pose]:
    """Advance the plan past the recorded attempts, checking that it is the same plan."""
    it = iter(plan)
    for attempt in attempts:
        entry = next(it, None)
        if entry is None:
            msg = (
                f"plan: expected at least the {len(attempts)} entries the session already "
                f"tried, got {attempt.plan_index}"
            )
            raise InvalidInputError(msg)
        recorded = attempt.commanded_base_T_flange
        if not isinstance(entry, Pose) or not entry.is_close(
            recorded, rot_tol_rad=PLAN_MATCH_ROT_TOL_RAD, trans_tol_m=PLAN_MATCH_TRANS_TOL_M
        ):
            got = (
                f"{entry.translation_distance_to(recorded):.3g} m / "
                f"{entry.rotation_angle_to(recorded):.3g} rad away"
                if isinstance(entry, Pose)
                else type(entry).__name__
            )
            msg = (
                f"plan entry {attempt.plan_index}: expected the pose the session commanded "
                f"before (resume with the same plan), got one {got}"
            )
            raise InvalidInputError(msg)
    return it


def load_session(folder: Path | str) -> SessionState:
    """Read a session folder's state (settings, attempts, caller meta) without moving anything.

    Kept frames that reached `dataset.json` but not `session.json` are included.

    Raises:
        InvalidInputError: If the folder holds no valid session or its files disagree.
    """
    state, _ = _reconciled(read_state(folder))
    return state


def resume_session(
    folder: Path | str,
    robot: Robot,
    camera: Camera,
    plan: Iterable[Pose],
    *,
    n_poses: int | None = None,
    max_attempts: int | None = None,
    sleep_seconds: float | None = None,
    camera_retries: int | None = None,
    retry_sleep_seconds: float | None = None,
    progress: SessionCallback | None = None,
    sleep: Callable[[float], None] = time.sleep,
) -> SessionResult:
    """Continue an interrupted (or finished) session with the next untried plan entry.

    Setup, target and intrinsics come from the folder; settings left None keep their stored
    values (raise `n_poses` or `max_attempts` to extend a finished session). The entries
    already tried are taken from `plan` and compared with the recorded commanded poses.

    Args:
        folder: The session folder.
        robot: The arm.
        camera: The camera.
        plan: The same plan the session started with.
        n_poses: Frames to keep in total (None: as stored).
        max_attempts: Plan entries to try in total (None: as stored).
        sleep_seconds: Settling wait, seconds (None: as stored).
        camera_retries: Capture retries (None: as stored).
        retry_sleep_seconds: Wait between capture retries, seconds (None: as stored).
        progress: Called once at the start and after every attempt.
        sleep: The sleep function (injected for tests).

    Returns:
        The result over the whole session (frames and attempts of every run).

    Raises:
        InvalidInputError: If the folder holds no valid session, its files disagree, or the
            plan differs from the recorded one.
    """
    state, frames = _reconciled(read_state(folder))

    def pick(value: Any, stored: Any) -> Any:
        return stored if value is None else value

    state = dataclasses.replace(
        state,
        n_poses=pick(n_poses, state.n_poses),
        max_attempts=pick(max_attempts, state.max_attempts),
        settle_s=float(pick(sleep_seconds, state.settle_s)),
        camera_retries=pick(camera_retries, state.camera_retries),
        retry_sleep_s=float(pick(retry_sleep_seconds, state.retry_sleep_s)),
        status=SessionStatus.IN_PROGRESS,
    )
    check_settings(
        n_poses=state.n_poses,
        max_attempts=state.max_attempts,
        settle_s=state.settle_s,
        camera_retries=state.camera_retries,
        retry_sleep_s=state.retry_sleep_s,
    )
    remaining = _replayed(plan, state.attempts)
    write_state(state)
    logger.info(
        "session %s: resuming at plan entry %d with %d frames kept",
        state.folder,
        state.next_plan_index,
        len(frames),
    )
    loop = _Session(state, robot, camera, frames=frames, progress=progress, sleep=sleep)
    return loop.run(remaining, state.next_plan_index)


__all__ = [
    "PLAN_MATCH_ROT_TOL_RAD",
    "PLAN_MATCH_TRANS_TOL_M",
    "SessionCallback",
    "SessionProgress",
    "SessionResult",
    "load_session",
    "resume_session",
    "run_session",
]
