"""`handeye calibrate --viam CONFIG.json`: a capture backend over a Viam machine.

The workstation connects to the machine with the SDK's `RobotClient` (address and API key
from `VIAM_MACHINE_ADDRESS`, `VIAM_MACHINE_API_KEY_ID`, `VIAM_MACHINE_API_KEY`, or a `.env`
file; the key is never printed, logged or stored) and runs the same capture loop as the
simulator backend (`handeye.session`): every kept frame is written to the session folder at
once, and `handeye calibrate --resume DIR` continues with the configuration stored there.

CONFIG.json holds the hand-eye service's attributes (`arm_name`, `calibration_type`,
`poses` / `joint_positions` / `pose_selection` + `pose_sampling`, `motion`,
`use_motion_service_for_poses`, `sleep_seconds`, `camera_retry_attempts`,
`camera_retry_sleep_seconds`, optional `solver` and `method`) plus the image source: either
`pose_tracker` (a handeye chessboard/ChArUco tracker on the machine) or `camera_name` with
the target attributes of those trackers (`pattern_size` + `square_size_mm`, or the ChArUco
`squares_x`, `squares_y`, `square_size_mm`, `marker_size_mm`, `dictionary`,
`legacy_pattern`) and optional `camera_intrinsics`.
"""

from __future__ import annotations

import copy
import json
import logging
import os
import secrets
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from handeye.camera import CameraModel
from handeye.errors import ConfigError, HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.session import Camera, Robot
from handeye.setup import Setup
from handeye.targets import Target
from handeye.viam._devices import (
    DirectCamera,
    LoopThread,
    TrackerCamera,
    ViamRobot,
    describe_tracker,
    one_line,
)
from handeye.viam._run import plan_for
from handeye.viam.config import CharucoConfig, ChessboardConfig, HandEyeConfig, TrackerConfig

BACKEND = "viam"
META_VERSION = 1
ENV_ADDRESS = "VIAM_MACHINE_ADDRESS"
ENV_KEY_ID = "VIAM_MACHINE_API_KEY_ID"
ENV_KEY = "VIAM_MACHINE_API_KEY"
ENV_FILE = ".env"
LOCAL_PREFIXES = ("localhost", "127.", "0.0.0.0", "[::1]")
"""Addresses dialled directly (no WebRTC), like a module's parent."""

