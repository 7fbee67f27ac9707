"""The capture engine: move, settle, read the robot, observe, keep or skip; resumable.

`run_session` walks a plan (`handeye.session.plan`): for each entry it moves the robot,
waits `settings.settle_s`, reads what the robot reports (flange pose and, where it gives
them, joint positions), observes (`handeye.session.observers`: an image checked for the
target, or a tracked target pose; failed captures are retried) and either keeps the frame,
written to the session folder at once (`handeye.session.store`), or records why the entry
was skipped. It stops after `n_poses` kept frames, `max_attempts` plan entries, or at the
end of the plan, or earlier when its stopping rule (`handeye.session.goal.StopRule`, asked
after every kept frame) says the frames kept so far are enough. The folder is a valid data
set from the first kept frame on; an interrupted session continues with `resume_session` at
the first plan entry without a recorded outcome.

Resuming needs the plan again. By default it is the same plan from its start: the entries
already tried are taken from it and compared with the recorded ones. A plan made as it goes
(an operator's key presses) passes `replay=False` and gives only the entries still to try.

Every front end captures here: the simulator (`handeye calibrate --sim`, `handeye demo`),
`handeye calibrate --viam`, the Viam hand-eye service's `run_calibration` and the ROS capture
node.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import KW_ONLY, dataclass
from pathlib import Path
from typing import Any

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.data import DATASET_FILE, Frame
from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.kinematics import RobotDescription
from handeye.session.devices import (
    CaptureError,
    MotionPlanningError,
    PoseUnreachableError,
    Robot,
    RobotStateError,
    SkipReason,
)
from handeye.session.goal import GoalCheck, StopRule
from handeye.session.observers import Observation, Observer
from handeye.session.plan import (
    PlanEntry,
    check_replayed,
    checked_entry,
    move_to,
)
from handeye.session.state import (
    Attempt,
    CaptureSettings,
    SessionState,
    SessionStatus,
    check_limits,
)
from handeye.session.store import SessionStore

logger = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class SessionProgress:
    """What a progress callback receives after each attempt (and once at the start).

    Attributes:
        kept: Frames kept so far (`done`).
        n_poses: Frames wanted (`total`; None: until the plan ends).
        attempts: Plan entries tried so far.
        max_attempts: Cap on plan entries (None: no cap).
        attempt: The attempt just finished; None for the report at the start.
        goal: The stopping rule's answer when it was asked after this attempt, else None.
    """

    kept: int
    n_poses: int | None
    attempts: int
    max_attempts: int | None
    attempt: Attempt | None = None
    goal: GoalCheck | None = None

    @property
    def done(self) -> int:
        """Frames kept so far."""
        return self.kept

    @property
    def total(self) -> int:
        """Frames wanted (0 when the session runs until its plan ends)."""
        return 0 if self.n_poses is None else self.n_poses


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
        n_poses: Frames wanted (None: until the plan ended).
        max_attempts: Cap on plan entries (None: no cap).
        goal_check: The stopping rule's last answer (None: no rule, or not asked yet).
    """

    folder: Path
    setup: Setup
    frames: tuple[Frame, ...]
    attempts: tuple[Attempt, ...]
    status: SessionStatus
    n_poses: int | None
    max_attempts: int | None
    goal_check: GoalCheck | None = None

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


class _Skip(Exception):  # noqa: N818 - control flow inside one attempt, never escapes
    def __init__(self, reason: SkipReason, detail: str, failures: int = 0) -> None:
        super().__init__(detail)
        self.reason = reason
        self.detail = detail
        self.failures = failures


