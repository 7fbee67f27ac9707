"""Attribute parsing of the four models, shared by `validate_config` and the constructors.

Each model's attributes are parsed once into a frozen `AdapterConfig` (`from_struct`); the
messages keep the viam-labs/opencv module's wording (so existing tooling recognises them)
and add what was expected and what was given. Units follow the attribute names: `*_mm`
millimetres, `*_deg` degrees, `*_seconds` seconds, joint positions in radians.
"""

from __future__ import annotations

import copy
import dataclasses
import secrets
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Any, TypeVar

from viam.utils import struct_to_dict

from handeye.calibration import CalibrationOptions, Solver
from handeye.camera import CameraModel
from handeye.errors import ConfigError, HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.io.options import bundle_options_from_values
from handeye.io.viam import parse_pose_sampling
from handeye.planning import PoseSamplingConfig, sampled_plan
from handeye.session import CaptureSettings, JointTarget, PlanEntry
from handeye.setup import Setup
from handeye.solvers.bundle import BundleOptions
from handeye.solvers.results import Method
from handeye.targets import Charuco, Chessboard, Target
from handeye.units import m_from_mm
from handeye.viam.convert import KEYS_DIST, KEYS_K, dist_from_opencv5, pose_from_viam
from handeye.viam.module._attrs import (
    as_config_error,
    boolean,
    count_pair,
    integer,
    is_number,
    missing,
    number,
    optional_string,
    string,
)

C = TypeVar("C", bound="AdapterConfig")

CALIBRATION_TYPES = ("eye-in-hand", "eye-to-hand")
METHODS = (
    "CALIB_HAND_EYE_TSAI",
    "CALIB_HAND_EYE_PARK",
    "CALIB_HAND_EYE_HORAUD",
    "CALIB_HAND_EYE_ANDREFF",
    "CALIB_HAND_EYE_DANIILIDIS",
)
DEFAULT_SLEEP_SECONDS = 2.0
DEFAULT_CAMERA_RETRY_ATTEMPTS = 5
DEFAULT_CAMERA_RETRY_SLEEP_SECONDS = 1.0
DEFAULT_CHARUCO_DICTIONARY = "DICT_4X4_50"
"""The reference module's ChArUco default (handeye's own default differs)."""


class PoseSelection(str, Enum):
    """The hand-eye service's `pose_selection` attribute."""

    MANUAL = "manual"
    AUTO = "auto"


SOLVERS = [s.value for s in (Solver.OPENCV, Solver.HYBRID, Solver.REPROJECTION, Solver.BUNDLE)]
"""The hand-eye service's `solver` values (the reference module's three, plus `bundle`)."""
POSE_SELECTIONS = [p.value for p in PoseSelection]


# ---- the base ------------------------------------------------------------------------------


class AdapterConfig(ABC):
    """A model's parsed attributes (frozen); built once, used by validation and construction."""

    @classmethod
    @abstractmethod
    def from_attributes(cls: type[C], attributes: Mapping[str, Any]) -> C:
        """Parse and validate plain attributes (as `struct_to_dict` returns them).

        Raises:
            ConfigError: Naming the attribute, what was expected and what was given.
        """

    @classmethod
    def from_struct(cls: type[C], attributes: Any) -> C:
        """Parse `config.attributes` (a protobuf Struct) or an equivalent mapping.

        Raises:
            ConfigError: Naming the attribute, what was expected and what was given.
        """
        is_struct = hasattr(attributes, "DESCRIPTOR") and hasattr(attributes, "fields")
        attrs = struct_to_dict(attributes) if is_struct else attributes
        if not isinstance(attrs, Mapping):
            msg = f"attributes: expected an object, got {type(attrs).__name__}"
            raise ConfigError(msg)
        return cls.from_attributes(dict(attrs))

    @abstractmethod
    def dependencies(self) -> tuple[list[str], list[str]]:
        """Return `(required, optional)` dependency names, as `validate_config` does."""


# ---- trackers ------------------------------------------------------------------------------


def _intrinsics_block(
    block: Mapping[str, Any], name: str, keys: Sequence[str], unit: str
) -> Mapping[str, Any]:
    """One of `camera_intrinsics.K` / `.dist`, every key a number (the reference messages)."""
    values = block.get(name)
    names = "{" + ", ".join(keys) + "}"
    if not isinstance(values, Mapping):
        msg = f"Missing required {name} for camera intrinsics. Expected {names}{unit}, got {values!r}."
        raise ConfigError(msg)
    for key in keys:
        if values.get(key) is None:
            msg = (
                f"Missing required key {key} for {name} camera intrinsics. Expected a "
                f"number{unit}, got none."
            )
            raise ConfigError(msg)
        if not is_number(values[key]):
            msg = f"'camera_intrinsics.{name}.{key}' must be a number{unit}, got {values[key]!r}"
            raise ConfigError(msg)
    return values