PLACEHOLDER_METHOD = "CALIB_HAND_EYE_PARK"
"""`method` used for validating a CONFIG.json that leaves it out (the solve uses --method)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Connection:
    """Where and how to connect (the key is kept out of repr)."""

    address: str
    api_key_id: str | None
    api_key: str | None

    def __repr__(self) -> str:
        key = "set" if self.api_key else "none"
        return (
            f"Connection(address={self.address!r}, api_key_id={self.api_key_id!r}, api_key={key})"
        )

    @property
    def is_local(self) -> bool:
        """A unix socket or a loopback address: dialled directly, without WebRTC."""
        return Path(self.address).is_socket() or self.address.startswith(LOCAL_PREFIXES)


def read_env_file(path: Path) -> dict[str, str]:
    """`KEY=VALUE` lines of a `.env` file (comments, `export` and quotes allowed)."""
    values: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        text = line.strip()
        if not text or text.startswith("#") or "=" not in text:
            continue
        key, _, value = text.removeprefix("export ").partition("=")
        value = value.strip()
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":
            value = value[1:-1]
        values[key.strip()] = value
    return values


def connection_from_env(*, search: Iterable[Path] = ()) -> Connection:
    """The machine address and API key from the environment, else the first `.env` found.

    Args:
        search: Folders whose `.env` is read (in order) for variables the environment lacks.

    Raises:
        ConfigError: If no address is set (the message names the variables, never values).
    """
    found: dict[str, str] = {}
    for folder in search:
        candidate = Path(folder) / ENV_FILE
        if candidate.is_file():
            for key, value in read_env_file(candidate).items():
                found.setdefault(key, value)
    values = {k: os.environ.get(k) or found.get(k) for k in (ENV_ADDRESS, ENV_KEY_ID, ENV_KEY)}
    if not values[ENV_ADDRESS]:
        msg = (
            f"{ENV_ADDRESS}: expected the machine address in the environment or a {ENV_FILE} "
            f"file (with {ENV_KEY_ID} and {ENV_KEY}), got none"
        )
        raise ConfigError(msg)
    if bool(values[ENV_KEY_ID]) != bool(values[ENV_KEY]):
        msg = f"{ENV_KEY_ID} and {ENV_KEY}: expected both or neither, got only one of them"
        raise ConfigError(msg)
    return Connection(
        address=str(values[ENV_ADDRESS]), api_key_id=values[ENV_KEY_ID], api_key=values[ENV_KEY]
    )


async def connect(connection: Connection) -> Any:
    """Open a `RobotClient` (direct dial for local addresses, else the SDK's default)."""
    from viam.robot.client import RobotClient
    from viam.rpc.dial import Credentials, DialOptions

    # The SDK's loggers print below ERROR to stdout, which carries the commands' results.
    options = RobotClient.Options(log_level=logging.ERROR)
    dial = DialOptions(disable_webrtc=connection.is_local, insecure=connection.is_local)
    if connection.api_key and connection.api_key_id:
        dial.credentials = Credentials(type="api-key", payload=connection.api_key)
        dial.auth_entity = connection.api_key_id
    options.dial_options = dial
    return await RobotClient.at_address(connection.address, options)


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
        if not isinstance(attributes, Mapping):
            msg = f"CONFIG: expected a JSON object of attributes, got {type(attributes).__name__}"
            raise ConfigError(msg)
        attrs = dict(attributes)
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
        try:
            return cls.from_attributes(data)
        except ConfigError as err:
            msg = f"{file}: {err}"
            raise ConfigError(msg) from None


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


def _with_seed(attributes: Mapping[str, Any]) -> dict[str, Any]:
    """The attributes with a fixed `pose_sampling.seed` (so that a resumed plan is the same)."""
    attrs = copy.deepcopy(dict(attributes))
    sampling = attrs.get("pose_sampling")
    if attrs.get("pose_selection") == "auto" and isinstance(sampling, dict):
        sampling.setdefault("seed", secrets.randbelow(2**31))
    return attrs


class ViamBackend:
    """A Viam machine as a `handeye calibrate` backend (see the module docstring).

    Args:
        settings: The parsed CONFIG.json.
        connection: Where to connect.
    """

    name = BACKEND

    def __init__(self, settings: RemoteSettings, connection: Connection) -> None:
        from viam.components.arm import Arm
        from viam.components.camera import Camera as ViamCamera
        from viam.components.pose_tracker import PoseTracker
        from viam.services.motion import Motion

        self.settings = RemoteSettings.from_attributes(_with_seed(settings.attributes))
        self.connection = connection
        self._loop = LoopThread()
        bridge = self._loop.bridge
        hand_eye = self.settings.hand_eye
        try:
            self.machine = bridge.run(connect(connection))
        except Exception as err:
            self._loop.close()
            msg = f"{ENV_ADDRESS}: could not connect to {connection.address}: {one_line(err)}"
            raise HandEyeError(msg) from None
        try:
            arm = Arm.from_robot(self.machine, hand_eye.arm_name)
            motion = Motion.from_robot(self.machine, hand_eye.motion) if hand_eye.motion else None
            self.robot: Robot = ViamRobot(
                bridge,
                arm=arm,
                arm_name=hand_eye.arm_name,
                motion=motion,
                read_with_motion=hand_eye.use_motion_service_for_poses,
            )
            self._target: Target
            self.camera: Camera
            source = self.settings.camera_source
            if source is None:
                tracker = PoseTracker.from_robot(self.machine, hand_eye.pose_tracker)
                described = bridge.run(describe_tracker(tracker))
                if described is None:
                    msg = (
                        f"pose_tracker: expected a handeye:calibration:chessboard or charuco "
                        f"tracker (it gives the images), got {hand_eye.pose_tracker!r} which "
                        "does not; configure 'camera_name' and the target instead"
                    )
                    raise ConfigError(msg)
                self._target = described.target
                self.camera = TrackerCamera(bridge, tracker, described.camera)
                self._source = f"pose tracker {hand_eye.pose_tracker}"
            else:
                camera = ViamCamera.from_robot(self.machine, source.camera_name)
                self._target = source.target()
                self.camera = DirectCamera(
                    bridge, camera, bridge.run(_intrinsics(camera, source, self._target))
                )
                self._source = f"camera {source.camera_name}"
        except BaseException:
            self.close()
            raise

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
        block = meta.get(BACKEND)
        if not isinstance(block, Mapping) or block.get("version") != META_VERSION:
            msg = f"{where}: meta.viam: expected a Viam block of version {META_VERSION}, got {block!r:.80}"
            raise InvalidInputError(msg)
        try:
            settings = RemoteSettings.from_attributes(block.get("config", {}))
        except ConfigError as err:
            msg = f"{where}: meta.viam.config: {err}"
            raise InvalidInputError(msg) from None
        search = [Path.cwd(), Path(where).resolve().parent]
        return cls(settings, connection_from_env(search=search))

    # ---- the Backend protocol ---------------------------------------------------------------

    @property
    def target(self) -> Target:
        """The calibration target."""
        return self._target

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        return self.settings.hand_eye.calibration_type

    def plan(self, *, max_attempts: int) -> Iterable[Pose]:
        """The configured positions or the seeded sampler (the same on every call)."""
        plan, _, _ = plan_for(self.settings.hand_eye)
        return plan

    @property
    def default_n_poses(self) -> int:
        """Frames to keep unless --n-poses says otherwise."""
        return plan_for(self.settings.hand_eye)[1]

    @property
    def default_max_attempts(self) -> int:
        """Plan entries to try unless --max-attempts says otherwise."""
        return plan_for(self.settings.hand_eye)[2]

    @property
    def solver(self) -> str | None:
        """CONFIG's `solver`, if given (the default of `--solver`)."""
        return self.settings.solver

    @property
    def method(self) -> str | None:
        """CONFIG's `method`, if given (else every method is compared)."""
        return self.settings.method

    def session_settings(self) -> dict[str, Any]:
        """Settling time and camera retries for `run_session`."""
        hand_eye = self.settings.hand_eye
        return {
            "sleep_seconds": hand_eye.sleep_seconds,
            "camera_retries": hand_eye.camera_retry_attempts - 1,
            "retry_sleep_seconds": hand_eye.camera_retry_sleep_seconds,
        }

    def meta(self) -> dict[str, Any]:
        """The block stored in `session.json` (the CONFIG attributes; never the API key)."""
        return {
            "backend": BACKEND,
            BACKEND: {
                "version": META_VERSION,
                "config": copy.deepcopy(dict(self.settings.attributes)),
                "address": self.connection.address,
            },
        }

    def describe(self) -> str:
        """One line about the machine (no secrets)."""
        hand_eye = self.settings.hand_eye
        motion = f", motion {hand_eye.motion}" if hand_eye.motion else ""
        return (
            f"Viam machine {self.connection.address}: {self.setup.value}, arm "
            f"{hand_eye.arm_name}{motion}, {self._source}, {self._target.describe()}"
        )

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
    from handeye.viam._camera import camera_model_from_camera, capture_image, choose_distortion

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


__all__ = [
    "BACKEND",
    "ENV_ADDRESS",
    "ENV_KEY",
    "ENV_KEY_ID",
    "Connection",
    "RemoteSettings",
    "ViamBackend",
    "connect",
    "connection_from_env",
    "read_env_file",
]