@dataclass(frozen=True, slots=True)
class _Engine:
    """One run of the loop over a store (private; results are frozen values)."""

    store: SessionStore
    robot: Robot
    observer: Observer
    _: KW_ONLY
    progress: SessionCallback | None
    sleep: Callable[[float], None]
    stop_rule: StopRule | None = None

    def _report(self, attempt: Attempt | None, goal: GoalCheck | None = None) -> None:
        if self.progress is not None:
            state = self.store.state
            self.progress(
                SessionProgress(
                    kept=len(self.store.frames),
                    n_poses=state.n_poses,
                    attempts=len(state.attempts),
                    max_attempts=state.max_attempts,
                    attempt=attempt,
                    goal=goal,
                )
            )

    def _ask_rule(self) -> GoalCheck | None:
        """Ask the stopping rule about the frames kept so far (None: no rule, too few)."""
        rule = self.stop_rule
        if rule is None or len(self.store.frames) < rule.min_frames:
            return None
        check = rule.check(self.store.state.folder)
        logger.info("stopping rule after %d frames: %s", check.n_frames, check.summary)
        self.store.update(goal_check=check)
        return check

    def _start_rule(self) -> GoalCheck | None:
        """Record the rule; judge the frames a resumed session already has (once)."""
        rule = self.stop_rule
        if rule is None:
            return None
        state = self.store.state
        settings = rule.as_dict()
        check = state.goal_check
        fresh = (
            check is not None
            and state.stop_when == settings
            and check.n_frames == len(self.store.frames)
        )
        if state.stop_when != settings:  # another goal or options: the old answer is not theirs
            self.store.update(stop_when=settings, goal_check=None)
        return check if fresh else self._ask_rule()

    def _move(self, entry: PlanEntry) -> None:
        try:
            move_to(self.robot, entry)
        except PoseUnreachableError as err:
            raise _Skip(SkipReason.UNREACHABLE, str(err)) from None
        except MotionPlanningError as err:
            raise _Skip(SkipReason.PLANNING_FAILED, str(err)) from None

    def _robot_state(self) -> tuple[Pose, tuple[float, ...] | None]:
        try:
            pose = self.robot.flange_pose()
            joints = self.robot.joint_positions()
        except RobotStateError as err:
            raise _Skip(SkipReason.ROBOT_STATE_UNAVAILABLE, str(err)) from None
        return pose, None if joints is None else tuple(float(v) for v in joints)

    def _observe(self) -> tuple[Observation, int]:
        settings = self.store.state.settings
        failures = 0
        while True:
            try:
                return self.observer.observe(), failures
            except CaptureError as err:
                failures += 1
                tries = settings.camera_retries + 1
                logger.info("capture failed (%d of %d tries): %s", failures, tries, err)
                if failures > settings.camera_retries:
                    detail = f"{failures} captures failed; last: {err}"
                    raise _Skip(SkipReason.CAMERA_ERROR, detail, failures) from None
                if settings.retry_sleep_s > 0:
                    self.sleep(settings.retry_sleep_s)
            except TargetNotFoundError as err:
                raise _Skip(SkipReason.TARGET_NOT_VISIBLE, str(err), failures) from None

    def _camera(self) -> CameraModel | None:
        return self.observer.intrinsics() if self.store.dataset is None else None

    def attempt(self, plan_index: int, entry: PlanEntry) -> Attempt:
        """Try one plan entry; the outcome is on disk when this returns."""
        try:
            self._move(entry)
            if self.store.state.settings.settle_s > 0:
                self.sleep(self.store.state.settings.settle_s)
            base_T_flange, joints = self._robot_state()
            observation, failures = self._observe()
        except _Skip as skip:
            return self.store.skip(plan_index, entry, skip.reason, skip.detail, skip.failures)
        return self.store.keep(
            plan_index,
            entry,
            base_T_flange=base_T_flange,
            joints_rad=joints,
            observation=observation,
            camera=self._camera(),
            failures=failures,
        )

    def _stop(self) -> SessionStatus | None:
        state = self.store.state
        check = state.goal_check
        if (
            self.stop_rule is not None
            and check is not None
            and check.reached
            and check.n_frames == len(self.store.frames)
        ):
            return SessionStatus.GOAL_REACHED
        if state.n_poses is not None and len(self.store.frames) >= state.n_poses:
            return SessionStatus.COMPLETE
        if state.max_attempts is not None and len(state.attempts) >= state.max_attempts:
            return SessionStatus.ATTEMPTS_EXHAUSTED
        return None

    def run(self, plan: Iterator[Any]) -> SessionResult:
        """Walk the plan from the store's next plan index until a limit or its end."""
        self._report(None, self._start_rule())
        while (status := self._stop()) is None:
            entry = next(plan, None)
            if entry is None:
                status = SessionStatus.PLAN_EXHAUSTED
                break
            plan_index = self.store.state.next_plan_index
            attempt = self.attempt(plan_index, checked_entry(entry, plan_index))
            self._report(attempt, self._ask_rule() if attempt.kept else None)
        return self.finish(status)

    def finish(self, status: SessionStatus) -> SessionResult:
        """Record why the session stopped and return its result."""
        self.store.update(status=status)
        state = self.store.state
        logger.info(
            "session %s: %d frames kept after %d attempts (%s)",
            state.folder,
            len(self.store.frames),
            len(state.attempts),
            status.value,
        )
        return SessionResult(
            folder=state.folder,
            setup=state.setup,
            frames=self.store.frames,
            attempts=state.attempts,
            status=status,
            n_poses=state.n_poses,
            max_attempts=state.max_attempts,
            goal_check=state.goal_check if self.stop_rule is not None else None,
        )


