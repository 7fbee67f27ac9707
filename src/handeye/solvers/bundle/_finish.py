"""Stage 6 of the bundle adjustment: the final fit, its covariance and every frame's evidence.

The covariance is the mount block of the inverse reduced information matrix (target pose,
robot corrections and intrinsics marginalised by the Schur complement) at the estimated noise
levels. Without a kinematic model it also holds the robot error that nearby poses share
(`._correlated`). It is scaled up per block when the frame jackknife shows the frames
disagreeing more than that model predicts (`._honesty`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np

from handeye._types import FloatArray
from handeye.data.priors import parameter_names
from handeye.errors import SolverError
from handeye.geometry import Pose
from handeye.kinematics.corrections import RobotCalibration
from handeye.solvers.bundle._correlated import (
    MIN_FRAMES,
    CorrelatedNoise,
    fit_correlated,
    frame_terms,
)
from handeye.solvers.bundle._honesty import frame_jackknife, honest_covariance, jackknife_ratios
from handeye.solvers.bundle._lm import (
    NormalEquations,
    Weights,
    covariance_blocks,
    frame_global_blocks,
    frame_reduced_blocks,
    normal_equations,
)
from handeye.solvers.bundle._model import Linearization, camera_of, linearize
from handeye.solvers.bundle._noise import NoiseFit, linearize_fit, run_fit
from handeye.solvers.bundle._problem import Progress
from handeye.solvers.bundle._robust import FrameTests, fit_frame_tests
from handeye.solvers.bundle._scale import (
    ScaleEvidence,
    camera_term,
    measure_scale,
    scale_term,
    share,
)
from handeye.solvers.bundle._selection import MIN_CV_FRAMES, cv_scores, fold_assignment
from handeye.solvers.bundle._types import (
    ROBOT_EXACT_ROT_RAD,
    ROBOT_EXACT_TRANS_M,
    BundleResult,
    FrameEvidence,
    FrameReason,
    RobotModel,
)
from handeye.solvers.motion import MotionClass
from handeye.units import deg_from_rad, mm_from_m

logger = logging.getLogger(__name__)

ROBOT_LEVELS = frozenset({"robot_rot_noise_rad", "robot_trans_noise_m"})


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _no_corners_status(index: int) -> FrameEvidence:
    return FrameEvidence(
        index=index,
        used=False,
        reason=FrameReason.NO_CORNERS,
        message="no corners detected",
        correction_trans_m=0.0,
        correction_rot_rad=0.0,
        mahalanobis_sq=0.0,
        log_p_value=0.0,
        rmse_px=None,
        chain_rmse_px=None,
        pnp_rmse_px=None,
    )


def _tested_status(
    index: int,
    *,
    used: bool,
    reason: FrameReason,
    tests: FrameTests,
    row: int,
    rmse_px: float | None,
    chain_rmse_px: float | None,
) -> FrameEvidence:
    """A frame's status from row `row` of the frame tests that judged it."""
    d = tests.correction[row]
    corr_t = float(np.linalg.norm(d[3:]))
    corr_r = float(np.linalg.norm(d[:3]))
    m2 = float(tests.mahalanobis_sq[row])
    log_p = float(tests.log_p_robot[row])
    pnp_rms = _finite_or_none(tests.free_rmse_px[row])
    if reason is FrameReason.OK:
        message = "consistent with the other frames"
    elif reason is FrameReason.PIXELS:
        message = (
            f"own pose fit leaves {pnp_rms if pnp_rms is not None else float('nan'):.3g} px "
            f"RMS, far above the other frames' (bad detection?)"
        )
    else:
        verb = "rejected" if not used else "kept although it"
        message = (
            f"{verb}: robot pose disagrees with the rest, needs a {mm_from_m(corr_t):.3g} mm / "
            f"{deg_from_rad(corr_r):.3g} deg correction (m^2 = {m2:.1f}, log p = {log_p:.1f})"
        )
    return FrameEvidence(
        index=index,
        used=used,
        reason=reason,
        message=message,
        correction_trans_m=corr_t,
        correction_rot_rad=corr_r,
        mahalanobis_sq=m2,
        log_p_value=log_p,
        rmse_px=rmse_px,
        chain_rmse_px=chain_rmse_px,
        pnp_rmse_px=pnp_rms,
    )