def _intrinsics(attrs: Mapping[str, Any]) -> tuple[float, ...] | None:
    """`camera_intrinsics` -> (fx, fy, cx, cy, k1, k2, p1, p2, k3), validated."""
    block = attrs.get("camera_intrinsics")
    if block is None:
        return None
    if not isinstance(block, Mapping):
        msg = (
            "'camera_intrinsics' must be a dict with K {fx, fy, cx, cy} and dist "
            f"{{k1, k2, k3, p1, p2}}, got {block!r}"
        )
        raise ConfigError(msg)
    k = _intrinsics_block(block, "K", KEYS_K, " (pixels)")
    for key in ("fx", "fy"):
        if float(k[key]) <= 0.0:
            msg = f"'camera_intrinsics.K.{key}' must be > 0 (pixels), got {k[key]!r}"
            raise ConfigError(msg)
    dist = _intrinsics_block(block, "dist", KEYS_DIST, "")
    return tuple(float(k[key]) for key in KEYS_K) + tuple(
        float(dist[key]) for key in ("k1", "k2", "p1", "p2", "k3")
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackerConfig(AdapterConfig):
    """Attributes shared by the chessboard and ChArUco pose trackers.

    Attributes:
        camera_name: The camera whose images are searched.
        intrinsics: `camera_intrinsics` as (fx, fy, cx, cy, k1, k2, p1, p2, k3), or None to
            ask the camera.
    """

    camera_name: str
    intrinsics: tuple[float, ...] | None

    def target(self) -> Target:
        """The calibration target these attributes describe."""
        raise NotImplementedError

    def camera_model(self, width: int, height: int) -> CameraModel | None:
        """The configured intrinsics at an image size, or None when not configured."""
        if self.intrinsics is None:
            return None
        fx, fy, cx, cy, k1, k2, p1, p2, k3 = self.intrinsics
        return CameraModel.from_focal(
            width, height, fx, fy, cx, cy, dist=dist_from_opencv5(k1, k2, p1, p2, k3)
        )

    def dependencies(self) -> tuple[list[str], list[str]]:
        """The camera is the only dependency."""
        return [self.camera_name], []


@dataclass(frozen=True, slots=True, kw_only=True)
class ChessboardConfig(TrackerConfig):
    """`handeye:calibration:chessboard` attributes.

    Attributes:
        pattern_size: Inner corners (columns, rows), OpenCV's `patternSize`.
        square_size_mm: Side of one square, millimetres.
    """

    pattern_size: tuple[int, int]
    square_size_mm: float

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> ChessboardConfig:
        """Parse the chessboard tracker's attributes."""
        camera = string(attributes, "camera_name", what="the camera component's name")
        pattern, square = _chessboard_fields(attributes)
        return cls(
            camera_name=camera,
            intrinsics=_intrinsics(attributes),
            pattern_size=pattern,
            square_size_mm=square,
        )

    def target(self) -> Chessboard:
        """The chessboard (metres inside)."""
        return Chessboard(self.pattern_size, m_from_mm(self.square_size_mm))


def _chessboard_fields(attributes: Mapping[str, Any]) -> tuple[tuple[int, int], float]:
    pattern = count_pair(
        attributes, "pattern_size", what="inner corners [columns, rows]", minimum=2
    )
    square = number(attributes, "square_size_mm", default=None, positive=True, unit="millimetres")
    try:
        Chessboard(pattern, m_from_mm(square))
    except HandEyeError as err:
        raise as_config_error(err, "pattern_size") from None
    return pattern, square


@dataclass(frozen=True, slots=True, kw_only=True)
class CharucoConfig(TrackerConfig):
    """`handeye:calibration:charuco` attributes (the reference module's ChArUco names).

    Attributes:
        squares_x: Chessboard squares along the board's x axis.
        squares_y: Chessboard squares along its y axis.
        square_size_mm: Side of one square, millimetres.
        marker_size_mm: Side of one ArUco marker, millimetres (< square_size_mm).
        dictionary: OpenCV predefined dictionary name.
        legacy_pattern: Boards made by OpenCV before 4.6 (and calib.io).
    """

    squares_x: int
    squares_y: int
    square_size_mm: float
    marker_size_mm: float
    dictionary: str
    legacy_pattern: bool

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> CharucoConfig:
        """Parse the ChArUco tracker's attributes."""
        camera = string(attributes, "camera_name", what="the camera component's name")
        for name in ("squares_x", "squares_y", "square_size_mm", "marker_size_mm"):
            if attributes.get(name) is None:
                unit = "squares" if name.startswith("squares") else "millimetres"
                raise missing(name, expected=f"a number ({unit})")
        squares_x = integer(attributes, "squares_x", default=None, minimum=2, what="squares")
        squares_y = integer(attributes, "squares_y", default=None, minimum=2, what="squares")
        square = number(attributes, "square_size_mm", default=None, positive=True, unit="mm")
        marker = number(attributes, "marker_size_mm", default=None, positive=True, unit="mm")
        if marker >= square:
            msg = (
                f"marker_size_mm must be smaller than square_size_mm. Expected < {square:g} mm, "
                f"got {marker:g} mm."
            )
            raise ConfigError(msg)
        dictionary = attributes.get("dictionary", DEFAULT_CHARUCO_DICTIONARY)
        if not isinstance(dictionary, str):
            msg = f"Unknown ArUco dictionary {dictionary!r}. Expected a name such as 'DICT_4X4_50'."
            raise ConfigError(msg)
        legacy = boolean(attributes, "legacy_pattern", default=False)
        try:
            board = Charuco(
                (squares_x, squares_y),
                m_from_mm(square),
                m_from_mm(marker),
                dictionary=dictionary,
                legacy_pattern=legacy,
            )
        except HandEyeError as err:
            name = "dictionary" if "dictionary" in str(err) else "squares_x"
            raise as_config_error(err, name) from None
        return cls(
            camera_name=camera,
            intrinsics=_intrinsics(attributes),
            squares_x=squares_x,
            squares_y=squares_y,
            square_size_mm=square,
            marker_size_mm=marker,
            dictionary=board.dictionary,
            legacy_pattern=legacy,
        )

    def target(self) -> Charuco:
        """The ChArUco board (metres inside)."""
        return Charuco(
            (self.squares_x, self.squares_y),
            m_from_mm(self.square_size_mm),
            m_from_mm(self.marker_size_mm),
            dictionary=self.dictionary,
            legacy_pattern=self.legacy_pattern,
        )


# ---- camera calibration --------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraCalibrationConfig(AdapterConfig):
    """`handeye:calibration:camera_calibration` attributes.

    Attributes:
        pattern_size: Inner corners (columns, rows).
        square_size_mm: Side of one square, millimetres.
    """

    pattern_size: tuple[int, int]
    square_size_mm: float

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> CameraCalibrationConfig:
        """Parse the camera calibration service's attributes."""
        pattern, square = _chessboard_fields(attributes)
        return cls(pattern_size=pattern, square_size_mm=square)

    def target(self) -> Chessboard:
        """The chessboard (metres inside)."""
        return Chessboard(self.pattern_size, m_from_mm(self.square_size_mm))

    def dependencies(self) -> tuple[list[str], list[str]]:
        """No dependencies."""
        return [], []


# ---- hand-eye ------------------------------------------------------------------------------


def _joint_positions(value: Any) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list | tuple):
        msg = f"'joint_positions' must be a list of lists of joint angles (radians), got {value!r:.80}"
        raise ConfigError(msg)
    out: list[tuple[float, ...]] = []
    for i, joints in enumerate(value):
        if (
            not isinstance(joints, list | tuple)
            or not joints
            or not all(is_number(v) for v in joints)
        ):
            msg = (
                f"'joint_positions[{i}]' must be a non-empty list of joint angles (radians), "
                f"got {joints!r:.80}"
            )
            raise ConfigError(msg)
        if out and len(joints) != len(out[0]):
            msg = (
                f"'joint_positions[{i}]' must have {len(out[0])} joint angles like "
                f"joint_positions[0], got {len(joints)}"
            )
            raise ConfigError(msg)
        out.append(tuple(float(v) for v in joints))
    return tuple(out)


