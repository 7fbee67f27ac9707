"""One `run_calibration`: capture a session folder, solve it, build the reply.

Runs in a worker thread (the service awaits it with `asyncio.to_thread`); robot and camera
calls go to the event loop through a `Bridge`. With a handeye pose tracker the capture is
`handeye.session.run_session` on the tracker's images (the folder is then a complete data
set with images, re-solvable offline with `handeye solve FOLDER`); with another pose tracker
(e.g. AprilTags) each kept pose stores the tracked body's pose (`camera_T_target` frames).

Conventions:
    The reply keeps the reference module's keys and units: `frame` in millimetres and an
    orientation vector in degrees, residuals in mm / degrees with 1-based `pose_index` over
    the frames used, `std` (solvers with a covariance: hybrid, reprojection, bundle) 1-sigma
    per axis of the mount's parent frame in mm / degrees.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from handeye.calibration import MIN_FRAMES, Calibration, calibrate_dataset
from handeye.dataset import Dataset, Frame, append_frame, load_dataset, save_dataset
from handeye.errors import HandEyeError, InvalidInputError, SolverError, TargetNotFoundError
from handeye.files import atomic_write_text, jsonable
from handeye.geometry import Pose
from handeye.io.export import viam_frame
from handeye.io.quality_json import residuals_to_dict
from handeye.io.results import calibration_document
from handeye.planning import sample_look_at_pose
from handeye.session import (
    MotionPlanningError,
    PoseUnreachableError,
    SessionProgress,
    SkipReason,
    run_session,
)
from handeye.setup import Setup
from handeye.solvers.bundle import BundleResult
from handeye.viam._devices import (
    Bridge,
    JointTarget,
    TrackerCamera,
    TrackerTarget,
    ViamRobot,
    is_connection_error,
    one_line,
    with_retries,
)
from handeye.viam.config import HandEyeConfig, PoseSelection
from handeye.viam.convert import pose_from_viam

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


# ---- the plan -------------------------------------------------------------------------------


def plan_for(config: HandEyeConfig) -> tuple[Iterable[Pose], int, int]:
    """(plan, frames wanted, attempts allowed) for the configured pose selection."""
    if config.pose_selection is PoseSelection.AUTO:
        sampling = config.pose_sampling
        if sampling is None:  # pragma: no cover - validation requires it
            msg = "pose_selection='auto' but 'pose_sampling' is not configured."
            raise InvalidInputError(msg)

        def sampled() -> Iterator[Pose]:
            rng = sampling.rng()
            for _ in range(sampling.max_attempts):
                try:
                    yield sample_look_at_pose(
                        sampling.bounds,
                        sampling.look_at_point_m,
                        rng=rng,
                        roll_range_rad=sampling.roll_range_rad,
                        roll_reference=sampling.roll_reference,
                    )
                except InvalidInputError:
                    continue

        return sampled(), sampling.n_poses, sampling.max_attempts
    entries: list[Pose] = (
        list(config.poses)
        if config.poses
        else [JointTarget.of(joints) for joints in config.joint_positions]
    )
    return entries, len(entries), len(entries)


# ---- capture ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class Skip:
    """A plan entry that produced no frame (1-based `position`, as the module's logs)."""

    position: int
    reason: str
    detail: str


@dataclass(frozen=True, slots=True, kw_only=True)
class Capture:
    """What the capture produced."""

    folder: Path
    n_kept: int
    skipped: tuple[Skip, ...]


def _tracked_body_pose(poses: Any, body_names: Sequence[str]) -> Pose:
    if not poses:
        msg = "could not find any tracked bodies in camera frame"
        if body_names:
            msg += f" (looking for: {list(body_names)})"
        raise TargetNotFoundError(msg + ". Check to make sure a calibration target is in view.")
    if len(poses) > 1:
        msg = (
            f"more than 1 body detected was returned from the pose tracker: {sorted(poses)}. "
            "Ensure only one calibration target is visible or set the 'body_name' config "
            "attribute to one of the aforementioned body names to filter for a specific "
            "tracked body."
        )
        raise TargetNotFoundError(msg)
    framed = next(iter(poses.values()))
    return pose_from_viam(framed.pose, where="pose tracker body")


class CaptureRun:
    """The thread-side work of one run (capture, solve, reply)."""

    def __init__(
        self,
        *,
        config: HandEyeConfig,
        bridge: Bridge,
        robot: ViamRobot,
        tracker: Any,
        described: TrackerTarget | None,
        folder: Path,
        status: RunStatus,
        logger: Any,
        cancel: threading.Event,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.config = config
        self.bridge = bridge
        self.robot = robot
        self.tracker = tracker
        self.described = described
        self.folder = folder
        self.status = status
        self.logger = logger
        self.cancel = cancel
        self.sleep = sleep

    def _check_cancel(self) -> None:
        if self.cancel.is_set():
            msg = f"calibration cancelled (service closed or reconfigured); kept frames are in {self.folder}"
            raise CalibrationCancelledError(msg)

    def _progress(self, progress: SessionProgress) -> None:
        attempt = progress.attempt
        values: dict[str, Any] = {
            "kept": progress.kept,
            "n_poses": progress.n_poses,
            "attempts": progress.attempts,
            "max_attempts": progress.max_attempts,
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
                progress.n_poses,
            )
        self.status.update(**values)
        self._check_cancel()

    def _guarded(self, plan: Iterable[Pose]) -> Iterator[Pose]:
        for entry in plan:
            self._check_cancel()
            yield entry

    def capture(self) -> Capture:
        """Walk the plan, keeping a frame wherever the target is seen."""
        plan, n_poses, max_attempts = plan_for(self.config)
        self.status.update(phase="capturing", n_poses=n_poses, max_attempts=max_attempts)
        if self.described is not None:
            camera = TrackerCamera(self.bridge, self.tracker, self.described.camera)
            result = run_session(
                self.robot,
                camera,
                self._guarded(plan),
                target=self.described.target,
                setup=self.config.calibration_type,
                folder=self.folder,
                n_poses=n_poses,
                max_attempts=max_attempts,
                sleep_seconds=self.config.sleep_seconds,
                camera_retries=self.config.camera_retry_attempts - 1,
                retry_sleep_seconds=self.config.camera_retry_sleep_seconds,
                progress=self._progress,
                sleep=self.sleep,
                meta={"backend": "viam-module", "pose_tracker": self.config.pose_tracker},
            )
            skipped = tuple(
                Skip(position=a.plan_index + 1, reason=a.reason.value, detail=a.detail)
                for a in result.skipped
                if a.reason is not None
            )
            return Capture(folder=self.folder, n_kept=len(result.frames), skipped=skipped)
        return self._capture_poses(self._guarded(plan), n_poses, max_attempts)

    def _capture_poses(self, plan: Iterable[Pose], n_poses: int, max_attempts: int) -> Capture:
        """The loop for pose trackers that report poses only (one tracked body per stop)."""
        config = self.config
        kept: list[Frame] = []
        skipped: list[Skip] = []
        attempts = 0

        def skip(index: int, reason: SkipReason, detail: str) -> None:
            skipped.append(Skip(position=index + 1, reason=reason.value, detail=detail))
            self.status.update(
                last_skip={"position": index + 1, "reason": reason.value, "detail": detail}
            )
            self.logger.info("position %d skipped (%s): %s", index + 1, reason.value, detail)

        async def observe() -> Any:
            return await self.tracker.get_poses(body_names=config.body_names)

        for index, commanded in enumerate(plan):
            if len(kept) >= n_poses or attempts >= max_attempts:
                break
            attempts += 1
            self.status.update(attempts=attempts)
            try:
                self.robot.move_to_pose(commanded)
            except PoseUnreachableError as err:
                skip(index, SkipReason.UNREACHABLE, str(err))
                continue
            except MotionPlanningError as err:
                skip(index, SkipReason.PLANNING_FAILED, str(err))
                continue
            if config.sleep_seconds > 0:
                self.sleep(config.sleep_seconds)
            try:
                poses = self.bridge.run(
                    with_retries(
                        observe,
                        attempts=config.camera_retry_attempts,
                        sleep_s=config.camera_retry_sleep_seconds,
                        what="pose tracker get_poses",
                        logger=self.logger,
                    )
                )
                camera_T_target = _tracked_body_pose(poses, config.body_names)
            except TargetNotFoundError as err:
                skip(index, SkipReason.TARGET_NOT_VISIBLE, str(err))
                continue
            except Exception as err:
                if is_connection_error(err):
                    raise
                skip(index, SkipReason.CAMERA_ERROR, one_line(err))
                continue
            frame = Frame(
                base_T_flange=self.robot.flange_pose(),
                camera_T_target=camera_T_target,
                name=f"{len(kept):03d}",
                meta={
                    "plan_index": index,
                    "commanded_base_T_flange": commanded.as_matrix().tolist(),
                },
            )
            if not kept:
                save_dataset(
                    Dataset(
                        setup=config.calibration_type,
                        target=None,
                        camera=None,
                        frames=(frame,),
                        root=self.folder,
                        meta={"created_by": "handeye.viam", "pose_tracker": config.pose_tracker},
                    ),
                    self.folder,
                )
            else:
                append_frame(self.folder, frame)
            kept.append(frame)
            self.status.update(kept=len(kept))
            self.logger.info("position %d captured (%d/%d frames)", index + 1, len(kept), n_poses)
            self._check_cancel()
        return Capture(folder=self.folder, n_kept=len(kept), skipped=tuple(skipped))

    # ---- solve ------------------------------------------------------------------------------

    def solve(self, capture: Capture) -> Calibration:
        """Solve the session folder with the configured solver.

        Raises:
            SolverError: With fewer than 3 kept frames (the reference module's message).
        """
        config = self.config
        if capture.n_kept < MIN_FRAMES:
            reasons = "; ".join(f"position {s.position}: {s.reason}" for s in capture.skipped[-5:])
            if config.pose_selection is PoseSelection.AUTO:
                msg = (
                    f"auto sampling collected only {capture.n_kept} reachable poses (need >= 3). "
                    "Widen workspace_bounds or check look_at_point."
                )
            else:
                msg = (
                    f"not enough valid measurements collected. Got {capture.n_kept}, need at "
                    "least 3. Make sure the pose tracker can see exactly one target in each "
                    "calibration position."
                )
            raise SolverError(msg + (f" ({reasons})" if reasons else ""))
        self.status.update(phase="solving")
        self.logger.info(
            "solving %d frames of %s with %s (%s)",
            capture.n_kept,
            capture.folder,
            config.solver.value,
            config.method_name,
        )
        return calibrate_dataset(load_dataset(capture.folder), config.calibration_options)

    def reply(self, capture: Capture, cal: Calibration) -> dict[str, Any]:
        """The `run_calibration` reply (also written to the session folder)."""
        config = self.config
        parent = (
            config.arm_name
            if config.calibration_type is Setup.EYE_IN_HAND
            else f"{config.arm_name}_origin"
        )
        doc = calibration_document(cal, dataset=str(capture.folder))
        reply: dict[str, Any] = {
            "frame": viam_frame(cal.mount, parent=parent),
            "residuals": residuals_to_dict(cal.residuals),
            "solver": config.solver.value,
        }
        if "refinement" in doc:
            reply["refinement"] = dict(doc["refinement"])
        if isinstance(cal.refinement, BundleResult):
            reply["refinement"]["robot_model"] = cal.refinement.robot_model.value
            reply["refinement"]["rejected_pose_indices"] = [
                i + 1 for i in cal.refinement.rejected_frames
            ]
        if config.pose_selection is PoseSelection.AUTO and config.pose_sampling is not None:
            reply["auto_sampling"] = {
                "requested_n_poses": config.pose_sampling.n_poses,
                "captured_n_poses": capture.n_kept,
            }
        if "std" in doc:
            reply["std"] = {
                "translation_mm": doc["std"]["translation_mm"],
                "rotation_deg": doc["std"]["rotation_deg"],
            }
        if "noise" in doc:
            reply["noise"] = doc["noise"]
        reply["options"] = doc["options"]
        reply["session_dir"] = str(capture.folder)
        reply["calibration_type"] = config.calibration_type.value
        reply["method"] = config.method_name
        reply["n_poses_used"] = cal.prepared.n_used
        reply["skipped"] = [
            {"position": s.position, "reason": s.reason, "detail": s.detail}
            for s in capture.skipped
        ]
        reply["verdict"] = doc["verdict"]
        reply["diagnosis"] = doc["diagnosis"]
        reply["warnings"] = list(cal.warnings)
        out = jsonable(reply)
        atomic_write_text(capture.folder / RESULT_FILE, json.dumps(out, indent=2) + "\n")
        return out  # type: ignore[no-any-return]

    def run(self) -> dict[str, Any]:
        """Capture, solve, reply."""
        capture = self.capture()
        cal = self.solve(capture)
        out = self.reply(capture, cal)
        self.logger.info("calibration done: %s (session %s)", cal.verdict, capture.folder)
        return out


__all__ = [
    "DATA_ENV",
    "RESULT_FILE",
    "CalibrationCancelledError",
    "Capture",
    "CaptureRun",
    "RunStatus",
    "Skip",
    "data_directory",
    "new_session_folder",
    "plan_for",
]
