"""The assess stage: every quality measure of a fit, and the verdict a user can act on.

`assess` takes the solve stage's `Fit` and adds what a user needs to trust it: per-frame
target residuals, pose diversity, rotation variety, reprojection through the robot chain,
warnings and a one-line verdict (GOOD, CHECK or FAIL, with the doctor's findings first).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from handeye.calibration.doctor import Code, Examination, Finding, Level, worst_level
from handeye.calibration.fit import Fit, robot_poses
from handeye.calibration.prepare import PreparedFrames, with_offset_covariance
from handeye.calibration.result import Calibration
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.quality import (
    MethodAgreement,
    PoseResiduals,
    analyze_rotation_variety,
    compute_pose_diversity,
    target_consistency,
    target_residuals,
)
from handeye.solvers import chain_poses
from handeye.solvers.bundle import BundleResult, CorrelatedNoise, RobotModel
from handeye.targets import Detection

RECOMMENDED_FRAMES = 10
"""Fewer used frames than this makes the verdict ask for more poses."""


LOOSE_STD_M = 0.002
"""A mount translation 1-sigma above this makes the verdict CHECK (`_loose_advice` says what
narrows it)."""


LOOSE_STD_RAD = float(np.deg2rad(0.2))
"""A mount rotation 1-sigma above this makes the verdict CHECK (`_loose_advice`)."""


HELDOUT_AGREEMENT_MAX = 3.0
"""Largest ratio of the held-out corner MSE to what the bundle's noise model and covariance
predict for it (`BundleResult.expected_heldout_rmse_px`) for a GOOD verdict. Simulated arms
with random robot error give 0.97-1.11, with a calibrated DH error 0.9-2.1; an unmodelled
error the robot-noise model could not absorb gave 24 in the one case measured."""

IMPLAUSIBLE_ERROR_M = 0.02
"""A chain error at the target beyond this is no arm's, camera's or tracker's noise: a mistake.