def frame_statuses(
    progress: Progress, fit: NoiseFit, final_tests: FrameTests
) -> tuple[FrameEvidence, ...]:
    """Status and evidence of every input frame under the final fit.

    Used frames are judged by `final_tests`, rejected ones by the tests that rejected them;
    `chain_rmse_px` predicts every frame through its measured robot pose.
    """
    data_all = progress.problem.data_all
    chain_state = fit.state.with_delta(np.zeros((data_all.n_frames, 6)))
    chain_rms = data_all.frame_rms_px(linearize(data_all, chain_state, jacobian=False).pix_res)
    fit_rms = fit.data.frame_rms_px(linearize(fit.data, fit.state, jacobian=False).pix_res)
    row_of = {i: k for k, i in enumerate(progress.active)}
    suspects = dict(progress.suspects)
    out: list[FrameEvidence] = []
    for i in range(data_all.n_frames):
        if i in progress.problem.empty:
            out.append(_no_corners_status(i))
            continue
        if i in row_of:
            reason = FrameReason.SUSPECT if i in suspects else FrameReason.OK
            tests, row, used, rmse = final_tests, row_of[i], True, fit_rms[row_of[i]]
        else:
            rejection = progress.rejected[i]
            reason, tests, row = rejection.reason, rejection.tests, rejection.row
            used, rmse = False, chain_rms[i]
        status = _tested_status(
            i,
            used=used,
            reason=reason,
            tests=tests,
            row=row,
            rmse_px=_finite_or_none(rmse),
            chain_rmse_px=_finite_or_none(chain_rms[i]),
        )
        out.append(status)
    return tuple(out)


def _final_tests(progress: Progress, fit: NoiseFit) -> FrameTests:
    """The last outlier check's tests when the fit did not change since, else new ones."""
    selection = progress.selection
    unchanged = (
        progress.last_tests is not None
        and progress.robot_model in (RobotModel.ESTIMATED, RobotModel.EXACT, RobotModel.GIVEN)
        and (selection is None or selection.chosen is RobotModel.ESTIMATED or selection.folds == 0)
        and not progress.intrinsics_refined
    )
    if unchanged and progress.last_tests is not None:
        return progress.last_tests
    return fit_frame_tests(fit, progress.pnp_local, progress.last_tests)


def expected_heldout_rmse_px(fit: NoiseFit, s_inv: FloatArray, folds: int) -> float:
    """The held-out corner RMS the fitted model predicts for its own cross-validation.

    A held-out corner, predicted through its frame's measured robot pose, is off by the pixel
    noise, the frame's robot noise (`J_d diag(s_robot^2) J_d^T`) and the training fit's
    parameter uncertainty (`J_g S^-1 J_g^T`, scaled by `K / (K - 1)` for the frames a fold
    leaves out); the mean over corners, per coordinate. NaN without corners.
    """
    if fit.data.n_corners == 0:
        return float("nan")
    weights = fit.levels.weights(fit.huber_k)
    lin = linearize(fit.data, fit.state)
    if lin.pix_jl is None or lin.pix_jg is None:  # pragma: no cover - jacobian requested
        return float("nan")
    robot_var = np.asarray(weights.robot_sigma) ** 2
    robot = np.einsum("cik,k,cik->", lin.pix_jl, robot_var, lin.pix_jl)
    scale = folds / (folds - 1.0) if folds > 1 else 1.0
    params = scale * np.einsum("cig,gh,cih->", lin.pix_jg, s_inv, lin.pix_jg)
    n = lin.pix_res.shape[0]
    mse = weights.pixel_sigma_px**2 + float(robot + params) / (2.0 * n)
    return math.sqrt(mse)


@dataclass(frozen=True, slots=True, kw_only=True)
class _Covariances:
    mount: FloatArray
    target: FloatArray
    inflation: tuple[float, float]
    rmse_px: float
    kinematic: FloatArray
    s_inv: FloatArray
    ratios: tuple[float, float]
    field: CorrelatedNoise | None
    camera_share: tuple[float, float]
    shared: FloatArray


def _six(values: FloatArray) -> tuple[float, float, float, float, float, float]:
    a, b, c, d, e, f = (float(x) for x in values)
    return a, b, c, d, e, f


