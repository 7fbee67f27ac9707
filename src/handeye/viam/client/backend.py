"""`handeye calibrate --viam CONFIG.json`: a capture backend over a Viam machine.

The workstation connects to the machine with the SDK's `RobotClient`
(`handeye.viam.client.connection`: address and API key from the environment or a `.env`
file) and runs the capture engine (`handeye.session`), as the simulator backend does: every
kept frame is written to the session folder at once, and `handeye calibrate --resume DIR`
continues with the configuration stored there (also for folders the module's
`run_calibration` wrote).

CONFIG.json holds the hand-eye service's attributes (`arm_name`, `calibration_type`,
`poses` / `joint_positions` / `pose_selection` + `pose_sampling`, `motion`,
`use_motion_service_for_poses`, `sleep_seconds`, `camera_retry_attempts`,
`camera_retry_sleep_seconds`, `body_name`, optional `solver` and `method`) plus the image
source, as the module accepts it: either `pose_tracker` (a handeye chessboard/ChArUco tracker
gives images; any other pose tracker gives the pose of one tracked body, `camera_T_target`
frames) or `camera_name` with the target attributes of the handeye trackers (`pattern_size`
+ `square_size_mm`, or the ChArUco `squares_x`, `squares_y`, `square_size_mm`,
`marker_size_mm`, `dictionary`, `legacy_pattern`) and optional `camera_intrinsics`. Every
frame records the arm's joint positions (`get_joint_positions`, when the arm reports them).
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.errors import ConfigError, HandEyeError, InvalidInputError, prefixed_errors
from handeye.session import ImageObserver, Observer
from handeye.targets import Target
from handeye.viam.cell import ViamCell
from handeye.viam.client.connection import (
    ENV_ADDRESS,
    Connection,
    connect,
    connection_from_env,
)
from handeye.viam.devices import (
    DirectCamera,
    LoopThread,
    ViamRobot,
    describe_tracker,
    one_line,
    tracker_observer,
)
from handeye.viam.module.config import CharucoConfig, ChessboardConfig, TrackerConfig
from handeye.viam.module.hand_eye_config import HandEyeConfig, attributes_from_session_meta

PLACEHOLDER_METHOD = "CALIB_HAND_EYE_PARK"
"""`method` used for validating a CONFIG.json that leaves it out (the solve uses --method)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RemoteSettings:
    """A parsed CONFIG.json.

    Attributes:
        attributes: The file's attributes as given (stored in the session for --resume).
        hand_eye: The hand-eye attributes.
        camera_source: The tracker attributes when images come from `camera_name`.
        solver: The file's `solver`, if given.
        method: The file's `method`, if given (closed-form name without prefix).
    """

    attributes: Mapping[str, Any]
    hand_eye: HandEyeConfig
    camera_source: TrackerConfig | None
    solver: str | None
    method: str | None

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> RemoteSettings:
        """Validate CONFIG.json's attributes.

        Raises:
            ConfigError: Naming the attribute, what was expected and what was given.
        """
        attrs = dict(
            checked_mapping(
                attributes,
                where="CONFIG",
                expected="a JSON object of attributes",
                error=ConfigError,
            )
        )
        has_tracker = attrs.get("pose_tracker") is not None
        has_camera = attrs.get("camera_name") is not None
        if has_tracker == has_camera:
            msg = (
                "CONFIG: expected exactly one image source, 'pose_tracker' (a handeye tracker) "
                "or 'camera_name' with the target attributes, got "
                + ("both" if has_tracker else "neither")
            )
            raise ConfigError(msg)
        source: TrackerConfig | None = None
        if has_camera:
            target_keys = {k: attrs[k] for k in attrs if k in _TRACKER_KEYS}
            target_keys["camera_name"] = attrs["camera_name"]
            parser: type[TrackerConfig] = (
                CharucoConfig if "squares_x" in attrs else ChessboardConfig
            )
            source = parser.from_attributes(target_keys)
        probe = {k: v for k, v in attrs.items() if k not in _TRACKER_KEYS}
        probe.setdefault("pose_tracker", attrs.get("camera_name"))
        probe.setdefault("method", PLACEHOLDER_METHOD)
        hand_eye = HandEyeConfig.from_attributes(probe)
        method = attrs.get("method")
        return cls(
            attributes=copy.deepcopy(attrs),
            hand_eye=hand_eye,
            camera_source=source,
            solver=hand_eye.solver.value if "solver" in attrs else None,
            method=hand_eye.method.value if method is not None else None,
        )

    def seeded(self) -> RemoteSettings:
        """These settings with a fixed `pose_sampling.seed`, so that a resumed plan is the same."""
        hand_eye = self.hand_eye.seeded()
        if hand_eye is self.hand_eye:
            return self
        attrs = copy.deepcopy(dict(self.attributes))
        attrs["pose_sampling"] = copy.deepcopy(dict(hand_eye.attributes["pose_sampling"]))
        return RemoteSettings.from_attributes(attrs)

    @classmethod
    def from_file(cls, path: Path | str) -> RemoteSettings:
        """Read and validate CONFIG.json.

        Raises:
            ConfigError: If the file is missing, not JSON, or invalid.
        """
        file = Path(path)
        try:
            data = json.loads(file.read_text(encoding="utf-8"))
        except OSError as err:
            msg = f"{file}: expected a readable JSON file, got {err.strerror or err}"
            raise ConfigError(msg) from None
        except json.JSONDecodeError as err:
            msg = f"{file}: expected JSON, got an error at line {err.lineno}: {err.msg}"
            raise ConfigError(msg) from None
        with prefixed_errors(str(file), catch=ConfigError, error=ConfigError):
            return cls.from_attributes(data)