Robot arms position the flange to well under a centimetre of what their controller reports
(ISO 9283 absolute accuracy of industrial arms: about 0.1 to 5 mm uncalibrated), and a detected
corner or a tracker pose is far more precise than that.
"""

PIXEL_NOISE_EXCESS = 3.0
"""A noise model's pixel sigma more than this many times the detector's (the corners' scatter
about each frame's own PnP pose) is a misfit the pixels do not show: the detector explains less
than a ninth of its variance. The misfit must then be the robot poses', and the robot noise the
variance components need for it is held to `IMPLAUSIBLE_ERROR_M` (`_pixels_or_robot`)."""


def chain_reprojection_px(
    *,
    setup: Setup,
    camera: CameraModel,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection | None],
    target_scale: float = 1.0,
) -> tuple[float | None, tuple[float | None, ...]]:
    """Corner RMSE when each frame's target pose is predicted through the robot chain.

    `target_scale`: the target's size over its nominal size that the mount was solved with.

    `camera_T_target_i = inv(X) @ inv(G_i) @ Y` (one chain for both setups, see solvers).
    RMSE is per pixel coordinate (the reference module's `rmse_pixels` convention; a corner's 2-D error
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
        predicted = camera.project_target(
            x_inv @ g.inverse() @ target_pose, target_scale * det.object_points
        )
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
        facts += _robot_error_words(bundle.robot_error_field, has_joints=has_joints)
    elif calibration is not None and calibrated:
        facts += f"; arm kinematics calibrated ({calibration.kind.value}"
        if calibration.joints_source == "inverse_kinematics":
            facts += ", joints from the reported poses' inverse kinematics"
        facts += ")"
    facts += _shared_words(bundle)
    if not bundle.success:
        return Level.CHECK, f"the bundle adjustment did not converge ({bundle.message}); {facts}"
    if rot > np.degrees(LOOSE_STD_RAD) or trans > LOOSE_STD_M * 1000.0:
        return Level.CHECK, f"{facts}; {_loose_advice(bundle, (rot, trans))}"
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


def _loose_advice(bundle: BundleResult, bar: tuple[float, float]) -> str:
    """What narrows a loose error bar (`bar`: its rotation 1-sigma in degrees, translation in mm).

    Where the camera calibration holds at least half of a loose part's variance
    (`BundleResult.camera_share`), more camera views; where that part stays loose without the
    camera's share, more diverse poses too.
    """
    limits = (float(np.degrees(LOOSE_STD_RAD)), LOOSE_STD_M * 1000.0)
    camera = poses = False
    for value, limit, part in zip(bar, limits, bundle.camera_share, strict=True):
        if value <= limit:
            continue
        part = part if math.isfinite(part) else 0.0
        camera = camera or part >= 0.5
        poses = poses or value * math.sqrt(max(0.0, 1.0 - part)) > limit
    advice = []
    if camera:
        advice.append(
            "most of the 1 sigma is the camera calibration's: calibrate the intrinsics from "
            "more views that fill the whole image (handeye intrinsics), then solve again"
        )
    if poses or not camera:
        advice.append("add poses with larger rotations about different axes")
    return "; ".join(advice)


def _shared_words(bundle: BundleResult) -> str:
    """What the 1 sigma holds of the errors every frame shares: target size, intrinsics."""
    parts = []
    scale = bundle.target_scale
    if scale is not None:
        parts.append(f"the target's size to {100 * scale.used_std:.2g} %")
    if bundle.camera_share[1] > 0.0:
        parts.append(
            f"the camera calibration ({100 * bundle.camera_share[1]:.0f} % of the translation "
            "variance)"
        )
    return f"; the 1 sigma holds {' and '.join(parts)}" if parts else ""


def _robot_error_words(field: CorrelatedNoise | None, *, has_joints: bool) -> str:
    """How the verdict's 1 sigma holds the robot's error when no kinematic model is fitted."""
    fix = "" if has_joints else " (record the joints and the robot model to calibrate it)"
    if field is None:
        return (
            "; robot error modelled as independent per pose: a kinematic error the poses share "
            f"is not in the 1 sigma{fix}"
        )
    if field.weight < 0.5:
        return (
            "; robot error independent per pose as far as the poses show (none shared by "
            f"neighbours); an error common to every pose would not show{fix}"
        )
    turn = (
        "at every orientation"
        if field.length_rad >= math.pi
        else f"/ {np.degrees(field.length_rad):.0f} deg"
    )
    return (
        "; robot error modelled as a field over the poses (correlated over "
        f"{1e3 * field.length_m:.0f} mm {turn}): the part every pose shares is in the 1 sigma "
        f"as that field extrapolates it{fix}"
    )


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


def metric_views(prepared: PreparedFrames, target_scale: float) -> tuple[Pose, ...]:
    """Each frame's `camera_T_target` at the target size the mount was solved with.

    A corner frame's pose is a PnP fit to the nominal points: at `target_scale` times that
    size its translation is `target_scale` times as long. A pose-only frame's is as measured.
    """
    if target_scale == 1.0:
        return tuple(prepared.camera_T_target)
    return tuple(
        Pose(c.rotation, target_scale * c.translation) if d is not None else c
        for c, d in zip(prepared.camera_T_target, prepared.detections, strict=True)
    )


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
        target_scale=fit.target_scale,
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


UNEXPLAINED_FIX = (
    "check the robot pose convention (units, base_T_flange vs flange_T_base, quaternion "
    "order), the setup, which image goes with which robot pose, the target's layout and size, "
    "and the camera model"
)
"""What to check when the data fit no hand-eye chain and no specific test names why."""


def _implausible(error_m: float) -> bool:
    """An error at the target beyond what any arm, camera or tracker gives."""
    return math.isfinite(error_m) and error_m > IMPLAUSIBLE_ERROR_M


def _at_target(trans_m: float, rot_rad: float, distance_m: float) -> float:
    """The 3-D RMS displacement at the target of per-axis robot noise (sigmas per axis)."""
    return math.sqrt(3.0) * math.hypot(trans_m, rot_rad * distance_m)


def _robot_noise_text(trans_m: float, rot_rad: float, error_m: float, distance_m: float) -> str:
    return (
        f"robot poses off by {1000.0 * trans_m:.1f} mm and {math.degrees(rot_rad):.2f} deg per "
        f"axis (1 sigma), {1000.0 * error_m:.0f} mm at the target {distance_m:.2f} m away"
    )


def _detector_sigma_px(prepared: PreparedFrames, fit: Fit) -> float | None:
    """The corners' noise per coordinate about each frame's own PnP pose (pooled, 6 dof each)."""
    pooled = [
        (rms**2 * len(det), 2 * len(det) - 6)
        for k, (rms, det) in enumerate(zip(prepared.pnp_rms_px, prepared.detections, strict=True))
        if rms is not None and det is not None and len(det) > 3 and fit.in_fit[k]
    ]
    dof = sum(n for _, n in pooled)
    return math.sqrt(sum(s for s, _ in pooled) / dof) if dof > 0 else None


def _pixels_or_robot(
    prepared: PreparedFrames, fit: Fit, distance_m: float
) -> tuple[float, str] | None:
    """Neither explanation of the misfit holds: the chosen pixel noise, nor the robot noise.

    The robot-noise model chosen by cross-validation may trust the robot and put the chain's
    misfit into the pixel noise. The corners' scatter about each frame's own pose measures the
    detector: a pixel sigma `PIXEL_NOISE_EXCESS` times that is a noise the images do not have.
    The other hypothesis, the robot noise the variance components estimate with the pixels at
    their own noise, is then held to `IMPLAUSIBLE_ERROR_M` at the target.
    """
    bundle = fit.bundle
    selection = None if bundle is None else bundle.model_selection
    if bundle is None or selection is None or "pixel_noise_px" not in bundle.noise_estimated:
        return None
    detector = _detector_sigma_px(prepared, fit)
    if detector is None or bundle.noise.pixel_noise_px <= PIXEL_NOISE_EXCESS * detector:
        return None
    vce = next((c for c in selection.candidates if c.model is RobotModel.ESTIMATED), None)
    if vce is None:
        return None
    error_m = _at_target(vce.robot_trans_noise_m, vce.robot_rot_noise_rad, distance_m)
    if not _implausible(error_m):
        return None
    seen = (
        f"the noise model fits the data only with corners placed to "
        f"{bundle.noise.pixel_noise_px:.2f} px (the detector places them to {detector:.2f} px "
        f"about each frame's own pose) or with "
        + _robot_noise_text(vce.robot_trans_noise_m, vce.robot_rot_noise_rad, error_m, distance_m)
    )
    return error_m, seen


def _implied_robot_error(prepared: PreparedFrames, fit: Fit) -> tuple[float, str] | None:
    """The robot error the bundle's estimated noise model needs, at the target, when implausible.

    A noise model estimated from the data can absorb a misfit that no noise explains: robot
    poses "noisy" by centimetres and degrees let corners paired with the wrong poses fit. Its
    robot noise, turned into the error it makes at the target (the 3-D displacement of a point
    there: translation, and rotation times the camera-target distance), is then beyond
    `IMPLAUSIBLE_ERROR_M` too. A model that trusts the robot and needs pixel noise the detector
    does not show is held to the robot noise it would need instead (`_pixels_or_robot`).
    """
    bundle = fit.bundle
    estimated = () if bundle is None else bundle.noise_estimated
    if bundle is None or not {"robot_trans_noise_m", "robot_rot_noise_rad"} & set(estimated):
        return None
    distances = [p.translation for p in prepared.camera_T_target]
    distance = float(np.median(np.linalg.norm(distances, axis=1))) if distances else 0.0
    noise = bundle.noise
    error_m = _at_target(noise.robot_trans_noise_m, noise.robot_rot_noise_rad, distance)
    if not _implausible(error_m):
        return _pixels_or_robot(prepared, fit, distance)
    seen = "the noise model fits the data only with " + _robot_noise_text(
        noise.robot_trans_noise_m, noise.robot_rot_noise_rad, error_m, distance
    )
    return error_m, seen


def _target_pose_error(
    prepared: PreparedFrames, fit: Fit, residuals: PoseResiduals
) -> tuple[float, str] | None:
    """How far the corners' own target poses disagree through the robot poses, at the corners.

    Each image frame's target pose (its PnP pose carried through the robot pose and the
    mount) against their mean: a translation and a rotation, the rotation turned into the
    displacement it gives the board's corners (times their RMS distance from the target's
    origin). A fit can spread a misfit over the pixels of every frame; the poses show it whole.
    """
    frames = [
        k
        for k, d in enumerate(prepared.detections)
        if d is not None and fit.in_fit[k] and k < len(residuals.translation_m)
    ]
    if not frames:
        return None
    points = np.concatenate([prepared.detections[k].object_points for k in frames[:1]])  # type: ignore[union-attr]
    extent = float(np.sqrt(np.mean(np.sum(points**2, axis=1))))
    trans = np.asarray(residuals.translation_m)[frames]
    rot = np.asarray(residuals.rotation_rad)[frames]
    error_m = float(np.sqrt(np.mean(trans**2 + (rot * extent) ** 2)))
    if not _implausible(error_m):
        return None
    seen = (
        f"the target poses the corners give disagree through the robot poses by "
        f"{1000.0 * float(np.sqrt(np.mean(trans**2))):.0f} mm and "
        f"{math.degrees(float(np.sqrt(np.mean(rot**2)))):.1f} deg RMS, "
        f"{1000.0 * error_m:.0f} mm at the board's corners"
    )
    return error_m, seen


def unexplained_fit(
    prepared: PreparedFrames,
    fit: Fit,
    chain_rmse_px: float | None,
    residuals: PoseResiduals,
) -> tuple[Finding, ...]:
    """The catch-all: a fit far worse than any noise explains is a FAIL, named or not.

    The corners' chain residual (through the measured robot poses) is turned into the error at
    the target it stands for (pixels times distance over focal length); pose-only frames give
    it directly (the target residual). Above `IMPLAUSIBLE_ERROR_M` no arm, camera or tracker
    explains it, whatever the doctor's specific tests found. The same bound holds for the
    corners' own target poses (`_target_pose_error`) and for the robot noise a fit estimated
    (`_implied_robot_error`).
    """
    camera = fit.camera if fit.camera is not None else prepared.camera
    corners = [k for k, d in enumerate(prepared.detections) if d is not None and fit.in_fit[k]]
    if corners and camera is not None and chain_rmse_px is not None:
        distance = float(
            np.median([np.linalg.norm(prepared.camera_T_target[k].translation) for k in corners])
        )
        error_m = chain_rmse_px * distance / float(camera.fx)
        floor = [v for k in corners if (v := prepared.pnp_rms_px[k]) is not None]
        seen = (
            f"the corners miss their place predicted through the robot poses by "
            f"{chain_rmse_px:.1f} px RMS, {1000.0 * error_m:.0f} mm at the target "
            f"{distance:.2f} m away (the detector places them to "
            f"{float(np.median(floor)) if floor else float('nan'):.2f} px)"
        )
    else:
        residuals_m = residuals.translation_m
        error_m = float(np.sqrt(np.mean(np.square(residuals_m)))) if len(residuals_m) else 0.0
        seen = f"the target poses disagree by {1000.0 * error_m:.0f} mm RMS through the robot poses"
    if not math.isfinite(error_m) or error_m <= IMPLAUSIBLE_ERROR_M:
        implied = _target_pose_error(prepared, fit, residuals) if corners else None
        implied = implied or _implied_robot_error(prepared, fit)
        if implied is None:
            return ()
        error_m, seen = implied
    finding = Finding(
        code=Code.UNEXPLAINED_FIT,
        level=Level.FAIL,
        message=(
            f"the fit is far worse than any noise explains: {seen}; no robot arm, camera or "
            f"tracker is {1000.0 * IMPLAUSIBLE_ERROR_M:.0f} mm off, so the input holds a mistake "
            "the doctor could not name"
        ),
        fix=UNEXPLAINED_FIX,
    )
    return (finding,)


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
        robot_poses(fit, prepared),
        metric_views(prepared, fit.target_scale),
        setup=prepared.setup,
        mount=fit.mount,
    )
    diversity = compute_pose_diversity(prepared.base_T_flange)
    rmse, per_frame = _chain_rmse(prepared, fit, fit.camera)
    n_fit = sum(fit.in_fit)
    concerns = [*fit.warnings, *diversity.warnings]
    if fit.bundle is not None:
        level, text = _bundle_verdict(
            fit.bundle,
            n_fit,
            len(prepared.status),
            concerns,
            chain_rmse_px=rmse if any(d is not None for d in prepared.detections) else None,
            has_joints=prepared.robot is not None and bool(prepared.joints_rad),
        )
    else:
        level, text = _verdict(concerns, fit.agreement, residuals, n_fit, len(prepared.status))
    if worst_level(findings) is not Level.FAIL:
        findings = (*findings, *unexplained_fit(prepared, fit, rmse, residuals))
        if examination is not None:
            examination = dataclasses.replace(examination, findings=findings)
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
        covariance=with_offset_covariance(fit.covariance, prepared.time_offset),
        refinement=fit.refinement,
        time_offset=prepared.time_offset,
        warnings=tuple(dict.fromkeys(warnings)),
        verdict=verdict,
        level=level,
        examination=examination,
    )


__all__ = [
    "IMPLAUSIBLE_ERROR_M",
    "LOOSE_STD_M",
    "LOOSE_STD_RAD",
    "RECOMMENDED_FRAMES",
    "UNEXPLAINED_FIX",
    "assess",
    "chain_reprojection_px",
    "metric_views",
    "unexplained_fit",
    "verdict_line",
]