def _poses(value: Any) -> tuple[Pose, ...]:
    if not isinstance(value, list | tuple):
        msg = (
            "'poses' must be a list of poses {x, y, z (mm), o_x, o_y, o_z, theta (deg)}, "
            f"got {value!r:.80}"
        )
        raise ConfigError(msg)
    out = []
    for i, entry in enumerate(value):
        if not isinstance(entry, Mapping):
            msg = (
                f"'poses[{i}]' must be a pose {{x, y, z (mm), o_x, o_y, o_z, theta (deg)}}, "
                f"got {entry!r:.80}"
            )
            raise ConfigError(msg)
        try:
            out.append(pose_from_viam(entry, where=f"'poses[{i}]'"))
        except HandEyeError as err:
            raise ConfigError(str(err)) from None
    return tuple(out)


def _pose_selection(a: Mapping[str, Any]) -> PoseSelection:
    value = a.get("pose_selection", PoseSelection.MANUAL.value)
    try:
        return PoseSelection(value)
    except ValueError:
        msg = f"'{value}' is not a valid pose_selection; must be one of {POSE_SELECTIONS}."
        raise ConfigError(msg) from None


def _sampling(a: Mapping[str, Any], selection: PoseSelection) -> PoseSamplingConfig | None:
    if selection is not PoseSelection.AUTO:
        return None
    block = a.get("pose_sampling")
    if not isinstance(block, Mapping):
        msg = (
            "'pose_sampling' must be provided as a dict when pose_selection='auto'. "
            f"Got {block!r:.80}."
        )
        raise ConfigError(msg)
    return parse_pose_sampling(block)


