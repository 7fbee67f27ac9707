"""One `run_calibration`: capture a session folder with the capture engine, solve it, reply.

Runs in a worker thread (the service awaits it with `asyncio.to_thread`); robot and camera
calls go to the event loop through a `Bridge`. The capture is `handeye.session`'s engine:
with a handeye pose tracker it observes the tracker's images (the folder is then a complete
data set with images, re-solvable offline with `handeye solve FOLDER`); with another pose
tracker (e.g. AprilTags) each kept frame stores the tracked body's pose (`camera_T_target`).
Every frame records the arm's end-effector pose and its joint positions. The folder is a
session folder like the CLI's: `handeye calibrate --resume FOLDER` continues it from a
workstation, and `{"run_calibration": {"resume": FOLDER}}` continues it on the machine.

The reply is built by `handeye.viam.module.reply` (the reference module's keys and units plus
what `handeye solve` gives, with no nulls).
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from handeye.calibration import MIN_FRAMES, Calibration, calibrate_dataset
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.errors import HandEyeError, SolverError
from handeye.files import atomic_write_text
from handeye.session import (
    SessionProgress,
    SessionResult,
    resume_capture,
    start_capture,
    tried_poses,
)
from handeye.session.stopping import SigmaStopRule
from handeye.viam.cell import ViamCell
from handeye.viam.devices import Bridge, TrackerTarget, ViamRobot, tracker_observer
from handeye.viam.module.hand_eye_config import HandEyeConfig, PoseSelection
from handeye.viam.module.reply import run_reply

DATA_ENV = "VIAM_MODULE_DATA"
"""viam-server's per-module data directory (sessions are written below it)."""

RESULT_FILE = "calibration.json"
"""The `run_calibration` reply, written into the session folder."""


class CalibrationCancelledError(HandEyeError):
    """The service was closed or reconfigured while a calibration was running."""


def data_directory() -> Path:
    """`$VIAM_MODULE_DATA/sessions`, else `<tmp>/handeye-viam/sessions`."""
    root = os.environ.get(DATA_ENV)
    base = Path(root) if root else Path(tempfile.gettempdir()) / "handeye-viam"
    return base / "sessions"


