"""Commands of the hand-eye calibration service (the Viam class is in `service`).

`do_command` keys (the reference module's, plus `get_status`): `run_calibration`,
`compute_pose_diversity`, `generate_poses`, `get_current_arm_pose`, `move_arm_to_position`,
`check_bodies`, `get_status`; `move_arm` and `auto_calibrate` raise NotImplementedError;
anything else answers "unsupported key". Replies are plain JSON types.

`run_calibration` takes any value (the reference module's `true`) for a new session, or
`{"resume": SESSION_DIR}` to continue an interrupted one (a folder below the module's data
directory, as `session_dir` reported it), with the configuration it was captured with.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from viam.components.arm import Arm
from viam.components.pose_tracker import PoseTracker
from viam.services.motion import Motion

from handeye.errors import ConfigError, HandEyeError
from handeye.files import jsonable
from handeye.io.quality_json import diversity_to_dict
from handeye.io.viam import check_millimetres, generate_poses
from handeye.quality import compute_pose_diversity
from handeye.session import SESSION_FILE, load_session, move_to
from handeye.units import mm_from_m
from handeye.viam.convert import pose_from_viam, viam_pose_dict
from handeye.viam.devices import (
    Bridge,
    TrackerTarget,
    ViamRobot,
    describe_tracker,
    with_retries,
)
from handeye.viam.module.hand_eye_config import HandEyeConfig, attributes_from_session_meta
from handeye.viam.module.reply import diversity_reply, without_nulls
from handeye.viam.module.run import CaptureRun, RunStatus, data_directory, new_session_folder

NO_BODIES = "No tracked bodies found in image"

NO_POSES_ERROR = (
    "no poses available. Configure 'poses' on the service or pass {'poses': [...]} in the "
    "command. Joint-position-only configurations are not supported by the diagnostic — "
    "convert to cartesian poses first."
)

NOT_IMPLEMENTED = "This is not yet implemented"


def _dependency(dependencies: Mapping[Any, Any], api: Any, name: str, attribute: str) -> Any:
    resource = dependencies.get(api.get_resource_name(name))
    if resource is None:
        msg = (
            f"Could not find {attribute} resource {name}. Expected it among the dependencies, "
            f"got {sorted(str(k) for k in dependencies)}"
        )
        raise ConfigError(msg)
    return resource


class HandEyeLogic:
    """The hand-eye service's behaviour (mixed into the Viam Generic service class)."""

    name: str
    logger: Any
    settings: HandEyeConfig
    arm: Any
    tracker: Any
    motion: Any
    status: RunStatus
    _cancel: threading.Event
    _running: bool

    def configure(self, settings: HandEyeConfig, dependencies: Mapping[Any, Any]) -> None:
        """Take the parsed attributes and find the arm, tracker and motion service.

        Raises:
            ConfigError: If a dependency is missing.
        """
        self.settings = settings
        self.arm = _dependency(dependencies, Arm, settings.arm_name, "arm")
        self.tracker = _dependency(dependencies, PoseTracker, settings.pose_tracker, "pose tracker")
        self.motion = (
            _dependency(dependencies, Motion, settings.motion, "motion")
            if settings.motion
            else None
        )
        self.status = RunStatus()
        self._cancel = threading.Event()
        self._running = False

    def _robot(self, bridge: Bridge) -> ViamRobot:
        return ViamRobot(
            bridge,
            arm=self.arm,
            arm_name=self.settings.arm_name,
            motion=self.motion,
            read_with_motion=self.settings.use_motion_service_for_poses,
        )

    # ---- run_calibration --------------------------------------------------------------------

    async def _describe(self, settings: HandEyeConfig) -> TrackerTarget | None:
        described = await with_retries(
            lambda: describe_tracker(self.tracker),
            attempts=settings.camera_retry_attempts,
            sleep_s=settings.camera_retry_sleep_seconds,
            what="pose tracker get_target",
            logger=self.logger,
        )
        if described is None and settings.solver.needs_corners:
            msg = (
                f"solver '{settings.solver.value}' needs corner observations: expected "
                f"'pose_tracker' {settings.pose_tracker!r} to be a handeye:calibration:"
                "chessboard or charuco tracker, got one without them (use solver 'opencv' "
                "or 'bundle')"
            )
            raise ConfigError(msg)
        return described

    def _resumed(self, value: Any) -> tuple[Path, HandEyeConfig] | None:
        """The session folder and recorded configuration of `{"resume": DIR}`, else None.

        Raises:
            ConfigError: If the folder is not a session of this service's arm and tracker.
        """
        folder_value = value.get("resume") if isinstance(value, Mapping) else None
        if folder_value is None:
            return None
        root = data_directory().resolve()
        folder = Path(str(folder_value)).resolve()
        if root not in folder.parents:
            msg = f"'resume': expected a session folder below {root}, got {folder_value!r}"
            raise ConfigError(msg)
        meta = load_session(folder).meta
        stored = HandEyeConfig.from_attributes(
            attributes_from_session_meta(meta, where=str(folder / SESSION_FILE))
        )
        now = self.settings
        if (stored.arm_name, stored.pose_tracker) != (now.arm_name, now.pose_tracker):
            msg = (
                f"'resume': expected a session of arm {now.arm_name!r} and pose tracker "
                f"{now.pose_tracker!r}, got one of {stored.arm_name!r} and {stored.pose_tracker!r}"
            )
            raise ConfigError(msg)
        return folder, stored

    async def run_calibration(self, value: Any = True) -> dict[str, Any]:
        """Move through the poses, record the session folder, solve it.

        Args:
            value: The command's value: `{"resume": SESSION_DIR}` continues that session.

        Raises:
            HandEyeError: If a calibration is already running, the solver needs corners the
                tracker does not give, or too few frames were captured.
        """
        if self._running:
            msg = "a calibration is already running; poll it with {'get_status': true}"
            raise HandEyeError(msg)
        self._running = True
        self.status = RunStatus(state="running", phase="starting", started_s=time.monotonic())
        try:
            resumed = self._resumed(value)
            settings = self.settings.seeded() if resumed is None else resumed[1]
            described = await self._describe(settings)
            folder = new_session_folder(self.name) if resumed is None else resumed[0]
            self.status.update(session_dir=str(folder))
            self.logger.info("calibration session %s (%s)", folder, settings.solver.value)
            bridge = Bridge(asyncio.get_running_loop())
            run = CaptureRun(
                config=settings,
                bridge=bridge,
                robot=self._robot(bridge),
                tracker=self.tracker,
                described=described,
                folder=folder,
                status=self.status,
                logger=self.logger,
                cancel=self._cancel,
                resume=resumed is not None,
            )
            reply = await asyncio.to_thread(run.run)
        except Exception as err:
            self.status.update(state="failed", error=str(err), finished_s=time.monotonic())
            self.logger.error("calibration failed: %s", err)
            raise
        finally:
            self._running = False
        self.status.update(state="done", phase="", finished_s=time.monotonic())
        return reply

    # ---- the other commands -----------------------------------------------------------------

    def _diversity(self, value: Any) -> dict[str, Any]:
        poses_input = value.get("poses") if isinstance(value, Mapping) else None
        if poses_input is not None:
            if not isinstance(poses_input, list):
                return {"error": f"'poses' must be a list of pose dicts, got {poses_input!r:.60}"}
            try:
                poses = [pose_from_viam(p, where=f"poses[{i}]") for i, p in enumerate(poses_input)]
                check_millimetres(
                    [mm_from_m(float(v)) for p in poses for v in p.translation], what="poses"
                )
            except HandEyeError as err:
                return {"error": str(err)}
        else:
            poses = list(self.settings.poses)
        if not poses:
            return {"error": NO_POSES_ERROR}
        report = diversity_reply(diversity_to_dict(compute_pose_diversity(poses)))
        self.logger.info("pose-set diagnostics: %s", report["feedback"])
        for warning in report["warnings"]:
            self.logger.warning("pose-set diagnostics: %s", warning)
        return report

    def _generate(self, value: Any) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            return {
                "error": (
                    "expected a dict with 'workspace_bounds' and 'look_at_point' (see "
                    f"pose_sampling config schema), got {value!r:.60}"
                )
            }
        try:
            reply = generate_poses(dict(value))
        except HandEyeError as err:
            return {"error": str(err)}
        reply["diversity"] = diversity_reply(reply["diversity"])
        self.logger.info(
            "generated %d poses; diversity: %s",
            len(reply["poses"]),
            reply["diversity"]["feedback"],
        )
        return reply

    async def _current_pose(self) -> Any:
        if self.settings.use_motion_service_for_poses:
            if self.motion is None:  # pragma: no cover - validation requires motion
                return "use_motion_service_for_poses is true, but motion service was None."
            framed = await self.motion.get_pose(
                component_name=self.settings.arm_name,
                destination_frame=f"{self.settings.arm_name}_origin",
            )
            pose = framed.pose if framed is not None else None
        else:
            pose = await self.arm.get_end_position()
        if pose is None:
            return "Could not get end position of arm"
        return viam_pose_dict(pose)

    async def _count_bodies(self) -> int:
        try:
            poses = await self.tracker.get_poses(body_names=self.settings.body_names)
        except Exception as err:
            self.logger.info("pose tracker: %s", err)
            return 0
        return len(poses) if poses else 0

    async def _move_to_position(self, value: Any) -> Any:
        settings = self.settings
        positions = settings.positions
        kind = "pose" if settings.poses else "joint position"
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not float(value).is_integer()
        ):
            return f"index must be a non-negative integer, got {value!r}"
        index = int(value)
        if index < 0 or index >= len(positions):
            return f"{kind} {index} invalid since there are only {len(positions)} {kind}s"
        robot = self._robot(Bridge(asyncio.get_running_loop()))
        await asyncio.to_thread(move_to, robot, positions[index])
        if settings.sleep_seconds > 0:
            await asyncio.sleep(settings.sleep_seconds)
        count = await self._count_bodies()
        return count if count else NO_BODIES

    async def handle(self, command: Mapping[str, Any]) -> dict[str, Any]:
        """Dispatch every key of `command` (see the module docstring)."""
        reply: dict[str, Any] = {}
        for key, value in command.items():
            if key == "run_calibration":
                reply[key] = await self.run_calibration(value)
            elif key == "compute_pose_diversity":
                reply[key] = self._diversity(value)
            elif key == "generate_poses":
                reply[key] = self._generate(value)
            elif key == "get_current_arm_pose":
                reply[key] = await self._current_pose()
            elif key == "move_arm_to_position":
                reply[key] = await self._move_to_position(value)
            elif key == "check_bodies":
                count = await self._count_bodies()
                reply[key] = f"Number of tracked bodies seen: {count}" if count else NO_BODIES
            elif key == "get_status":
                reply[key] = self.status_reply()
            elif key in ("move_arm", "auto_calibrate"):
                raise NotImplementedError(NOT_IMPLEMENTED)
            else:
                reply[key] = "unsupported key"
        if not reply:
            return {"error": "no valid do_command submitted"}
        return jsonable(reply)  # type: ignore[no-any-return]

    def status_reply(self) -> dict[str, Any]:
        """Progress of the running (or last) calibration, plus the configuration in use."""
        out = self.status.snapshot()
        settings = self.settings
        out.update(
            {
                "solver": settings.solver.value,
                "calibration_type": settings.calibration_type.value,
                "pose_selection": settings.pose_selection.value,
                "method": settings.method_name,
                "sleep_seconds": settings.sleep_seconds,
            }
        )
        return without_nulls(jsonable(out))  # type: ignore[no-any-return]

    def cancel(self) -> None:
        """Ask a running calibration to stop at the next robot or camera call."""
        self._cancel.set()


__all__ = ["NOT_IMPLEMENTED", "NO_BODIES", "NO_POSES_ERROR", "HandEyeLogic"]
