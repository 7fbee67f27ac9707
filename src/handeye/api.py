"""The Python facade for people who script: `handeye.calibrate(...)` and friends.

Example:
    >>> import handeye
    >>> result = handeye.calibrate(
    ...     base_T_flange=robot_poses,          # 4x4 matrices (metres) or Poses
    ...     images=image_paths,                 # paths or arrays
    ...     target="chessboard:9x6:0.025",
    ...     setup="eye-in-hand",
    ... )
    >>> result.flange_T_camera.as_matrix()
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from handeye.calibration import (
    Calibration,
    CalibrationOptions,
    Solver,
    calibrate_prepared,
    parse_method,
)
from handeye.calibration.prepare import ImageSource, prepare_frames
from handeye.camera import CameraModel
from handeye.choices import MethodFamily, Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality import MethodAgreement, RotationVariety, analyze_rotation_variety
from handeye.targets import Detection, Target, parse_target, target_from_dict


def _poses(values: Sequence[Any], name: str) -> list[Pose]:
    out = []
    for index, value in enumerate(values):
        if isinstance(value, Pose):
            out.append(value)
            continue
        try:
            out.append(Pose.from_matrix(np.asarray(value, dtype=np.float64)))
        except InvalidInputError as err:
            msg = f"{name}[{index}]: {err}"
            raise InvalidInputError(msg) from None
    return out


def _target(value: Target | str | Mapping[str, Any] | None) -> Target | None:
    if value is None or isinstance(value, Target):
        return value
    if isinstance(value, Mapping):
        return target_from_dict(value)
    return parse_target(str(value))


def _options(
    options: CalibrationOptions | None,
    *,
    solver: Solver | str | None,
    method: str | None,
    workers: int,
) -> CalibrationOptions:
    """The facade's options: `method` alone means that closed-form method's result."""
    if options is not None:
        if solver is not None or method is not None:
            msg = "options: give either options or solver/method, got both"
            raise InvalidInputError(msg)
        return options
    wanted = parse_method(method)
    if solver is None:
        if wanted is None:
            return CalibrationOptions(workers=workers)
        closed = Solver.ROBOT_WORLD if wanted.family is MethodFamily.ROBOT_WORLD else Solver.OPENCV
        return CalibrationOptions(solver=closed, method=wanted, workers=workers)
    return CalibrationOptions(solver=Solver.parse(solver), method=wanted, workers=workers)


def calibrate(
    *,
    base_T_flange: Sequence[Any],
    images: Sequence[ImageSource] | None = None,
    corners: Sequence[Detection] | None = None,
    camera_T_target: Sequence[Any] | None = None,
    target: Target | str | Mapping[str, Any] | None = None,
    setup: Setup | str = Setup.EYE_IN_HAND,
    method: str | None = None,
    solver: Solver | str | None = None,
    options: CalibrationOptions | None = None,
    camera: CameraModel | None = None,
    workers: int = 2,
) -> Calibration:
    """Calibrate from robot poses plus images (or corners, or tracker poses).

    Args:
        base_T_flange: Flange pose in the robot base per frame: Pose or 4x4 (metres).
        images: One image per frame (path or array); or give `corners` or `camera_T_target`.
        corners: Pre-detected corners per frame.
        camera_T_target: Target pose in the camera per frame (pose-only, from a tracker).
        target: Target object, data set target dict or short form ("chessboard:9x6:0.025").
        setup: "eye-in-hand" or "eye-to-hand".
        method: A closed-form method name ("PARK", ...): without `solver`, its result is
            returned (solver `opencv`, or `robot-world` for SHAH and LI); with a refining
            `solver` it is that solver's start. None or "all": the most central of all methods.
        solver: Which estimate becomes the result; None: "bundle" (pixel and robot noise
            modelled, outlier frames rejected, covariance reported) unless `method` names a
            closed-form method.
        options: Full calibration options (instead of `solver` and `method`).
        camera: Known intrinsics; calibrated from the same images when None.
        workers: Detection threads.

    Returns:
        A frozen `Calibration`: `.flange_T_camera` / `.base_T_camera`, `.target_pose`,
        `.camera`, `.reprojection_rmse_px`, `.consistency`, `.frames`, `.agreement`, ...

    Raises:
        InvalidInputError: Malformed inputs, or too few usable frames.
        DegenerateMotionError: Motions that do not constrain the mount.
        SolverError: If no method produces a result.
    """
    options = _options(options, solver=solver, method=method, workers=workers)
    poses = _poses(base_T_flange, "base_T_flange")
    tracker = None if camera_T_target is None else _poses(camera_T_target, "camera_T_target")
    prepared = prepare_frames(
        setup=Setup.parse(setup),
        target=_target(target),
        camera=camera,
        base_T_flange=poses,
        images=images,
        corners=corners,
        poses=tracker,
        workers=options.workers,
    )
    return calibrate_prepared(prepared, options)


def compare_methods(**kwargs: Any) -> MethodAgreement:
    """Run every closed-form method (same arguments as `calibrate`) and return their spread."""
    kwargs["method"] = "all"
    kwargs.setdefault("solver", Solver.OPENCV)  # the agreement needs the closed forms only
    return calibrate(**kwargs).agreement


def rotation_variety(
    base_T_flange: Sequence[Any], *, setup: Setup | str = Setup.EYE_IN_HAND
) -> RotationVariety:
    """Spread of the relative motion axes (`axis_span_ratio` near 0: coplanar motions)."""
    return analyze_rotation_variety(
        _poses(base_T_flange, "base_T_flange"), setup=Setup.parse(setup)
    )


__all__ = ["calibrate", "compare_methods", "rotation_variety"]