def new_session_folder(service_name: str) -> Path:
    """A fresh folder for one run: `<data>/sessions/<service>-<UTC time>-<id>`."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in service_name) or "hand-eye"
    folder = data_directory() / f"{safe}-{stamp}-{uuid.uuid4().hex[:6]}"
    folder.mkdir(parents=True, exist_ok=False)
    return folder


# ---- progress -------------------------------------------------------------------------------


@dataclass(slots=True)
class RunStatus:
    """Progress of the current (or last) run, shared between the worker and `get_status`."""

    state: str = "idle"
    phase: str = ""
    kept: int = 0
    n_poses: int = 0
    attempts: int = 0
    max_attempts: int = 0
    session_dir: str | None = None
    error: str | None = None
    started_s: float | None = None
    finished_s: float | None = None
    last_skip: dict[str, Any] | None = None
    goal: str | None = None
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def update(self, **values: Any) -> None:
        """Set fields atomically."""
        with self.lock:
            for key, value in values.items():
                setattr(self, key, value)

    def snapshot(self) -> dict[str, Any]:
        """A JSON-able copy."""
        with self.lock:
            out = {
                f.name: getattr(self, f.name)
                for f in dataclasses.fields(self)
                if f.name not in ("lock", "started_s", "finished_s")
                and getattr(self, f.name) is not None
            }
            if self.started_s is not None:
                end = self.finished_s if self.finished_s is not None else time.monotonic()
                out["elapsed_seconds"] = end - self.started_s
        return out


# ---- one run ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class CaptureRun:
    """The thread-side work of one run (capture, solve, reply).

    Attributes:
        config: The (seeded) configuration the session is captured with.
        bridge: Runs the async client calls.
        robot: The arm.
        tracker: The pose tracker resource.
        described: What a handeye tracker reported (`get_target`), None for another tracker.
        folder: The session folder (new and empty, or the session to continue).
        status: Shared progress.
        logger: The service's logger.
        cancel: Set when the service closes.
        resume: Continue the session in `folder` instead of starting one.
        sleep: Sleep function (settling, camera retries).
        stop_rule: The `stop_when` rule (made from `config` when not given; None: none).
    """

    config: HandEyeConfig
    bridge: Bridge
    robot: ViamRobot
    tracker: Any
    described: TrackerTarget | None
    folder: Path
    status: RunStatus
    logger: Any
    cancel: threading.Event
    resume: bool = False
    sleep: Callable[[float], None] = time.sleep
    stop_rule: SigmaStopRule | None = None

    def __post_init__(self) -> None:
        if self.stop_rule is None:
            object.__setattr__(self, "stop_rule", self.config.stop_rule())

    def _check_cancel(self) -> None:
        if self.cancel.is_set():
            msg = f"calibration cancelled (service closed or reconfigured); kept frames are in {self.folder}"
            raise CalibrationCancelledError(msg)

    def _progress(self, progress: SessionProgress) -> None:
        attempt = progress.attempt
        values: dict[str, Any] = {
            "kept": progress.kept,
            "n_poses": progress.total,
            "attempts": progress.attempts,
            "max_attempts": progress.max_attempts or 0,
        }
        if attempt is not None and attempt.reason is not None:
            values["last_skip"] = {
                "position": attempt.plan_index + 1,
                "reason": attempt.reason.value,
                "detail": attempt.detail,
            }
            self.logger.info(
                "position %d skipped (%s): %s",
                attempt.plan_index + 1,
                attempt.reason.value,
                attempt.detail,
            )
        elif attempt is not None:
            self.logger.info(
                "position %d captured (%d/%d frames)",
                attempt.plan_index + 1,
                progress.kept,
                progress.total,
            )
        if progress.goal is not None:
            values["goal"] = progress.goal.summary
            self.logger.info("stop_when: %s", progress.goal.summary)
        self.status.update(**values)
        self._check_cancel()

    def capture(self) -> SessionResult:
        """Walk the plan, keeping a frame wherever the target is seen.

        The progress callback checks for a cancel before the first entry and after each.
        """
        config = self.config
        observer = tracker_observer(self.bridge, self.tracker, self.described, config.body_names)
        kind = "images" if self.described is not None else "poses only"
        cell = ViamCell(
            config=config,
            robot=self.robot,
            observer=observer,
            source=f"pose tracker {config.pose_tracker} ({kind})",
            attributes=config.attributes,
            address=None,
            source_meta={"pose_tracker": config.pose_tracker},
        )
        self.status.update(
            phase="capturing", n_poses=config.n_poses, max_attempts=config.max_attempts
        )
        rule = self.stop_rule
        plan = None
        if cell.adaptive and rule is not None:
            tried = tried_poses(self.folder) if self.resume else ()
            folder = self.folder
            plan = cell.adaptive_plan(
                rule.goal,
                lambda: rule.latest_for(folder),
                max_poses=config.max_attempts,
                tried=tried,
            )
        if self.resume:
            return resume_capture(
                cell,
                self.folder,
                progress=self._progress,
                sleep=self.sleep,
                stop_rule=rule,
                plan=plan,
            )
        return start_capture(
            cell,
            self.folder,
            n_poses=config.n_poses,
            max_attempts=config.max_attempts,
            progress=self._progress,
            sleep=self.sleep,
            stop_rule=rule,
            plan=plan,
        )

    # ---- solve ------------------------------------------------------------------------------

    def solve(self, capture: SessionResult) -> Calibration:
        """Solve the session folder with the configured solver.

        Raises:
            SolverError: With fewer than 3 kept frames (the reference module's message).
        """
        config = self.config
        n_kept = len(capture.frames)
        if n_kept < MIN_FRAMES:
            reasons = "; ".join(
                f"position {a.plan_index + 1}: {a.reason.value}"
                for a in capture.skipped[-5:]
                if a.reason is not None
            )
            if config.pose_selection is PoseSelection.AUTO:
                msg = (
                    f"auto sampling collected only {n_kept} reachable poses (need >= 3). "
                    "Widen workspace_bounds or check look_at_point."
                )
            else:
                msg = (
                    f"not enough valid measurements collected. Got {n_kept}, need at "
                    "least 3. Make sure the pose tracker can see exactly one target in each "
                    "calibration position."
                )
            raise SolverError(msg + (f" ({reasons})" if reasons else ""))
        self.status.update(phase="solving")
        solved = (
            None
            if self.stop_rule is None
            else self.stop_rule.calibration_for(capture.folder, n_kept)
        )
        if solved is not None:
            return solved
        self.logger.info(
            "solving %d frames of %s with %s (%s)",
            n_kept,
            capture.folder,
            config.solver.value,
            config.method_name,
        )
        return calibrate_dataset(load_dataset(capture.folder), config.calibration_options)

    def reply(self, capture: SessionResult, cal: Calibration) -> dict[str, Any]:
        """The `run_calibration` reply (`handeye.viam.module.reply`), also written to the folder."""
        config = self.config
        eye_in_hand = config.calibration_type is Setup.EYE_IN_HAND
        sampling = config.pose_sampling
        out = run_reply(
            cal=cal,
            capture=capture,
            parent=config.arm_name if eye_in_hand else f"{config.arm_name}_origin",
            solver=config.solver.value,
            method=config.method_name,
            calibration_type=config.calibration_type.value,
            stop_rule=self.stop_rule,
            auto_sampling=None
            if config.pose_selection is not PoseSelection.AUTO or sampling is None
            else {"requested_n_poses": sampling.n_poses, "captured_n_poses": len(capture.frames)},
        )
        atomic_write_text(capture.folder / RESULT_FILE, json.dumps(out, indent=2) + "\n")
        return out

    def run(self) -> dict[str, Any]:
        """Capture, solve, reply."""
        capture = self.capture()
        cal = self.solve(capture)
        out = self.reply(capture, cal)
        self.logger.info(
            "calibration done: %s (session %s)", out["verdict"]["text"], capture.folder
        )
        return out


__all__ = [
    "DATA_ENV",
    "RESULT_FILE",
    "CalibrationCancelledError",
    "CaptureRun",
    "RunStatus",
    "data_directory",
    "new_session_folder",
]
