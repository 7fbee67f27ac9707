"""The values the bundle adjustment's stages pass on: the validated problem and the progress.

`prepare_problem` checks the inputs once and finds the starting poses; every stage then takes a
`Progress` and returns a new one (`dataclasses.replace`), so a stage's effect is its return
value. Frames are numbered as in the input (`Problem`) or as rows of the current fit
(`Progress.active[row]` is the input index of row `row`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from handeye.camera import CameraModel
from handeye.choices import KinematicsMode, Setup
from handeye.errors import InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel
from handeye.solvers.bundle._gauge import gauge_open_directions, resolve_priors
from handeye.solvers.bundle._model import (
    KinematicData,
    ModelData,
    ModelState,
    build_data,
    kinematic_data,
)
from handeye.solvers.bundle._noise import NoiseFit
from handeye.solvers.bundle._robust import FrameTests
from handeye.solvers.bundle._types import (
    BundleOptions,
    FrameReason,
    KinematicSelection,
    ModelSelection,
    RobotModel,
    Unobservable,
)
from handeye.solvers.chain import (
    consensus_pose,
    require_equal_lengths,
    require_frames,
    target_poses,
)
from handeye.solvers.motion import MotionClass, classify_motion
from handeye.solvers.pnp import MIN_PNP_CORNERS, pnp_pose
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Problem:
    """The validated inputs of one solve.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        options: Noise levels and algorithm switches.
        data_all: Observations of every input frame.
        empty: Frames whose detection has no corners (never used).
        usable: All other frames, ascending.
        pnp: `camera_T_target` of the usable frames where known (pose-only observation, given,
            or PnP of the corners).
        init_mount: Starting mount X.
        init_target: Starting target pose Y.
        warnings: What the inputs made the solve leave out (unusable joints), and the
            parameters the data leave open.
        motion_class: What the robot's rotations determine.
        unobservable: The parameters the data leave open (held by gauges in `data_all`).
    """

    setup: Setup
    options: BundleOptions
    data_all: ModelData
    empty: tuple[int, ...]
    usable: tuple[int, ...]
    pnp: Mapping[int, Pose]
    init_mount: Pose
    init_target: Pose
    warnings: tuple[str, ...] = ()
    motion_class: MotionClass = MotionClass.SIX_DOF
    unobservable: tuple[Unobservable, ...] = ()

    @property
    def has_pixels(self) -> bool:
        """Whether any frame has corners."""
        return self.data_all.n_corners > 0

    @property
    def pose_only(self) -> bool:
        """Whether any frame is a pose-only observation."""
        return self.data_all.n_poses > 0


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Rejection:
    """A frame left out: why, and the tests that decided (row `row` of `tests`)."""

    reason: FrameReason
    tests: FrameTests
    row: int


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Progress:
    """The solve after a stage.

    Attributes:
        problem: The inputs.
        fit: The current fit of the active frames.
        active: Input index of every row of the fit.
        estimated: Noise levels estimated from the data (reported in the result).
        rejected: Frames rejected so far, in rejection order.
        suspects: Frames still failing when the rejection cap was reached, with the reason.
        last_tests: Frame tests of the final outlier check (None when it did not run).
        fixed_fit: The fit with the given intrinsics while refined ones are on trial.
        intrinsics_refined: Whether the fit refines the intrinsics.
        selection: Evidence of the robot-noise model choice (None: not cross-validated).
        robot_model: The robot-noise model of the fit.
        kinematics: Evidence of the kinematic-set choice (None: no joints).
        warnings: Degraded-result notes so far.
    """

    problem: Problem
    fit: NoiseFit
    active: tuple[int, ...]
    estimated: frozenset[str]
    rejected: Mapping[int, Rejection] = field(default_factory=dict)
    suspects: tuple[tuple[int, FrameReason], ...] = ()
    last_tests: FrameTests | None = None
    fixed_fit: NoiseFit | None = None
    intrinsics_refined: bool = False
    selection: ModelSelection | None = None
    robot_model: RobotModel = RobotModel.GIVEN
    kinematics: KinematicSelection | None = None
    warnings: tuple[str, ...] = ()

    @property
    def pnp_local(self) -> dict[int, Pose]:
        """PnP poses by row of the fit."""
        pnp = self.problem.pnp
        return {k: pnp[i] for k, i in enumerate(self.active) if i in pnp}

    @property
    def robot_estimated(self) -> frozenset[str]:
        """The robot noise levels among `estimated`."""
        return frozenset(name for name in self.estimated if name.startswith("robot"))

    def warned(self, message: str) -> Progress:
        """The same progress with one more warning."""
        return dataclasses.replace(self, warnings=(*self.warnings, message))

    def without(self, row: int, reason: FrameReason, tests: FrameTests) -> Progress:
        """Reject the frame of fit row `row` (its correction dropped, the others kept)."""
        frame = self.active[row]
        logger.info(
            "rejecting frame %d (%s): m^2 = %.1f",
            frame,
            reason.value,
            float(tests.mahalanobis_sq[row]),
        )
        keep = [k for k in range(len(self.active)) if k != row]
        active = tuple(self.active[k] for k in keep)
        fit = dataclasses.replace(
            self.fit,
            data=self.problem.data_all.subset(list(active)),
            state=self.fit.state.with_delta(self.fit.state.delta[keep]),
        )
        rejected = {**self.rejected, frame: Rejection(reason=reason, tests=tests, row=row)}
        return dataclasses.replace(self, fit=fit, active=active, rejected=rejected)


def _pnp_poses(
    camera: CameraModel,
    observations: Sequence[Detection | Pose],
    camera_T_target: Sequence[Pose | None] | None,
    frames: Sequence[int],
) -> dict[int, Pose]:
    """`camera_T_target` of the frames where known: pose-only, given, or PnP of the corners."""
    pnp: dict[int, Pose] = {}
    for i in frames:
        obs = observations[i]
        known = camera_T_target[i] if camera_T_target is not None else None
        if isinstance(obs, Pose):
            pnp[i] = obs
        elif known is not None:
            pnp[i] = known
        elif isinstance(obs, Detection) and len(obs) >= MIN_PNP_CORNERS:
            try:
                pnp[i] = pnp_pose(camera, obs)
            except SolverError as err:
                logger.info("frame %d: %s", i, err)
    return pnp


def _check_inputs(
    base_T_flange: Sequence[Pose],
    observations: Sequence[Detection | Pose],
    camera_T_target: Sequence[Pose | None] | None,
    poses: Mapping[str, Pose | None],
) -> None:
    """Refuse mismatched lengths and starting poses that are not poses."""
    require_equal_lengths(base_T_flange, observations, other_name="observations")
    if camera_T_target is not None and len(camera_T_target) != len(observations):
        msg = (
            f"camera_T_target: expected one pose (or None) per frame ({len(observations)}), "
            f"got {len(camera_T_target)}"
        )
        raise InvalidInputError(msg)
    for name, value in poses.items():
        if value is not None and not isinstance(value, Pose):
            msg = f"{name}: expected a Pose, got {type(value).__name__}"
            raise InvalidInputError(msg)


def prepare_problem(
    *,
    setup: Setup | str,
    base_T_flange: Sequence[Pose],
    observations: Sequence[Detection | Pose],
    camera: CameraModel,
    init_mount: Pose,
    init_target: Pose | None,
    camera_T_target: Sequence[Pose | None] | None,
    options: BundleOptions,
    robot: ArmModel | None = None,
    joints_rad: Sequence[Sequence[float] | None] | None = None,
) -> Problem:
    """Validate the inputs of `solve_bundle`, find the PnP poses and the starting target pose.

    Joint positions for every frame and an arm model make the kinematic corrections available
    to the fit; with some frames' joints missing they are not used (logged).

    Raises:
        InvalidInputError: If the inputs are malformed.
        DegenerateMotionError: Fewer than `MIN_FRAMES` usable frames. Pure translations and
            rotations about one axis are solved: what they leave open is held by gauges and
            named in `Problem.unobservable`.
    """
    setup = Setup.parse(setup)
    _check_inputs(
        base_T_flange,
        observations,
        camera_T_target,
        {"init_mount": init_mount, "init_target": init_target},
    )
    kin, kin_warning = _usable_kinematics(robot, joints_rad, base_T_flange, options)
    data_all = dataclasses.replace(
        build_data(setup, base_T_flange, observations, camera, kin),
        target_scale_std=options.target_scale_std,
    )
    empty = tuple(
        i for i, obs in enumerate(observations) if isinstance(obs, Detection) and len(obs) == 0
    )
    usable = tuple(i for i in range(len(observations)) if i not in set(empty))
    require_frames(
        len(usable),
        what="frames with corners or poses",
        context="bundle adjustment",
        hint="add views rotated about two non-parallel axes",
    )
    motion = classify_motion(setup, [base_T_flange[i] for i in usable])
    if motion.motion_class.degenerate and data_all.kin is not None:
        kin_warning = (
            f"kinematics not calibrated: {motion.motion_class.value} motions leave part of the "
            "mount open, and the DH corrections are not identifiable from them"
        )
        logger.warning(kin_warning)
        data_all = dataclasses.replace(data_all, kin=None)
    pnp = _pnp_poses(camera, observations, camera_T_target, usable)
    if init_target is None:
        keys = sorted(pnp)
        if len(keys) < 1:
            msg = "bundle adjustment: expected init_target or frames with a PnP pose, got neither"
            raise InvalidInputError(msg)
        init_target = consensus_pose(
            target_poses(
                setup, [base_T_flange[i] for i in keys], [pnp[i] for i in keys], init_mount
            )
        )
    priors = resolve_priors(setup, options.priors)
    unobservable: tuple[Unobservable, ...] = ()
    if motion.motion_class.degenerate:
        start = ModelState.from_poses(init_mount, init_target, data_all.n_frames)
        gauges, unobservable = gauge_open_directions(
            setup, data_all.subset(list(usable)), start, priors, motion
        )
        priors = (*priors, *gauges)
    warnings = [kin_warning] if kin_warning else []
    warnings += [
        f"{u.parameter} is not determined by the data ({motion.motion_class.value} motion); "
        f"fix: {u.fix}"
        for u in unobservable
    ]
    return Problem(
        setup=setup,
        options=options,
        data_all=dataclasses.replace(data_all, priors=priors),
        empty=empty,
        usable=usable,
        pnp=pnp,
        init_mount=init_mount,
        init_target=init_target,
        warnings=tuple(warnings),
        motion_class=motion.motion_class,
        unobservable=unobservable,
    )


TOOL_MAX_SPREAD_M = 1e-4
"""Largest deviation (metres) of a frame's `FK_nom(q_i)^-1 base_T_flange_i` from the frames'
medoid: the reported pose is the nominal model applied to the reported joints, up to one
constant tool. Most frames beyond it mean another arm model, another joint order or a
controller with its own calibrated kinematics (the joints are then not used); a few, a pose and
joints read at different instants (warned; the outlier tests judge those frames)."""

TOOL_MAX_SPREAD_RAD = 1e-3
"""The same for rotation, radians."""


def _usable_kinematics(
    robot: ArmModel | None,
    joints_rad: Sequence[Sequence[float] | None] | None,
    base_T_flange: Sequence[Pose],
    options: BundleOptions,
) -> tuple[KinematicData | None, str]:
    """The frames' joints for kinematic calibration (None: not usable) and a warning why not."""
    if robot is None or joints_rad is None or options.kinematics is KinematicsMode.NONE:
        return None, ""
    missing = sum(j is None for j in joints_rad)
    if missing:
        msg = (
            f"kinematics not calibrated: {missing} of {len(joints_rad)} frames have no "
            "joints_rad (kinematic calibration needs every frame's joints)"
        )
        logger.warning(msg)
        return None, msg
    kin = kinematic_data(robot, [j for j in joints_rad if j is not None], base_T_flange)
    trans, rot = kin.tool_deviations()
    off = np.flatnonzero((trans > TOOL_MAX_SPREAD_M) | (rot > TOOL_MAX_SPREAD_RAD))
    if 2 * len(off) > len(trans):
        msg = (
            f"kinematics not calibrated: base_T_flange is not the {robot.name} model applied to "
            f"joints_rad in {len(off)} of {len(trans)} frames (their tool differs from the "
            f"others' by up to {1e3 * float(trans.max()):.1f} mm / "
            f"{math.degrees(float(rot.max())):.2f} deg, expected <= "
            f"{1e3 * TOOL_MAX_SPREAD_M:g} mm / {math.degrees(TOOL_MAX_SPREAD_RAD):.2f} deg); "
            "check the robot model and the joint order, or give the controller's own calibrated "
            "kinematics as the data set's robot.dh"
        )
        logger.warning(msg)
        return None, msg
    if len(off):
        shown = ", ".join(str(int(i)) for i in off[:10])
        msg = (
            f"frames {shown}: base_T_flange disagrees with the {robot.name} model applied to "
            f"joints_rad by up to {1e3 * float(trans[off].max()):.2f} mm / "
            f"{math.degrees(float(rot[off].max())):.3f} deg (pose and joints read at different "
            "instants?); the outlier tests judge them"
        )
        logger.warning(msg)
        return kin, msg
    return kin, ""


__all__ = ["Problem", "Progress", "Rejection", "prepare_problem"]