_TRACKER_KEYS = frozenset(
    {
        "pattern_size",
        "square_size_mm",
        "squares_x",
        "squares_y",
        "marker_size_mm",
        "dictionary",
        "legacy_pattern",
        "camera_intrinsics",
        "camera_name",
    }
)


class ViamBackend(ViamCell):
    """A Viam machine as a capture backend, over a `RobotClient` (the module docstring).

    Args:
        settings: The parsed CONFIG.json.
        connection: Where to connect.
    """

    def __init__(self, settings: RemoteSettings, connection: Connection) -> None:
        self.remote = settings.seeded()
        self.connection = connection
        self._loop = LoopThread()
        try:
            self.machine = self._loop.bridge.run(connect(connection))
        except Exception as err:
            self._loop.close()
            msg = f"{ENV_ADDRESS}: could not connect to {connection.address}: {one_line(err)}"
            raise HandEyeError(msg) from None
        try:
            robot = self._robot()
            observer, source = self._observer()
        except BaseException:
            self.close()
            raise
        camera = self.remote.camera_source
        super().__init__(
            config=self.remote.hand_eye,
            robot=robot,
            observer=observer,
            source=source,
            attributes=self.remote.attributes,
            address=connection.address,
            source_meta={"pose_tracker": self.remote.hand_eye.pose_tracker}
            if camera is None
            else {"camera": camera.camera_name},
        )

    def _robot(self) -> ViamRobot:
        from viam.components.arm import Arm
        from viam.services.motion import Motion

        hand_eye = self.remote.hand_eye
        motion = Motion.from_robot(self.machine, hand_eye.motion) if hand_eye.motion else None
        return ViamRobot(
            self._loop.bridge,
            arm=Arm.from_robot(self.machine, hand_eye.arm_name),
            arm_name=hand_eye.arm_name,
            motion=motion,
            read_with_motion=hand_eye.use_motion_service_for_poses,
        )

    def _observer(self) -> tuple[Observer, str]:
        from viam.components.camera import Camera as ViamCamera
        from viam.components.pose_tracker import PoseTracker

        bridge = self._loop.bridge
        hand_eye = self.remote.hand_eye
        source = self.remote.camera_source
        if source is None:
            tracker = PoseTracker.from_robot(self.machine, hand_eye.pose_tracker)
            described = bridge.run(describe_tracker(tracker))
            kind = "images" if described is not None else "poses only"
            observer = tracker_observer(bridge, tracker, described, hand_eye.body_names)
            return observer, f"pose tracker {hand_eye.pose_tracker} ({kind})"
        camera = ViamCamera.from_robot(self.machine, source.camera_name)
        target = source.target()
        model = bridge.run(_intrinsics(camera, source, target))
        observer = ImageObserver(DirectCamera(bridge, camera, model), target)
        return observer, f"camera {source.camera_name}"

    @classmethod
    def from_config_file(cls, path: Path | str) -> ViamBackend:
        """Read CONFIG.json, find the connection (environment, `.env` here or beside it)."""
        settings = RemoteSettings.from_file(path)
        connection = connection_from_env(search=(Path.cwd(), Path(path).resolve().parent))
        return cls(settings, connection)

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any], *, where: str) -> ViamBackend:
        """Re-create the backend from a session's meta block (the connection from the env).

        Raises:
            InvalidInputError: If the block is missing or of another version.
        """
        attributes = attributes_from_session_meta(meta, where=where)
        try:
            settings = RemoteSettings.from_attributes(attributes)
        except ConfigError as err:
            msg = f"{where}: meta.viam.config: {err}"
            raise InvalidInputError(msg) from None
        search = [Path.cwd(), Path(where).resolve().parent]
        return cls(settings, connection_from_env(search=search))

    @property
    def solver(self) -> str | None:
        """CONFIG's `solver`, if given (the default of `--solver`)."""
        return self.remote.solver

    @property
    def method(self) -> str | None:
        """CONFIG's `method`, if given (else every method is compared)."""
        return self.remote.method

    @property
    def stop_when(self) -> dict[str, Any] | None:
        """CONFIG's `stop_when` goal (the default of `--until-sigma-mm/-deg`), if given."""
        goal = self.remote.hand_eye.stop_when
        return None if goal is None else goal.as_dict()

    def close(self) -> None:
        """Disconnect and stop the event loop thread."""
        machine = getattr(self, "machine", None)
        if machine is not None:
            try:
                self._loop.bridge.run(machine.close())
            except Exception as err:  # closing a lost connection may fail; nothing to keep
                del err
            self.machine = None
        self._loop.close()


async def _intrinsics(camera: Any, source: TrackerConfig, target: Target) -> CameraModel:
    """The camera's intrinsics at its image size (configured, or asked and checked)."""
    from handeye.errors import TargetNotFoundError
    from handeye.viam.camera import camera_model_from_camera, capture_image, choose_distortion

    captured = await capture_image(camera)
    configured = source.camera_model(*captured.size)
    if configured is not None:
        return configured
    candidates = await camera_model_from_camera(camera, captured.size)
    try:
        detection = target.detect(captured.image)
    except TargetNotFoundError:
        detection = None
    return choose_distortion(candidates, detection)[0]


__all__ = ["PLACEHOLDER_METHOD", "RemoteSettings", "ViamBackend"]