def _positions(
    a: Mapping[str, Any], selection: PoseSelection
) -> tuple[tuple[tuple[float, ...], ...], tuple[Pose, ...]]:
    joints = () if a.get("joint_positions") is None else _joint_positions(a["joint_positions"])
    poses = () if a.get("poses") is None else _poses(a["poses"])
    if selection is PoseSelection.MANUAL and not joints and not poses:
        given = a.get("joint_positions") is None and a.get("poses") is None
        msg = (
            "Must provide either joint_positions or poses attribute (or set "
            f"pose_selection='auto'). Got {'none' if given else 'empty lists'}."
        )
        raise ConfigError(msg)
    return joints, poses


def _choices(a: Mapping[str, Any]) -> tuple[Setup, Method, Solver, BundleOptions]:
    """`calibration_type`, `method`, `solver` and the bundle options (in the module's order)."""
    calib = a.get("calibration_type")
    if calib is None:
        name = "calibration_type"
        raise missing(name, expected="'eye-in-hand' or 'eye-to-hand'")
    if calib not in CALIBRATION_TYPES:
        msg = (
            f"{calib} is not an available calibration. Expected one of "
            f"{list(CALIBRATION_TYPES)} for 'calibration_type', got {calib!r}."
        )
        raise ConfigError(msg)
    method = a.get("method")
    if method not in METHODS:
        msg = (
            f"{method} is not an available method for calibration. Expected one of "
            f"{list(METHODS)} for 'method', got {method!r}."
        )
        raise ConfigError(msg)
    solver = a.get("solver", Solver.OPENCV.value)
    if solver not in SOLVERS:
        msg = f"'{solver}' is not a valid solver; must be one of {SOLVERS}."
        raise ConfigError(msg)
    try:
        bundle = bundle_options_from_values(a, name=lambda key: f"'{key}'")
    except InvalidInputError as err:
        raise ConfigError(str(err)) from None
    return Setup(calib), Method.parse(method), Solver(solver), bundle


def _motion(a: Mapping[str, Any], selection: PoseSelection) -> tuple[str | None, bool]:
    motion = optional_string(a, "motion", what="the motion service's name")
    use_motion = boolean(a, "use_motion_service_for_poses", default=False)
    if use_motion and motion is None:
        msg = (
            "'use_motion_service_for_poses' is set to true but 'motion' is not configured. "
            "Either set 'use_motion_service_for_poses' to false or provide a 'motion' "
            "service name."
        )
        raise ConfigError(msg)
    if selection is PoseSelection.AUTO and motion is None:
        msg = (
            "'pose_selection=\"auto\"' requires a 'motion' service for reachability "
            "validation. Got no 'motion'."
        )
        raise ConfigError(msg)
    return motion, use_motion


