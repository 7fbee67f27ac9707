"""The hand-eye service's attributes (`handeye:calibration:hand_eye_calibration`) and sessions.

`HandEyeConfig.from_attributes` checks the attributes in the reference module's order with its
messages; the configuration also gives the capture engine's plan and settings (shared by the
module's `run_calibration` and `handeye calibrate --viam`, which takes the same attributes).
`session_meta` is what a Viam session folder records to be continued.
"""

from __future__ import annotations

import copy
import dataclasses
import secrets
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Any

from handeye.calibration import CalibrationOptions, Solver
from handeye.choices import KinematicsMode, Method, Setup
from handeye.errors import ConfigError, HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.io.options import bundle_options_from_values, priors_from_values
from handeye.io.viam import check_millimetres, parse_pose_sampling
from handeye.planning import PoseSamplingConfig, sampled_plan
from handeye.planning.advice import SigmaGoal, check_goal_value
from handeye.session import CaptureSettings, JointTarget, PlanEntry
from handeye.session.stopping import SigmaStopRule
from handeye.solvers.bundle import BundleOptions
from handeye.units import deg_from_rad, m_from_mm, mm_from_m, rad_from_deg
from handeye.viam.convert import pose_from_viam
from handeye.viam.module._attrs import (
    boolean,
    integer,
    is_number,
    missing,
    number,
    optional_string,
    string,
)
from handeye.viam.module.config import AdapterConfig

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


class PoseSelection(str, Enum):
    """The hand-eye service's `pose_selection` attribute."""

    MANUAL = "manual"
    AUTO = "auto"


SOLVERS = [s.value for s in (Solver.OPENCV, Solver.HYBRID, Solver.REPROJECTION, Solver.BUNDLE)]
"""The hand-eye service's `solver` values (the reference module's three, plus `bundle`)."""
POSE_SELECTIONS = [p.value for p in PoseSelection]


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
    try:
        check_millimetres([mm_from_m(float(v)) for p in out for v in p.translation], what="'poses'")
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
        priors_from_values(a.get("priors"), where="'priors'")  # the attribute's name in errors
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


def _robot_model(a: Mapping[str, Any]) -> str | None:
    """The optional `robot_model` attribute, a built-in arm name."""
    from handeye.kinematics import ArmName

    value = a.get("robot_model")
    if value is None:
        return None
    names = [n.value for n in ArmName]
    if value not in names:
        msg = f"'robot_model' must be one of {names}, got {value!r}"
        raise ConfigError(msg)
    return str(value)


STOP_WHEN_KEYS = {"sigma_mm": "mm", "sigma_deg": "deg"}
"""The `stop_when` keys and their units."""

STOP_WHEN_RANGE = {"sigma_mm": (0.001, 100.0), "sigma_deg": (0.0005, 10.0)}
"""Plausible 1-sigma goals of a mount, per `stop_when` key: (lowest, highest) in its unit.

Below the lowest no camera measures a mount (0.001 mm, 0.0005 deg); above the highest the goal
is reached by any data. A metre or radian value typed for millimetres or degrees falls outside
(0.1 mm written as 0.0001), and the capture would otherwise run to the end of the plan.
"""


def _stop_when_value(value: Mapping[str, Any], key: str) -> float | None:
    """One `stop_when` goal in its unit (None: not given), within `STOP_WHEN_RANGE`."""
    unit = STOP_WHEN_KEYS[key]
    name = f"'stop_when.{key}'"
    try:
        goal = check_goal_value(value.get(key), name=name)
    except InvalidInputError as err:
        msg = f"{err} ({unit})"
        raise ConfigError(msg) from None
    low, high = STOP_WHEN_RANGE[key]
    if goal is None or low <= goal <= high:
        return goal
    msg = f"{name}: expected a 1-sigma goal from {low:g} to {high:g} {unit}, got {goal:g} {unit}"
    if goal < low:  # the SI value typed for the edge unit
        si_unit, edge = ("m", mm_from_m(goal)) if key == "sigma_mm" else ("rad", deg_from_rad(goal))
        msg += f" (in {'metres' if si_unit == 'm' else 'radians'}? {goal:g} {si_unit} is {edge:.3g} {unit})"
    raise ConfigError(msg)


