"""The result of a calibration: `Calibration`, frozen, with the quality measures `assess` adds.

The result names which number is the result: `solver` made `mount`; `method` is the
closed-form method that is the result of a closed-form solver and only the start of a refining
one (`start_method`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import overload

import numpy as np

from handeye._types import FloatArray
from handeye.calibration.doctor import Examination, Finding, Level
from handeye.calibration.options import CalibrationOptions, Solver
from handeye.calibration.prepare import FrameStatus, PreparedFrames
from handeye.camera import CameraModel
from handeye.choices import Method, Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality import (
    DiversityReport,
    MethodAgreement,
    PoseResiduals,
    RotationVariety,
    TargetConsistency,
)
from handeye.solvers import MethodComparison
from handeye.solvers.bundle import BundleResult, Unobservable
from handeye.solvers.motion import MotionClassification
from handeye.solvers.refine import RefinementResult
from handeye.solvers.time_offset import TimeOffset

logger = logging.getLogger(__name__)


class _SetupNamed:
    """`mount` or `target_pose` under the name its setup gives it (`flange_T_camera`, ...).

    Reading the other setup's name (`base_T_camera` of an eye-in-hand calibration) raises.
    """

    def __init__(self, setup: Setup, field: str) -> None:
        self.setup = setup
        self.field = field
        self.name = field
        what = "camera" if field == "mount" else "target"
        self.__doc__ = f"The {what} pose of an {setup.value} calibration (`.{field}`)."

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> _SetupNamed: ...

    @overload
    def __get__(self, obj: Calibration, owner: type | None = None) -> Pose: ...

    def __get__(self, obj: Calibration | None, owner: type | None = None) -> Pose | _SetupNamed:
        if obj is None:
            return self
        if obj.setup is not self.setup:
            msg = (
                f"{self.name}: not defined for an {obj.setup.value} calibration "
                "(use .mount / .target_pose)"
            )
            raise InvalidInputError(msg)
        pose: Pose = getattr(obj, self.field)
        return pose


@dataclass(frozen=True, slots=True, kw_only=True)
class Calibration:
    """The result of one calibration run.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        solver: The solver whose estimate is `mount` (the result).
        method: The closed-form method: the result of `opencv` / `robot-world`, the start of
            a refining solver (see `start_method`).
        mount: `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).
        target_pose: `base_T_target` (eye-in-hand) or `flange_T_target` (eye-to-hand).
        options: The options it ran with.
        camera: The camera model used (given or calibrated).
        prepared: The solver inputs and per-frame status from the pipeline.
        comparison: Every closed-form method's outcome.
        agreement: Spread of the closed-form methods.
        residuals: Per-frame target-pose consistency with this result.
        diversity: Pose-set diagnostics of the used robot poses.
        variety: Spread of the relative rotation axes.
        consistency: Largest deviations of the per-frame target pose estimates.
        frames: Status of every input frame.
        reprojection_rmse_px: Corner RMSE predicted through the chain, pixels (None: pose-only).
        per_frame_rmse_px: The same per used frame.
        covariance: 6x6 covariance of the mount, (rotation rad about the parent frame's axes,
            translation m), from the fitted model's information matrix; None when the solver
            does not model its noise (closed forms).
        refinement: Solver-specific diagnostics (None for closed-form solvers).
        warnings: Everything worth a look, in plain words.
        verdict: One line a user can act on, starting with its level (`GOOD:`, `CHECK:`,
            `FAIL:`).
        level: GOOD, CHECK or FAIL (`handeye.calibration.doctor.Level`; thresholds in the
            verdict functions and the doctor's module docstring).
        examination: What the doctor found before the solve (None: not examined); see
            `diagnosis`, `target_scale`, `target_scale_std`.
        time_offset: The estimated camera-minus-robot clock offset (None: not estimated).
    """

    setup: Setup
    solver: Solver
    method: Method | None
    options: CalibrationOptions
    mount: Pose
    target_pose: Pose
    camera: CameraModel | None
    prepared: PreparedFrames
    comparison: MethodComparison
    agreement: MethodAgreement
    residuals: PoseResiduals
    diversity: DiversityReport
    variety: RotationVariety
    consistency: TargetConsistency
    frames: tuple[FrameStatus, ...]
    reprojection_rmse_px: float | None
    per_frame_rmse_px: tuple[float | None, ...]
    covariance: FloatArray | None = None
    refinement: BundleResult | RefinementResult | None = None
    warnings: tuple[str, ...] = ()
    verdict: str = ""
    level: Level = Level.CHECK
    examination: Examination | None = None
    time_offset: TimeOffset | None = None

    @property
    def bundle(self) -> BundleResult | None:
        """The bundle adjustment's result (None for other solvers)."""
        return self.refinement if isinstance(self.refinement, BundleResult) else None

    @property
    def motion(self) -> MotionClassification | None:
        """The motion class of the solved frames (computed once, with the frames)."""
        return self.prepared.motion

    @property
    def unobservable(self) -> tuple[Unobservable, ...]:
        """The mount and target-pose parameters the data leave open (the bundle's gauge)."""
        return () if self.bundle is None else tuple(self.bundle.unobservable)

    @property
    def determined(self) -> tuple[bool, ...] | None:
        """Per mount axis (rx, ry, rz, tx, ty, tz): whether the data determined it.

        None without a covariance. An undetermined axis has no std and its value is the
        prior's or the start's, not a measurement: consumers must not hand it on as one.
        """
        std = self._std()
        return None if std is None else tuple(bool(np.isfinite(v)) for v in std)

    @property
    def diagnosis(self) -> tuple[Finding, ...]:
        """The doctor's findings (codes, messages, fixes)."""
        return () if self.examination is None else self.examination.findings

    @property
    def target_scale(self) -> float | None:
        """The target's size measured against the robot's metres (1: as given), or None."""
        return None if self.examination is None else self.examination.scale

    @property
    def target_scale_std(self) -> float | None:
        """The standard deviation of `target_scale`."""
        return None if self.examination is None else self.examination.scale_std

    @property
    def start_method(self) -> Method | None:
        """The closed-form method a refining solver started from (None for closed forms)."""
        return self.method if self.solver.refines else None

    @property
    def result_label(self) -> str:
        """What made `mount`, e.g. `bundle` or `PARK (opencv)`."""
        if self.solver.refines or self.method is None:
            return self.solver.value
        return f"{self.method.value} ({self.solver.value})"

    def _std(self) -> FloatArray | None:
        """Per-axis 1-sigma (rotation, translation), NaN where the data leave the axis open."""
        if self.covariance is None:
            return None
        std = np.sqrt(np.diag(np.asarray(self.covariance, dtype=np.float64)))
        ref = self.bundle
        if ref is not None:  # its gauge holds an open axis: no measured std
            open_ = ~np.isfinite(np.concatenate([ref.std_rot_rad, ref.std_trans_m]))
            std = np.where(open_, np.nan, std)
        return np.asarray(std, dtype=np.float64)

    @property
    def std_rotation_rad(self) -> FloatArray | None:
        """Standard deviation of the mount rotation about each parent axis (3,), or None.

        NaN about an axis the data leave open (`BundleResult.unobservable`).
        """
        std = self._std()
        return None if std is None else std[:3]

    @property
    def std_translation_m(self) -> FloatArray | None:
        """Standard deviation of the mount translation along each parent axis (3,), or None.

        NaN along an axis the data leave open (`BundleResult.unobservable`).
        """
        std = self._std()
        return None if std is None else std[3:]

    flange_T_camera = _SetupNamed(Setup.EYE_IN_HAND, "mount")
    base_T_target = _SetupNamed(Setup.EYE_IN_HAND, "target_pose")
    base_T_camera = _SetupNamed(Setup.EYE_TO_HAND, "mount")
    flange_T_target = _SetupNamed(Setup.EYE_TO_HAND, "target_pose")


__all__ = [
    "Calibration",
]