def _error_field(
    fit: NoiseFit,
    estimated: frozenset[str],
    linearised: tuple[Weights, Linearization, NormalEquations],
    s_inv: FloatArray,
    arm: bool,
) -> tuple[CorrelatedNoise, FloatArray] | None:
    """The correlated robot-error model and its covariance, where no kinematic model is fitted.

    `arm`: the poses turn about general axes (`MotionClass.SIX_DOF`): the covariance couples
    rotation to translation (`._correlated.lever_coupled`).

    None where the arm is calibrated (its error is then in the model), where the user gave a
    robot noise level (the noise model is then theirs), the robot is exact, or the model cannot
    be fitted (too few frames; logged).
    """
    if (
        fit.state.kin_free
        or not ROBOT_LEVELS.issubset(estimated)
        or not linearised[0].robot_free.any()
        or fit.data.n_frames < MIN_FRAMES
    ):
        return None
    weights, lin, neq = linearised
    sigma = np.asarray(weights.robot_sigma, dtype=np.float64)
    try:
        if not weights.robot_free.all():
            # An axis held exact still has the arm's error: every axis is in the model, the
            # exact ones with the floor's tight prior (the estimator's own, to first order).
            floor = np.array([ROBOT_EXACT_ROT_RAD] * 3 + [ROBOT_EXACT_TRANS_M] * 3)
            weights = dataclasses.replace(
                weights, robot_sigma=_six(np.where(sigma > 0.0, sigma, floor))
            )
            neq = normal_equations(fit.data, fit.state, lin, weights)
            s_inv, _, _ = covariance_blocks(neq)
        own = frame_global_blocks(fit.data, lin, weights, neq)
        terms = frame_terms(neq, weights, fit.state.delta, own)
        return fit_correlated(terms, sigma, fit.data.meas_R, fit.data.meas_t, s_inv, arm=arm)
    except SolverError as err:
        logger.info("correlated robot errors not modelled: %s", err)
        return None


def _covariances(
    fit: NoiseFit,
    estimated: frozenset[str],
    intrinsics_covariance: tuple[tuple[float, ...], ...] | None = None,
    scale: ScaleEvidence | None = None,
    *,
    arm: bool = True,
) -> _Covariances:
    """Mount and target covariance, inflation, pixel RMSE, kinematic covariance, S^-1, ratios.

    Without a kinematic model, and with both robot noise levels `estimated` from the data, the
    robot's error shared by nearby poses is in the covariance (`._correlated`). The inflation
    is the frame jackknife's as applied (relative to that); the ratios the same jackknife's
    raw variance ratios against the independent model. Given intrinsics with a covariance
    (`BundleOptions.intrinsics_covariance`) that the fit does not refine add their share
    (`._scale.intrinsics_term`), and so does the target's size when the fit keeps the
    nominal one (`scale.term`); an estimated scale is a parameter of the fit, in `S^-1`.

    Raises:
        SolverError: If the data do not constrain the mount.
    """
    weights, lin, neq = linearize_fit(fit)
    try:
        s_inv, _, _ = covariance_blocks(neq)
    except SolverError as err:
        msg = f"bundle adjustment: {err}"
        raise SolverError(msg) from None
    blocks: tuple[FloatArray, FloatArray] | None
    try:
        blocks = frame_reduced_blocks(fit.data, lin, weights, neq)
    except SolverError:
        blocks = None
    field = _error_field(fit, estimated, (weights, lin, neq), s_inv, arm)
    model = s_inv if field is None else field[1]
    positions = None if fit.state.kin_free or field is not None else fit.data.meas_t
    jackknife = frame_jackknife(blocks)
    cov, inflation = honest_covariance(model[:6, :6], blocks, positions, jackknife)
    # What every frame shares (the camera model, the target's size) is after the jackknife:
    # the frames' scatter cannot show it.
    shared = np.zeros_like(model)
    camera = camera_term(fit, weights, intrinsics_covariance)
    if camera is not None:
        shared += camera
    if scale is not None:
        shared += scale_term(scale, fit.state.target_scale, s_inv)
    cov = cov + shared[:6, :6]
    model = model + shared
    if field is not None:
        logger.info("robot error shared by nearby poses: %s", field[0].describe())
    if inflation != (1.0, 1.0):
        logger.info(
            "covariance scaled by the frame jackknife: rotation x%.2f, translation x%.2f (variance)",
            *inflation,
        )
    k = fit.state.kin_slice
    return _Covariances(
        mount=cov,
        target=model[6:12, 6:12],
        inflation=inflation,
        rmse_px=float(np.sqrt(np.mean(lin.pix_res**2))) if fit.data.n_corners else 0.0,
        kinematic=s_inv[k, k],
        s_inv=s_inv,
        ratios=jackknife_ratios(s_inv[:6, :6], jackknife),
        field=None if field is None else field[0],
        camera_share=(0.0, 0.0) if camera is None else share(camera, cov),
        shared=shared[:6, :6],
    )


def _heldout_score(progress: Progress, fit: NoiseFit) -> tuple[float, int]:
    """The final model's internal held-out corner RMS and its folds ((NaN, 0): none ran).

    The robot-noise model choice scored it; with the kinematics calibrated (no robot-noise
    choice) the final fit is cross-validated here, on the frames it kept.
    """
    selection = progress.selection
    if selection is not None and selection.folds > 0:
        for c in selection.candidates:
            if c.model is selection.chosen:
                return c.heldout_rmse_px, selection.folds
    pix = fit.data.pixel_frames
    if not fit.state.kin_free or len(pix) < MIN_CV_FRAMES:
        return float("nan"), 0
    fold_of, folds = fold_assignment(fit.data, progress.problem.options.cv_folds)
    try:
        mse = cv_scores(fit, fold_of, folds)[pix]
    except SolverError:
        return float("nan"), 0
    return float(np.sqrt(np.mean(mse))), folds


