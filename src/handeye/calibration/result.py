"""The result of a calibration and the assess stage that fills in every quality measure.

`assess` takes the solve stage's `Fit` and adds what a user needs to trust it: per-frame
target residuals, pose diversity, rotation variety, reprojection through the robot chain,
warnings and a one-line verdict. The result names which number is the result: `solver` made
`mount`; `method` is the closed-form method that is the result of a closed-form solver and
only the start of a refining one (`start_method`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np

from handeye.calibration.doctor import Examination, Finding, Level, worst_level
from handeye.calibration.fit import Fit, robot_poses
from handeye.calibration.options import CalibrationOptions, Solver
from handeye.calibration.time_offset import TimeOffset
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.pipeline import FrameStatus, PreparedFrames
from handeye.quality import (
    DiversityReport,
    MethodAgreement,
    PoseResiduals,
    RotationVariety,
    TargetConsistency,
    analyze_rotation_variety,
    compute_pose_diversity,
    target_consistency,
    target_residuals,
)
from handeye.setup import Setup
from handeye.solvers import MethodComparison, chain_poses
from handeye.solvers.bundle import BundleResult
from handeye.solvers.results import Method
from handeye.targets import Detection

logger = logging.getLogger(__name__)

RECOMMENDED_FRAMES = 10
"""Fewer used frames than this makes the verdict ask for more poses."""

LOOSE_STD_M = 0.002
"""A mount translation 1-sigma above this makes the verdict ask for better poses."""

LOOSE_STD_RAD = float(np.deg2rad(0.2))
"""A mount rotation 1-sigma above this makes the verdict ask for better poses."""

HELDOUT_AGREEMENT_MAX = 3.0
"""Largest ratio of the held-out corner MSE to what the bundle's noise model and covariance
predict for it (`BundleResult.expected_heldout_rmse_px`) for a GOOD verdict. Simulated arms
with random robot error give 0.97-1.11, with a calibrated DH error 0.9-2.1; an unmodelled
error the robot-noise model could not absorb gave 24 in the one case measured."""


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
    covariance: Any = None
    refinement: Any = None
    warnings: tuple[str, ...] = ()
    verdict: str = ""
    level: Level = Level.CHECK
    examination: Examination | None = None
    time_offset: TimeOffset | None = None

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

    def _std(self) -> Any:
        """Per-axis 1-sigma (rotation, translation), NaN where the data leave the axis open."""
        if self.covariance is None:
            return None
        std = np.sqrt(np.diag(np.asarray(self.covariance, dtype=np.float64)))
        ref = self.refinement
        if isinstance(ref, BundleResult):  # its gauge holds an open axis: no measured std
            open_ = ~np.isfinite(np.concatenate([ref.std_rot_rad, ref.std_trans_m]))
            std = np.where(open_, np.nan, std)
        return std

    @property
    def std_rotation_rad(self) -> Any:
        """Standard deviation of the mount rotation about each parent axis (3,), or None.

        NaN about an axis the data leave open (`BundleResult.unobservable`).
        """
        std = self._std()
        return None if std is None else std[:3]

    @property
    def std_translation_m(self) -> Any:
        """Standard deviation of the mount translation along each parent axis (3,), or None.

        NaN along an axis the data leave open (`BundleResult.unobservable`).
        """
        std = self._std()
        return None if std is None else std[3:]

    flange_T_camera = _SetupNamed(Setup.EYE_IN_HAND, "mount")
    base_T_target = _SetupNamed(Setup.EYE_IN_HAND, "target_pose")
    base_T_camera = _SetupNamed(Setup.EYE_TO_HAND, "mount")
    flange_T_target = _SetupNamed(Setup.EYE_TO_HAND, "target_pose")


def chain_reprojection_px(
    *,
    setup: Setup,
    camera: CameraModel,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection | None],
) -> tuple[float | None, tuple[float | None, ...]]:
    """Corner RMSE when each frame's target pose is predicted through the robot chain.

    `camera_T_target_i = inv(X) @ inv(G_i) @ Y` (one chain for both setups, see solvers).
    RMSE is per pixel coordinate (the seed's `rmse_pixels` convention; a corner's 2-D error
    is sqrt(2) times that on average).

    Returns:
        (overall RMSE over all corners or None, per-frame RMSE or None for pose-only frames).
    """
    chain = chain_poses(setup, base_T_flange)
    x_inv = mount.inverse()
    per_frame: list[float | None] = []
    total_sq = 0.0
    total_n = 0
    for g, det in zip(chain, detections, strict=True):
        if det is None:
            per_frame.append(None)
            continue
        predicted = camera.project_target(x_inv @ g.inverse() @ target_pose, det.object_points)
        sq = np.sum((predicted - det.pixels) ** 2, axis=1)
        per_frame.append(float(np.sqrt(sq.mean() / 2.0)))
        total_sq += float(sq.sum())
        total_n += 2 * len(sq)
    overall = float(np.sqrt(total_sq / total_n)) if total_n else None
    return overall, tuple(per_frame)


def _verdict(
    cal_warnings: Sequence[str],
    agreement: MethodAgreement,
    residuals: PoseResiduals,
    n_used: int,
    n_total: int,
) -> tuple[Level, str]:
    """The closed-form verdict: level and one line a user can act on (mm and degrees)."""
    scatter = residuals.summary.translation_max_m
    spread_rad = agreement.max_pairwise_rotation_rad
    spread_m = agreement.max_pairwise_translation_m
    agree = (
        f"methods agree within {np.degrees(spread_rad):.2f} deg / {spread_m * 1000.0:.1f} mm; "
        if len(agreement.deviations) > 1
        else "one method run (use --method all to compare); "
    )
    facts = f"{n_used}/{n_total} frames used; {agree}target scatter up to {scatter * 1000.0:.1f} mm"
    if n_used < RECOMMENDED_FRAMES:
        return Level.CHECK, f"only {facts}; capture at least {RECOMMENDED_FRAMES}-15 diverse poses"
    if agreement.warnings or cal_warnings or len(agreement.deviations) < 2:
        return Level.CHECK, f"{facts}; see the warnings and the pose diversity feedback"
    return Level.GOOD, facts


def _bundle_verdict(
    bundle: BundleResult,
    n_used: int,
    n_total: int,
    warnings: Sequence[str],
    *,
    chain_rmse_px: float | None,
    has_joints: bool = False,
) -> tuple[Level, str]:
    """The bundle's verdict from its error bar: level and one line (mm and degrees).

    `has_joints`: the frames carry joint positions and an arm model (so the note on an
    uncalibrated kinematic error does not ask for them).

    The corner fit is stated both ways: through the measured robot poses (what a user of the
    calibration sees at new poses) and with each pose corrected (the bundle's own residual).
    """
    # NaN: a parameter the data leave open (`BundleResult.unobservable`), not measured.
    rot = float(np.degrees(np.sqrt(np.nansum(bundle.std_rot_rad**2))))
    trans = float(np.sqrt(np.nansum(bundle.std_trans_m**2))) * 1000.0
    rejected = n_total - n_used
    calibration = bundle.robot_calibration
    calibrated = calibration is not None and bool(calibration.parameters)
    through = "the calibrated arm's robot poses" if calibrated else "the measured robot poses"
    fit = (
        f"; corners fit to {chain_rmse_px:.2f} px through {through} "
        f"({bundle.rmse_px:.2f} px with each pose corrected)"
        if chain_rmse_px is not None and math.isfinite(chain_rmse_px)
        else "; pose-only frames (no corners)"
    )
    open_ = ", ".join(u.parameter for u in bundle.unobservable)
    facts = (
        f"mount known to {'(no axis)' if np.all(np.isnan(bundle.std_trans_m)) else f'{trans:.2f}'}"
        f" mm / {rot:.3f} deg (1 sigma"
        f"{f'; {open_} not determined by the data' if open_ else ''}); {n_used}/{n_total} "
        f"frames used{fit}"
    )
    observed, expected = bundle.heldout_rmse_px, bundle.expected_heldout_rmse_px
    agrees = True
    if math.isfinite(observed) and math.isfinite(expected) and expected > 0.0:
        ratio = (observed / expected) ** 2
        share = min(1.0, 1.0 / ratio)
        facts += (
            f"; held-out corners {observed:.2f} px, {100 * share:.0f} % of it explained by the "
            "noise model"
        )
        agrees = ratio <= HELDOUT_AGREEMENT_MAX
    if not calibrated and not bundle.noise.robot_exact:
        facts += (
            "; robot error modelled as independent per pose: a kinematic error the poses share "
            "is not in the 1 sigma"
            + ("" if has_joints else " (record the joints and the robot model to calibrate it)")
        )
    elif calibration is not None and calibrated:
        facts += f"; arm kinematics calibrated ({calibration.kind.value})"
    if not bundle.success:
        return Level.CHECK, f"the bundle adjustment did not converge ({bundle.message}); {facts}"
    if trans > LOOSE_STD_M * 1000.0 or rot > np.degrees(LOOSE_STD_RAD):
        return Level.CHECK, f"{facts}; add poses with larger rotations about different axes"
    if not agrees:
        return Level.CHECK, (
            f"{facts}; held-out frames disagree more than the error bar allows: an error the "
            "model does not describe (robot kinematics, intrinsics, image/pose pairing)"
        )
    if rejected:
        return Level.CHECK, f"{facts}; {rejected} frame(s) not used, see their reasons"
    if n_used < RECOMMENDED_FRAMES or warnings:
        return Level.CHECK, f"{facts}; see the warnings and the pose diversity feedback"
    return Level.GOOD, facts


def verdict_line(level: Level, text: str, findings: Sequence[Finding]) -> tuple[Level, str]:
    """Combine the solver's verdict with the doctor's findings (a FAIL comes first)."""
    worst = worst_level(findings)
    if worst is Level.FAIL:
        first = next(f for f in findings if f.level is Level.FAIL)
        return Level.FAIL, f"FAIL: {first.message}; fix: {first.fix}"
    notes = "; ".join(f.message for f in findings if f.level is Level.CHECK)
    if notes:
        return Level.CHECK, f"CHECK: {text}; {notes}"
    return level, f"{level.value}: {text}"


def _chain_rmse(
    prepared: PreparedFrames, fit: Fit, camera: CameraModel | None
) -> tuple[float | None, tuple[float | None, ...]]:
    """Chain reprojection per used frame, and pooled over the final fit's frames."""
    if camera is None:
        return None, tuple(None for _ in prepared.indices)
    _, per_frame = chain_reprojection_px(
        setup=prepared.setup,
        camera=camera,
        mount=fit.mount,
        target_pose=fit.target_pose,
        base_T_flange=robot_poses(fit, prepared),
        detections=prepared.detections,
    )
    pooled = [
        (value**2, len(det))
        for k, keep in enumerate(fit.in_fit)
        if keep
        and (det := prepared.detections[k]) is not None
        and (value := per_frame[k]) is not None
    ]
    if not pooled:
        return None, per_frame
    return float(np.sqrt(sum(m * n for m, n in pooled) / sum(n for _, n in pooled))), per_frame


def assess(
    prepared: PreparedFrames, fit: Fit, examination: Examination | None = None
) -> Calibration:
    """Add every quality measure and the verdict to a fit.

    Args:
        prepared: The frames the fit solved (after the doctor's examination).
        fit: The solve stage's result.
        examination: The doctor's findings (None: not examined).
    """
    findings = () if examination is None else examination.findings
    residuals = target_residuals(
        robot_poses(fit, prepared), prepared.camera_T_target, setup=prepared.setup, mount=fit.mount
    )
    diversity = compute_pose_diversity(prepared.base_T_flange)
    rmse, per_frame = _chain_rmse(prepared, fit, fit.camera)
    n_fit = sum(fit.in_fit)
    concerns = [*fit.warnings, *diversity.warnings]
    if isinstance(fit.refinement, BundleResult):
        level, text = _bundle_verdict(
            fit.refinement,
            n_fit,
            len(prepared.status),
            concerns,
            chain_rmse_px=rmse if any(d is not None for d in prepared.detections) else None,
            has_joints=prepared.robot is not None and bool(prepared.joints_rad),
        )
    else:
        level, text = _verdict(concerns, fit.agreement, residuals, n_fit, len(prepared.status))
    level, verdict = verdict_line(level, text, findings)
    warnings = [*prepared.warnings, *fit.warnings, *fit.agreement.warnings, *diversity.warnings]
    return Calibration(
        setup=prepared.setup,
        solver=fit.options.solver,
        method=fit.method,
        options=fit.options,
        mount=fit.mount,
        target_pose=fit.target_pose,
        camera=fit.camera,
        prepared=prepared,
        comparison=fit.comparison,
        agreement=fit.agreement,
        residuals=residuals,
        diversity=diversity,
        variety=analyze_rotation_variety(prepared.base_T_flange, setup=prepared.setup),
        consistency=target_consistency(residuals),
        frames=fit.frames,
        reprojection_rmse_px=rmse,
        per_frame_rmse_px=per_frame,
        covariance=fit.covariance,
        refinement=fit.refinement,
        warnings=tuple(dict.fromkeys(warnings)),
        verdict=verdict,
        level=level,
        examination=examination,
    )


__all__ = [
    "LOOSE_STD_M",
    "LOOSE_STD_RAD",
    "RECOMMENDED_FRAMES",
    "Calibration",
    "assess",
    "chain_reprojection_px",
    "verdict_line",
]