def _stop_when(a: Mapping[str, Any]) -> SigmaGoal | None:
    """The optional `stop_when` attribute: `{"sigma_mm": 0.1, "sigma_deg": 0.01}` (either).

    Raises:
        ConfigError: Naming `stop_when` (and the key and unit) when it is not an object with
            one or both goals, or a goal is outside `STOP_WHEN_RANGE`.
    """
    value = a.get("stop_when")
    if value is None:
        return None
    if not isinstance(value, Mapping) or not set(value) <= set(STOP_WHEN_KEYS):
        msg = (
            "'stop_when' must be an object with 'sigma_mm' and/or 'sigma_deg' (the mount's "
            f"1-sigma goal in mm and deg), got {value!r}"
        )
        raise ConfigError(msg)
    mm = _stop_when_value(value, "sigma_mm")
    deg = _stop_when_value(value, "sigma_deg")
    if mm is None and deg is None:
        msg = (
            "'stop_when': expected 'sigma_mm' (mm) and/or 'sigma_deg' (deg), the mount's "
            f"1-sigma goal, got {dict(value)!r}"
        )
        raise ConfigError(msg)
    return SigmaGoal(
        translation_m=None if mm is None else m_from_mm(mm),
        rotation_rad=None if deg is None else rad_from_deg(deg),
    )


def _check_kinematics(solver: Solver, bundle: BundleOptions, robot_model: str | None) -> None:
    """Refuse a kinematic calibration that cannot run: it needs `bundle` and `robot_model`.

    Raises:
        ConfigError: If `kinematics` asks for corrections (`joint-offsets`, `dh`) without a
            `robot_model`, or with another solver than `bundle`.
    """
    mode = bundle.kinematics
    if mode in (KinematicsMode.AUTO, KinematicsMode.NONE):
        return
    if robot_model is None:
        from handeye.kinematics import ArmName

        msg = (
            f"'kinematics': {mode.value!r} calibrates the arm's kinematics from its joint "
            "positions, which needs the arm's model: set 'robot_model' (one of "
            f"{[n.value for n in ArmName]}) or 'kinematics': 'none'; got no 'robot_model'"
        )
        raise ConfigError(msg)
    if solver is not Solver.BUNDLE:
        msg = (
            f"'kinematics': {mode.value!r} is estimated by the 'bundle' solver, got solver "
            f"{solver.value!r} (set 'solver': 'bundle' or 'kinematics': 'none')"
        )
        raise ConfigError(msg)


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
        robot_model: The arm's built-in kinematic model (`ur5e`, `panda`, ...; attribute
            `robot_model`): captures then name it, and `bundle` calibrates the arm's
            kinematics from the recorded joint positions. None: not named.
        stop_when: The capture stops once the mount's 1-sigma meets this goal (attribute
            `stop_when`: `sigma_mm`, `sigma_deg`; the positions or `n_poses` then cap it).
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
    robot_model: str | None = None
    stop_when: SigmaGoal | None = None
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
        robot_model = _robot_model(a)
        _check_kinematics(solver, bundle, robot_model)
        stop_when = _stop_when(a)
        if stop_when is not None and solver is not Solver.BUNDLE:
            msg = (
                "'stop_when' needs a solver that reports a 1-sigma ('bundle'), got solver "
                f"{solver.value!r}"
            )
            raise ConfigError(msg)
        if sampling is not None and sampling.plan == "adaptive" and stop_when is None:
            msg = (
                "'pose_sampling.plan': 'adaptive' chooses each next pose towards a goal: set "
                "'stop_when' (sigma_mm and/or sigma_deg; handeye calibrate --viam's "
                "--until-sigma-mm/-deg or --until-error-mm then replace it), got none"
            )
            raise ConfigError(msg)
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
            robot_model=robot_model,
            stop_when=stop_when,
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

    def stop_rule(self) -> SigmaStopRule | None:
        """The capture's stopping rule (`stop_when`, solved with `calibration_options`)."""
        if self.stop_when is None:
            return None
        return SigmaStopRule(self.stop_when, self.calibration_options)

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
    "DEFAULT_SLEEP_SECONDS",
    "METHODS",
    "POSE_SELECTIONS",
    "SESSION_BACKEND",
    "SESSION_META_VERSION",
    "SOLVERS",
    "STOP_WHEN_KEYS",
    "STOP_WHEN_RANGE",
    "HandEyeConfig",
    "PoseSelection",
    "attributes_from_session_meta",
    "session_meta",
]
