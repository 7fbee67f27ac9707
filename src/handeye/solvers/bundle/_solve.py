"""`solve_bundle`: the bundle adjustment as a sequence of stages (`handeye.solvers.bundle`)."""

from __future__ import annotations

from collections.abc import Sequence

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel
from handeye.solvers.bundle._finish import finish
from handeye.solvers.bundle._kinematics import choose_kinematics, rechoose_kinematics
from handeye.solvers.bundle._problem import prepare_problem
from handeye.solvers.bundle._stages import (
    add_intrinsics,
    choose_robot_model,
    fit_variance_components,
    recheck_frames,
    robust_start,
    screen_frames,
)
from handeye.solvers.bundle._types import BundleOptions, BundleResult
from handeye.targets.base import Detection

DEFAULT_OPTIONS = BundleOptions()
"""Options used when none are given."""


def solve_bundle(
    *,
    setup: Setup | str,
    base_T_flange: Sequence[Pose],
    observations: Sequence[Detection | Pose],
    camera: CameraModel,
    init_mount: Pose,
    init_target: Pose | None = None,
    camera_T_target: Sequence[Pose | None] | None = None,
    options: BundleOptions = DEFAULT_OPTIONS,
    robot: ArmModel | None = None,
    joints_rad: Sequence[Sequence[float] | None] | None = None,
) -> BundleResult:
    """Solve the hand-eye calibration by bundle adjustment with robot-pose noise.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Measured flange poses, one per frame (metres).
        observations: Per frame either a `Detection` (corners) or a `Pose` (`camera_T_target`,
            pose-only frame).
        camera: Camera model (refined too with `options.refine_intrinsics`).
        init_mount: Starting mount X (e.g. a closed-form solution).
        init_target: Starting target pose Y; default the consensus of `G_i X C_i` over frames.
        camera_T_target: Per-frame PnP poses if already known (else computed for corner
            frames); used for the start and the free fits.
        options: Noise levels and algorithm switches.
        robot: The arm's nominal kinematic model (with `joints_rad`: kinematic calibration).
        joints_rad: Joint positions the controller reported, one per frame (None: unknown).

    Returns:
        The mount, target pose, covariance, noise levels, robot model and per-frame evidence.

    Raises:
        InvalidInputError: If the inputs are malformed.
        DegenerateMotionError: Fewer than 3 usable frames. Pure translations and rotations
            about one axis are solved: what they leave open is held by a gauge and named in
            `BundleResult.unobservable` (`._gauge`).
        SolverError: If the data do not constrain the mount.
    """
    problem = prepare_problem(
        setup=setup,
        base_T_flange=base_T_flange,
        observations=observations,
        camera=camera,
        init_mount=init_mount,
        init_target=init_target,
        camera_T_target=camera_T_target,
        options=options,
        robot=robot,
        joints_rad=joints_rad,
    )
    progress = robust_start(problem)
    progress = choose_kinematics(progress)
    progress = screen_frames(progress)
    progress = fit_variance_components(progress)
    progress = recheck_frames(progress)
    progress, again = rechoose_kinematics(progress)
    if again:
        progress = fit_variance_components(progress)
        progress = recheck_frames(progress)
    progress = add_intrinsics(progress)
    progress = choose_robot_model(progress)
    return finish(progress)


__all__ = ["DEFAULT_OPTIONS", "solve_bundle"]