def _timing(a: Mapping[str, Any]) -> tuple[float, int, float]:
    sleep = number(a, "sleep_seconds", default=DEFAULT_SLEEP_SECONDS, minimum=0.0, unit="seconds")
    retries = integer(
        a,
        "camera_retry_attempts",
        default=DEFAULT_CAMERA_RETRY_ATTEMPTS,
        minimum=1,
        what="tries per pose",
    )
    retry_sleep = number(
        a,
        "camera_retry_sleep_seconds",
        default=DEFAULT_CAMERA_RETRY_SLEEP_SECONDS,
        minimum=0.0,
        unit="seconds",
    )
    return sleep, retries, retry_sleep


@dataclass(frozen=True, slots=True, kw_only=True)
class HandEyeConfig(AdapterConfig):
    """`handeye:calibration:hand_eye_calibration` attributes.

    Attributes:
        arm_name: The arm component.
        pose_tracker: The pose tracker (a handeye chessboard/ChArUco tracker gives corners).
        calibration_type: Eye-in-hand or eye-to-hand.
        method: The closed-form method (result of `opencv`, start of the refining solvers).
        solver: `opencv`, `hybrid`, `reprojection` or `bundle`.
        bundle: The bundle options, from the attributes `robot_noise_mm`, `robot_noise_deg`,
            `pixel_noise_px`, `refine_intrinsics`, `keep_outliers` (the CLI's options,
            `handeye.io.options`).
        pose_selection: `manual` (configured positions) or `auto` (sampled poses).
        joint_positions: Joint-space positions, radians (manual mode).
        poses: Cartesian flange poses in the arm's base frame (manual mode; win over joints).
        pose_sampling: The sampler configuration (auto mode).
        pose_sampling_block: The `pose_sampling` block as given (mm, degrees), for records.
        motion: The motion service, if any.
        sleep_seconds: Settling time after each move, seconds.
        body_name: Tracked body to use (pose trackers that report several).
        use_motion_service_for_poses: Read the achieved pose with `motion.get_pose`.
        camera_retry_attempts: Tries of each observation before a pose is skipped.
        camera_retry_sleep_seconds: Wait between those tries, seconds.
        attributes: The attributes as given (plain JSON), recorded in session folders.
    """

    arm_name: str
    pose_tracker: str
    calibration_type: Setup
    method: Method
    solver: Solver
    bundle: BundleOptions
    pose_selection: PoseSelection
    joint_positions: tuple[tuple[float, ...], ...]
    poses: tuple[Pose, ...]
    pose_sampling: PoseSamplingConfig | None
    pose_sampling_block: Mapping[str, Any] | None
    motion: str | None
    sleep_seconds: float
    body_name: str | None
    use_motion_service_for_poses: bool
    camera_retry_attempts: int
    camera_retry_sleep_seconds: float
    attributes: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> HandEyeConfig:
        """Parse the hand-eye service's attributes (checks in the reference module's order)."""
        a = attributes
        arm = string(a, "arm_name", what="the arm component's name")
        selection = _pose_selection(a)
        sampling = _sampling(a, selection)
        joints, poses = _positions(a, selection)
        tracker = string(a, "pose_tracker", what="the pose tracker component's name")
        setup, method, solver, bundle = _choices(a)
        body = a.get("body_name")
        if body is not None and not isinstance(body, str):
            msg = f"'body_name' must be a string, got {type(body)} ({body!r})"
            raise ConfigError(msg)
        motion, use_motion = _motion(a, selection)
        sleep, retries, retry_sleep = _timing(a)
        block = a.get("pose_sampling")
        return cls(
            arm_name=arm,
            pose_tracker=tracker,
            calibration_type=setup,
            method=method,
            solver=solver,
            bundle=bundle,
            pose_selection=selection,
            joint_positions=joints,
            poses=poses,
            pose_sampling=sampling,
            pose_sampling_block=dict(block) if isinstance(block, Mapping) else None,
            motion=motion,
            sleep_seconds=sleep,
            body_name=body,
            use_motion_service_for_poses=use_motion,
            camera_retry_attempts=retries,
            camera_retry_sleep_seconds=retry_sleep,
            attributes=MappingProxyType(copy.deepcopy(dict(a))),
        )

    def seeded(self) -> HandEyeConfig:
        """This configuration with a fixed `pose_sampling.seed` (auto mode without one).

        A session records the seeded attributes, so that a resumed run samples the same plan.
        """
        if self.pose_sampling is None or self.pose_sampling.seed is not None:
            return self
        attrs = copy.deepcopy(dict(self.attributes))
        attrs["pose_sampling"] = {**attrs["pose_sampling"], "seed": secrets.randbelow(2**31)}
        return HandEyeConfig.from_attributes(attrs)

    def dependencies(self) -> tuple[list[str], list[str]]:
        """Required: the arm and the pose tracker; optional: the motion service."""
        return [self.arm_name, self.pose_tracker], [self.motion] if self.motion else []

    @property
    def calibration_options(self) -> CalibrationOptions:
        """What `run_calibration` solves with (the same options as `handeye solve`)."""
        return CalibrationOptions(solver=self.solver, method=self.method, bundle=self.bundle)

    @property
    def capture_settings(self) -> CaptureSettings:
        """Settling and camera retries of the capture engine."""
        return CaptureSettings(
            settle_s=self.sleep_seconds,
            camera_retries=self.camera_retry_attempts - 1,
            retry_sleep_s=self.camera_retry_sleep_seconds,
        )

    @property
    def method_name(self) -> str:
        """The OpenCV constant name of `method`, as configured."""
        return self.method.opencv_name

    @property
    def body_names(self) -> list[str]:
        """`[body_name]` or `[]` (all bodies), as passed to `get_poses`."""
        return [self.body_name] if self.body_name else []

    @property
    def positions(self) -> tuple[PlanEntry, ...]:
        """Manual-mode positions: the poses if configured, else the joint positions."""
        if self.poses:
            return self.poses
        return tuple(JointTarget(joints) for joints in self.joint_positions)

    def plan(self) -> Iterable[PlanEntry]:
        """The plan: the manual positions, or the seeded sampler's draws (auto)."""
        if self.pose_sampling is not None:
            return sampled_plan(self.pose_sampling)
        return self.positions

    @property
    def n_poses(self) -> int:
        """Frames wanted: every manual position, or `pose_sampling.n_poses`."""
        if self.pose_sampling is not None:
            return self.pose_sampling.n_poses
        return len(self.positions)

    @property
    def max_attempts(self) -> int:
        """Plan entries to try: every manual position, or `pose_sampling.max_attempts`."""
        if self.pose_sampling is not None:
            return self.pose_sampling.max_attempts
        return len(self.positions)