# ---- entry points -------------------------------------------------------------------------------


def run_session(
    robot: Robot,
    observer: Observer,
    plan: Iterable[PlanEntry],
    *,
    setup: Setup | str,
    folder: Path | str,
    n_poses: int | None,
    max_attempts: int | None,
    settings: CaptureSettings | None = None,
    robot_description: RobotDescription | None = None,
    progress: SessionCallback | None = None,
    sleep: Callable[[float], None] = time.sleep,
    meta: Mapping[str, Any] | None = None,
    dataset_meta: Mapping[str, Any] | None = None,
    stop_rule: StopRule | None = None,
) -> SessionResult:
    """Capture a data set by walking a plan, persisting every kept frame as it is taken.

    Args:
        robot: The arm (see `Robot`); every frame records the pose and joints it reports.
        observer: Images checked for the target, or a pose tracker (see `Observer`); its
            target and intrinsics are stored in the data set.
        plan: Entries in the order to try them (`Pose`, `JointTarget` or `STAY`).
        setup: Eye-in-hand or eye-to-hand.
        folder: Session folder (created; must not already hold a session or a data set).
        n_poses: Frames to keep (None: until the plan ends).
        max_attempts: Plan entries to try at most, kept or skipped (None: no limit).
        settings: Settling and camera retries (default `CaptureSettings()`).
        robot_description: The arm's kinematics, stored as the data set's `robot`.
        progress: Called once at the start and after every attempt.
        sleep: The sleep function (injected for tests).
        meta: Free-form JSON-able block stored in `session.json` (e.g. how to re-create the
            backend for `resume_session`).
        dataset_meta: Merged into the data set's `meta`.
        stop_rule: Asked after every kept frame; the session stops (`goal-reached`) when it
            says the frames kept so far are enough (`n_poses` then caps the frames).

    Returns:
        The kept frames, every attempt with its outcome, and why the session stopped.

    Raises:
        InvalidInputError: If a setting is invalid, the folder already holds a session, or a
            plan entry is not one.
        Exception: Whatever the robot or observer raise besides the skip errors (a lost
            connection, KeyboardInterrupt): the folder keeps everything taken so far.
    """
    check_limits(n_poses=n_poses, max_attempts=max_attempts)
    if not isinstance(observer, Observer):
        msg = f"session: expected an Observer, got {type(observer).__name__}"
        raise InvalidInputError(msg)
    state = SessionState(
        folder=Path(folder),
        setup=Setup.parse(setup),
        target=observer.target,
        camera=None,
        robot=robot_description,
        n_poses=n_poses,
        max_attempts=max_attempts,
        settings=settings if settings is not None else CaptureSettings(),
        status=SessionStatus.IN_PROGRESS,
        meta=dict(meta or {}),
        dataset_meta=dict(dataset_meta or {}),
    )
    store = SessionStore.create(state)
    logger.info("session %s: %s poses wanted, %s attempts at most", folder, n_poses, max_attempts)
    engine = _Engine(store, robot, observer, progress=progress, sleep=sleep, stop_rule=stop_rule)
    return engine.run(iter(plan))