def _robot_calibration(
    progress: Progress, fit: NoiseFit, kin_cov: FloatArray
) -> RobotCalibration | None:
    """The kinematic corrections (an empty set when the choice kept the nominal model).

    None when the fit had no joints and arm model.
    """
    kin = fit.data.kin
    selection = progress.kinematics
    if kin is None or selection is None:
        return None
    return RobotCalibration(
        model=kin.arm,
        kind=selection.chosen,
        parameters=fit.state.kin_free,
        values=fit.state.kin,
        covariance=kin_cov,
        reason=selection.reason,
    )


def finish(progress: Progress) -> BundleResult:
    """Stage 6: final fit, covariance and per-frame evidence of the solve."""
    problem = progress.problem
    fit = run_fit(progress.fit, problem.options.max_iterations, final=True)
    scale = measure_scale(fit)
    if scale is not None and scale.rejects_nominal:
        # The data measure another size than the nominal one: the final fit estimates it
        # (under its prior). The noise levels and the robot model stay those chosen at the
        # nominal size: re-estimating them with the size free can flip a real data set's
        # noise regime (Tabb's: exact robot to deflated, the scale then moving against its
        # own measurement); at the nominal size they hold the size's error, which only widens
        # the bar.
        free = dataclasses.replace(fit, state=fit.state.with_target_scale(1.0))
        fit = run_fit(free, problem.options.max_iterations, final=True)
        progress = progress.warned(scale.finding)
    covs = _covariances(
        fit,
        progress.estimated,
        problem.options.intrinsics_covariance,
        scale,
        arm=problem.motion_class is MotionClass.SIX_DOF,
    )
    if scale is not None and fit.state.target_scale is not None:
        scale = scale.estimated(fit.state.target_scale, covs.s_inv[-1, -1])
    cov = covs.mount
    observed, folds = _heldout_score(progress, fit)
    expected = expected_heldout_rmse_px(fit, covs.s_inv, folds) if folds else float("nan")
    info = fit.info
    if info is not None and not info.success:
        progress = progress.warned(f"final fit did not converge: {info.message}")
    statuses = frame_statuses(progress, fit, _final_tests(progress, fit))
    corrections = [Pose.identity()] * problem.data_all.n_frames
    for k, i in enumerate(progress.active):
        d = fit.state.delta[k]
        corrections[i] = Pose.from_rotvec(d[:3], d[3:])
    levels = fit.levels if problem.has_pixels else fit.levels.replace(pixel_noise_px=0.0)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    names = parameter_names(problem.setup)
    for u in problem.unobservable:
        if names.index(u.parameter) < 6:
            std[names.index(u.parameter)] = np.nan
    result = BundleResult(
        setup=problem.setup,
        mount=fit.state.mount,
        target_pose=fit.state.target_pose,
        covariance=cov,
        target_covariance=covs.target,
        std_rot_rad=std[:3],
        std_trans_m=std[3:6],
        noise=levels,
        noise_estimated=tuple(sorted(progress.estimated)),
        robot_model=progress.robot_model,
        model_selection=progress.selection,
        frames=statuses,
        robot_corrections=tuple(corrections),
        rmse_px=covs.rmse_px,
        iterations=fit.iterations,
        success=bool(info.success) if info is not None else False,
        message=info.message if info is not None else "",
        warnings=progress.warnings,
        camera=camera_of(fit.data, fit.state),
        intrinsics_refined=progress.intrinsics_refined,
        covariance_inflation=covs.inflation,
        jackknife_ratio=covs.ratios,
        robot_error_field=covs.field,
        target_scale=scale,
        shared_covariance=covs.shared,
        camera_share=covs.camera_share,
        robot_calibration=_robot_calibration(progress, fit, covs.kinematic),
        heldout_rmse_px=observed,
        expected_heldout_rmse_px=expected,
        kinematics=progress.kinematics,
        motion_class=problem.motion_class,
        unobservable=problem.unobservable,
        priors=problem.options.priors,
    )
    logger.info(
        "bundle (%s): %d/%d frames, rmse %.3f px, robot model %s",
        problem.setup.value,
        len(progress.active),
        problem.data_all.n_frames,
        covs.rmse_px,
        progress.robot_model.value,
    )
    return result


__all__ = ["finish", "frame_statuses"]