# ---- session folders ---------------------------------------------------------------------

SESSION_BACKEND = "viam"
"""`meta.backend` of a session captured on a Viam machine (by the module or by the CLI)."""

SESSION_META_VERSION = 1


def session_meta(attributes: Mapping[str, Any], *, address: str | None) -> dict[str, Any]:
    """The `session.json` meta block that re-creates a Viam capture (never an API key).

    Args:
        attributes: The hand-eye attributes (plus a CONFIG.json's image source), as given.
        address: The machine address the CLI connected to (None: the module's own machine).
    """
    from handeye.files import jsonable

    block = {"version": SESSION_META_VERSION, "config": jsonable(attributes), "address": address}
    return {"backend": SESSION_BACKEND, SESSION_BACKEND: block}


def attributes_from_session_meta(meta: Mapping[str, Any], *, where: str) -> dict[str, Any]:
    """The attributes a Viam session recorded (`session_meta`'s inverse).

    Raises:
        InvalidInputError: If the block is missing or of another version.
    """
    block = meta.get(SESSION_BACKEND)
    if not isinstance(block, Mapping) or block.get("version") != SESSION_META_VERSION:
        msg = (
            f"{where}: meta.viam: expected a Viam block of version {SESSION_META_VERSION}, "
            f"got {block!r:.80}"
        )
        raise InvalidInputError(msg)
    config = block.get("config")
    if not isinstance(config, Mapping):
        msg = f"{where}: meta.viam.config: expected the attributes, got {config!r:.80}"
        raise InvalidInputError(msg)
    return copy.deepcopy(dict(config))


__all__ = [
    "CALIBRATION_TYPES",
    "DEFAULT_CAMERA_RETRY_ATTEMPTS",
    "DEFAULT_CAMERA_RETRY_SLEEP_SECONDS",
    "DEFAULT_CHARUCO_DICTIONARY",
    "DEFAULT_SLEEP_SECONDS",
    "METHODS",
    "POSE_SELECTIONS",
    "SESSION_BACKEND",
    "SESSION_META_VERSION",
    "SOLVERS",
    "AdapterConfig",
    "CameraCalibrationConfig",
    "CharucoConfig",
    "ChessboardConfig",
    "HandEyeConfig",
    "PoseSelection",
    "TrackerConfig",
    "attributes_from_session_meta",
    "session_meta",
]