def _replayed(plan: Iterable[Any], attempts: tuple[Attempt, ...]) -> Iterator[Any]:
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
        check_replayed(checked_entry(entry, attempt.plan_index), attempt.entry, attempt.plan_index)
    return it


def _check_observer(state: SessionState, observer: Observer) -> None:
    stored = None if state.target is None else state.target.as_dict()
    given = None if observer.target is None else observer.target.as_dict()
    if stored != given:
        msg = (
            f"session {state.folder}: target: expected the session's "
            f"{'tracked poses' if state.target is None else state.target.describe()}, got "
            f"{'tracked poses' if observer.target is None else observer.target.describe()}"
        )
        raise InvalidInputError(msg)


def tried_poses(folder: Path | str) -> tuple[Pose, ...]:
    """The commanded poses a session already tried, kept or skipped.

    A plan made as it goes leaves them out when the session resumes.
    """
    return tuple(a.entry for a in load_session(folder).attempts if isinstance(a.entry, Pose))


def load_session(folder: Path | str) -> SessionState:
    """Read a session folder's state (settings, attempts, caller meta) without moving anything.

    Kept frames that reached `dataset.json` but not `session.json` are included.

    Raises:
        InvalidInputError: If the folder holds no valid session or its files disagree.
    """
    return SessionStore.open(folder).state


def resume_session(
    folder: Path | str,
    robot: Robot,
    observer: Observer,
    plan: Iterable[PlanEntry],
    *,
    replay: bool = True,
    n_poses: int | None = None,
    max_attempts: int | None = None,
    settings: CaptureSettings | None = None,
    progress: SessionCallback | None = None,
    sleep: Callable[[float], None] = time.sleep,
    stop_rule: StopRule | None = None,
) -> SessionResult:
    """Continue an interrupted (or finished) session with the next untried plan entry.

    Setup, target, intrinsics and robot come from the folder; settings left None keep their
    stored values (raise `n_poses` or `max_attempts` to extend a finished session).

    Args:
        folder: The session folder.
        robot: The arm.
        observer: The observer (its target must be the session's).
        plan: The plan the session started with (`replay`), or only the entries still to try.
        replay: Take the entries already tried from `plan` and compare them with the recorded
            ones (False for plans made as they go, such as an operator's key presses).
        n_poses: Frames to keep in total (None: as stored).
        max_attempts: Plan entries to try in total (None: as stored).
        settings: Settling and camera retries (None: as stored).
        progress: Called once at the start and after every attempt.
        sleep: The sleep function (injected for tests).
        stop_rule: Asked after every kept frame, and once at the start when the session's
            last answer is about other frames or another rule (None: no stopping rule; a
            rule stored in the session is not applied, since only the front end can make it).

    Returns:
        The result over the whole session (frames and attempts of every run).

    Raises:
        InvalidInputError: If the folder holds no valid session, its files disagree, the
            observer's target differs, or the replayed plan differs from the recorded one.
    """
    store = SessionStore.open(folder)
    state = store.state
    _check_observer(state, observer)
    n_poses = state.n_poses if n_poses is None else n_poses
    max_attempts = state.max_attempts if max_attempts is None else max_attempts
    check_limits(n_poses=n_poses, max_attempts=max_attempts)
    remaining = _replayed(plan, state.attempts) if replay else iter(plan)
    store.update(
        n_poses=n_poses,
        max_attempts=max_attempts,
        settings=state.settings if settings is None else settings,
        status=SessionStatus.IN_PROGRESS,
    )
    logger.info(
        "session %s: resuming at plan entry %d with %d frames kept",
        state.folder,
        state.next_plan_index,
        len(store.frames),
    )
    engine = _Engine(store, robot, observer, progress=progress, sleep=sleep, stop_rule=stop_rule)
    return engine.run(remaining)


__all__ = [
    "SessionCallback",
    "SessionProgress",
    "SessionResult",
    "load_session",
    "resume_session",
    "run_session",
    "tried_poses",
]
