"""Stages 1-5 of the bundle adjustment (numbered as in `handeye.solvers.bundle`).

Each stage takes the previous stage's `Progress` and returns a new one:

- `robust_start` (1): warm-up fit, free per-frame corrections, starting noise levels;
- `screen_frames` (2-3): median-based robot noise alternated with the fit, outlier frames
  rejected one at a time;
- `fit_variance_components` (4): plain variance components on the kept frames, then
  `recheck_frames` (the last outlier check of 3, at those tighter levels) and
  `add_intrinsics` (4, with `refine_intrinsics`);
- `choose_robot_model` (5): the robot-noise model by internal cross-validation, and whether
  refined intrinsics predict held-out corners better than the given ones.

Stage 6 (final fit, covariance, evidence) is `._finish`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Sequence

import numpy as np

from handeye._types import FloatArray, IntArray
from handeye.errors import SolverError
from handeye.solvers.bundle._lm import covariance_blocks, levenberg_marquardt
from handeye.solvers.bundle._model import ModelData, ModelState, intrinsics_vector, linearize
from handeye.solvers.bundle._noise import (
    NoiseFit,
    iterate_variance_components,
    linearize_fit,
    robust_scale,
    variance_component_fits,
)
from handeye.solvers.bundle._problem import Problem, Progress
from handeye.solvers.bundle._robust import (
    MIN_CORNERS_TESTED,
    FrameTests,
    failing_frames,
    fit_frame_tests,
    free_corrections,
    max_rejections,
    pnp_corrections,
    screen_robot_noise,
)
from handeye.solvers.bundle._selection import (
    SELECTION_MIN_GAIN,
    select_robot_model,
    selection_score,
)
from handeye.solvers.bundle._types import BundleOptions, ModelSelection, NoiseLevels, RobotModel

logger = logging.getLogger(__name__)

ROT = slice(0, 3)
"""Rotation block of a robot correction or pose residual."""

TRANS = slice(3, 6)
"""Translation block of a robot correction or pose residual."""

MIN_START_ROBOT_ROT_RAD = 1e-5
"""Smallest starting robot rotation noise (unless the free fits show exact data)."""

MIN_START_ROBOT_TRANS_M = 1e-5
"""Smallest starting robot translation noise (unless the free fits show exact data)."""

MIN_START_POSE_NOISE = 1e-12
"""Smallest starting noise of pose-only observations (radians or metres)."""

MIN_START_PIXEL_PX = 1e-6
"""Starting pixel noise when the free fits leave no residual."""

WARM_MIN_PX = 1e-3
"""Smallest pixel scale of the warm-up fit."""

RAYLEIGH_MEDIAN = 1.1774
"""Median of the norm of a unit 2-D Gaussian (`sqrt(2 ln 2)`), for the warm-up pixel scale."""

EXACT_DATA_TOL = 1e-12
"""Free corrections below this (rad, m) mean noise-free robot data."""

INTRINSICS_MAX_REL_FOCAL_STD = 0.01
"""Refined intrinsics are kept only if the focal lengths' relative std is at most this."""

INTRINSICS_MAX_REL_CENTRE_STD = 0.02
"""... and the principal point's std is at most this fraction of the image size."""

INTRINSICS_MAX_SHIFT_SIGMA = 10.0
"""Refined fx, fy, cx or cy further than this many standard deviations of the image-only
calibration from it are refused: the images alone determine them that well, so what pulls
them is the robot chain (kinematic error), not the camera. Image-only standard deviations are
optimistic by a factor of 2-3, hence the wide margin (Tabb DS1: cx pulled by 108 px)."""

MAX_REFINED_DISTORTION_TERMS = 5
"""Refinable distortion terms (k1, k2, p1, p2, k3)."""

MIXED_FRAMES_WARNING = "mixed corner and pose-only frames: robot noise is estimated from all frames"


# ---- 1. robust start --------------------------------------------------------------------------
def _given_levels(options: BundleOptions) -> NoiseLevels:
    """The options' noise levels, defaults where they are to be estimated."""
    return NoiseLevels(
        pixel_noise_px=options.pixel_noise_px or 1.0,
        robot_trans_noise_m=options.robot_trans_noise_m or 0.0,
        robot_rot_noise_rad=options.robot_rot_noise_rad or 0.0,
        pose_trans_noise_m=options.pose_trans_noise_m or 1e-3,
        pose_rot_noise_rad=options.pose_rot_noise_rad or 1e-3,
    )


def _warm_up(
    data: ModelData, state: ModelState, given: NoiseLevels, options: BundleOptions
) -> tuple[ModelState, int]:
    """Fit with the robot as given (exact when unknown) and a pixel scale matching the start.

    The scale keeps the Huber loss quadratic far from the solution.

    Returns:
        (the fitted state, its iterations).
    """
    norms = np.linalg.norm(linearize(data, state, jacobian=False).pix_res, axis=1)
    warm_px = max(float(np.median(norms)) / RAYLEIGH_MEDIAN, WARM_MIN_PX)
    state, info = levenberg_marquardt(
        data,
        state,
        given.replace(pixel_noise_px=warm_px).weights(options.huber_k),
        max_iterations=options.max_iterations,
    )
    return state, info.iterations


def _start_pixel_noise(data: ModelData, free_ssr: FloatArray) -> float:
    """Robust pixel noise from the free fits (median over frames of SSR / dof)."""
    counts = data.corners_per_frame()
    ok = counts >= MIN_CORNERS_TESTED
    dof = np.maximum(2 * counts[ok] - 6, 1)
    per_frame = free_ssr[ok] / dof
    # Median of chi2(d)/d is about (1 - 2/(9d))^3 (Wilson-Hilferty).
    median_ratio = float(np.median((1.0 - 2.0 / (9.0 * dof)) ** 3)) if dof.size else 1.0
    var0 = float(np.median(per_frame)) / median_ratio if per_frame.size else 1.0
    return math.sqrt(var0) if var0 > 0.0 and math.isfinite(var0) else MIN_START_PIXEL_PX


def _block_scale(free_delta: FloatArray, frames: IntArray, block: slice) -> float:
    """Robust sigma of one block of the free corrections of some frames."""
    return robust_scale(np.sum(free_delta[frames, block] ** 2, axis=1))


def _start_levels(
    problem: Problem, data: ModelData, free_delta: FloatArray, free_ssr: FloatArray
) -> tuple[NoiseLevels, frozenset[str]]:
    """Starting noise levels and the names of those to estimate.

    Robot and pose noise are confounded per frame: with pose-only frames the pose noise is
    estimated, the robot noise only when corner frames are present too.
    """
    options = problem.options
    changes: dict[str, float] = {}
    estimate: set[str] = set()
    if options.pixel_noise_px is None and problem.has_pixels:
        changes["pixel_noise_px"] = _start_pixel_noise(data, free_ssr)
        estimate.add("pixel_noise_px")
    if problem.pose_only:
        for name, block in (("pose_rot_noise_rad", ROT), ("pose_trans_noise_m", TRANS)):
            if getattr(options, name) is None:
                scale = _block_scale(free_delta, data.pose_frame, block)
                changes[name] = max(scale, MIN_START_POSE_NOISE)
                estimate.add(name)
    if not problem.pose_only or problem.has_pixels:
        frames = (
            data.pixel_frames if not problem.pose_only else np.arange(data.n_frames, dtype=np.int64)
        )
        for name, block, floor in (
            ("robot_rot_noise_rad", ROT, MIN_START_ROBOT_ROT_RAD),
            ("robot_trans_noise_m", TRANS, MIN_START_ROBOT_TRANS_M),
        ):
            if getattr(options, name) is None:
                scale = _block_scale(free_delta, frames, block)
                changes[name] = 0.0 if scale < EXACT_DATA_TOL else max(scale, floor)
                if changes[name] > 0.0:
                    estimate.add(name)
    return _given_levels(options).replace(**changes), frozenset(estimate)


def robust_start(problem: Problem) -> Progress:
    """Stage 1: warm-up fit and robust starting noise levels from per-frame free fits."""
    options = problem.options
    data = problem.data_all.subset(list(problem.usable))
    state = ModelState.from_poses(problem.init_mount, problem.init_target, data.n_frames)
    given = _given_levels(options)
    iterations = 0
    if problem.has_pixels:
        state, iterations = _warm_up(data, state, given, options)
    pnp_local = {k: problem.pnp[i] for k, i in enumerate(problem.usable) if i in problem.pnp}
    start = pnp_corrections(data, state, pnp_local)
    probe = given.replace(pixel_noise_px=1.0).weights(math.inf)
    free_delta, free_ssr, _ = free_corrections(data, state, probe, start)
    levels, estimate = _start_levels(problem, data, free_delta, free_ssr)
    fit = NoiseFit(
        data=data,
        state=state,
        levels=levels,
        estimate=estimate,
        huber_k=options.huber_k,
        iterations=iterations,
    )
    mixed = problem.pose_only and problem.has_pixels
    return Progress(
        problem=problem,
        fit=fit,
        active=problem.usable,
        estimated=estimate,
        warnings=(*problem.warnings, *((MIXED_FRAMES_WARNING,) if mixed else ())),
    )


# ---- 2-3. outlier frames and variance components -----------------------------------------------
def _reject_failing(
    progress: Progress,
    tests_at: Callable[[Progress], tuple[Progress, FrameTests]],
    refit: Callable[[Progress], Progress],
) -> tuple[Progress, FrameTests]:
    """Reject the worst failing frame and refit until none fails or the cap is reached.

    Frames still failing at the cap (`max_rejections`) become the suspects.

    Returns:
        The progress and the frame tests of its last fit.
    """
    cap = max_rejections(len(progress.problem.usable))
    while True:
        progress, tests = tests_at(progress)
        bad = failing_frames(tests, progress.fit.levels.pixel_noise_px)
        if not bad:
            return progress, tests
        if len(progress.rejected) >= cap:
            suspects = tuple((progress.active[i], reason) for i, reason, _ in bad)
            return dataclasses.replace(progress, suspects=suspects), tests
        row, reason, _ = bad[0]
        progress = refit(progress.without(row, reason, tests))


def _screened(progress: Progress) -> tuple[Progress, FrameTests]:
    fit, tests = screen_robot_noise(
        progress.fit,
        progress.robot_estimated,
        progress.pnp_local,
        progress.problem.options.max_iterations,
    )
    return dataclasses.replace(progress, fit=fit), tests


def _restart_levels(progress: Progress, tests: FrameTests) -> dict[str, float]:
    """Restart robot groups the screening put at zero where the pixels resolve half of them.

    The plain variance components then decide (they declare a group exact if the data do
    not support it).
    """
    restart: dict[str, float] = {}
    mask = tests.tested.astype(bool)
    for name in progress.robot_estimated:
        if float(getattr(progress.fit.levels, name)) == 0.0 and mask.any():
            block = ROT if name == "robot_rot_noise_rad" else TRANS
            var = np.trace(tests.obs_covariance[mask][:, block, block], axis1=1, axis2=2)
            restart[name] = math.sqrt(max(float(np.median(var)) / 3.0, 0.0))
    return restart


def screen_frames(progress: Progress) -> Progress:
    """Stages 2-3: robust robot noise levels and outlier frames (pixel noise fixed)."""
    if progress.problem.options.reject_outliers:
        progress, tests = _reject_failing(progress, _screened, lambda p: p)
        levels = progress.fit.levels.replace(**_restart_levels(progress, tests))
        progress = dataclasses.replace(
            progress, fit=dataclasses.replace(progress.fit, levels=levels)
        )
    levels = progress.fit.levels
    estimate = frozenset(
        name
        for name in progress.estimated
        if not name.startswith("robot") or float(getattr(levels, name)) > 0.0
    )
    return dataclasses.replace(progress, fit=dataclasses.replace(progress.fit, estimate=estimate))


def fit_variance_components(progress: Progress) -> Progress:
    """Stage 4: plain variance components on the kept frames (from the current levels)."""
    options = progress.problem.options
    fit = iterate_variance_components(
        progress.fit,
        robust=False,
        max_vce=options.max_vce_iterations,
        max_iterations=options.max_iterations,
    )
    return dataclasses.replace(progress, fit=fit)


def _tested(progress: Progress) -> tuple[Progress, FrameTests]:
    tests = fit_frame_tests(progress.fit, progress.pnp_local)
    return dataclasses.replace(progress, last_tests=tests), tests


def recheck_frames(progress: Progress) -> Progress:
    """The last outlier check of stage 3, at the plain levels; warn about suspect frames."""
    if progress.problem.options.reject_outliers and not progress.suspects:
        progress, _ = _reject_failing(progress, _tested, fit_variance_components)
    if not progress.suspects:
        return progress
    names = ", ".join(f"{i} ({r.value})" for i, r in progress.suspects)
    cap = max_rejections(len(progress.problem.usable))
    msg = (
        f"{len(progress.suspects)} more frame(s) look inconsistent but were kept: {names}; "
        f"rejecting them would drop more than {cap} of {len(progress.problem.usable)} frames. "
        f"Check the robot-pose/image pairing, the intrinsics and the noise model"
    )
    if msg in progress.warnings:  # a second check (after the kinematics changed) found the same
        return progress
    logger.warning(msg)
    return progress.warned(msg)


# ---- 4. intrinsics ----------------------------------------------------------------------------
def _undetermined_intrinsics(fit: NoiseFit, s_inv: FloatArray, start: FloatArray) -> str:
    """Why refined intrinsics are not determined by the views ("" when they are)."""
    std = np.sqrt(np.maximum(np.diag(s_inv)[fit.state.intrinsics_slice], 0.0))
    values = fit.state.intrinsics if fit.state.intrinsics is not None else start
    rel_f = float(np.max(std[:2] / np.abs(values[:2])))
    rel_c = max(std[2] / fit.data.camera.width, std[3] / fit.data.camera.height)
    if rel_f > INTRINSICS_MAX_REL_FOCAL_STD or rel_c > INTRINSICS_MAX_REL_CENTRE_STD:
        return (
            f"focal length std {100 * rel_f:.2g} % (expected <= "
            f"{100 * INTRINSICS_MAX_REL_FOCAL_STD:g} %), principal point std "
            f"{100 * rel_c:.2g} % of the image (expected <= "
            f"{100 * INTRINSICS_MAX_REL_CENTRE_STD:g} %)"
        )
    return ""


_INTRINSIC_NAMES = ("fx", "fy", "cx", "cy")


def _pulled_intrinsics(fit: NoiseFit, start: FloatArray, image_std: Sequence[float]) -> str:
    """Why refined intrinsics disagree with the image-only calibration ("" when they agree)."""
    if fit.state.intrinsics is None:
        return ""
    shift = np.asarray(fit.state.intrinsics[:4]) - np.asarray(start[:4])
    std = np.asarray(image_std, dtype=np.float64)
    # A std of 0 is a parameter the image-only calibration held fixed: nothing to compare.
    z = np.where(std > 0.0, np.abs(shift) / np.where(std > 0.0, std, 1.0), 0.0)
    k = int(np.argmax(z))
    if z[k] <= INTRINSICS_MAX_SHIFT_SIGMA:
        return ""
    name = _INTRINSIC_NAMES[k]
    return (
        f"the robot poses pull {name} from {start[k]:.1f} to {start[k] + shift[k]:.1f} px, "
        f"{z[k]:.0f} standard deviations of the image-only calibration (expected <= "
        f"{INTRINSICS_MAX_SHIFT_SIGMA:g}): robot error, not the camera"
    )


def try_intrinsics(fit: NoiseFit, options: BundleOptions) -> tuple[NoiseFit, str | None]:
    """Add the intrinsics to the fit when the views determine them.

    Returns:
        (the fit with intrinsics and None, or - when they are not determined - the fit as
        given, with the iterations spent on the attempt, and the warning why).
    """
    n_dist = fit.data.camera.dist.size
    if fit.data.n_corners == 0:
        return fit, "refine_intrinsics: no corner frames; intrinsics kept fixed"
    if n_dist > MAX_REFINED_DISTORTION_TERMS:
        msg = (
            f"refine_intrinsics: expected <= {MAX_REFINED_DISTORTION_TERMS} distortion terms, "
            f"got {n_dist}; intrinsics kept fixed"
        )
        return fit, msg
    start = intrinsics_vector(fit.data.camera)
    estimate = fit.estimate
    if "pixel_noise_px" in fit.groups:
        estimate = frozenset(
            name
            for name in fit.estimate | {"pixel_noise_px"}
            if not name.startswith("robot") or float(getattr(fit.levels, name)) > 0.0
        )
    trial = dataclasses.replace(fit, state=fit.state.with_intrinsics(start), estimate=estimate)
    # Fit tentatively, then check that the refined intrinsics are determined.
    latest = trial
    try:
        for step in variance_component_fits(
            trial,
            robust=False,
            max_vce=options.max_vce_iterations,
            max_iterations=options.max_iterations,
        ):
            latest = step
        _, _, neq = linearize_fit(latest)
        s_inv, _, _ = covariance_blocks(neq)
    except SolverError as err:
        reason, pulled = str(err), ""
    else:
        reason = _undetermined_intrinsics(latest, s_inv, start)
        pulled = (
            ""
            if reason or options.intrinsics_std is None
            else (_pulled_intrinsics(latest, start, options.intrinsics_std))
        )
    if not reason and not pulled:
        return latest, None
    why = f"the views do not determine the intrinsics ({reason})" if reason else pulled
    msg = f"refine_intrinsics: {why}; intrinsics kept fixed"
    logger.warning(msg)
    kept = dataclasses.replace(
        latest, state=fit.state, levels=fit.levels, estimate=fit.estimate, info=fit.info
    )
    return kept, msg


def add_intrinsics(progress: Progress) -> Progress:
    """Stage 4: refine fx, fy, cx, cy, k1, k2, p1, p2, k3 too (with `refine_intrinsics`)."""
    if not progress.problem.options.refine_intrinsics:
        return progress
    fit, warning = try_intrinsics(progress.fit, progress.problem.options)
    if warning is not None:
        return dataclasses.replace(progress, fit=fit).warned(warning)
    return dataclasses.replace(progress, fit=fit, fixed_fit=progress.fit, intrinsics_refined=True)


# ---- 5. robot-noise model -----------------------------------------------------------------------
def _keep_given_intrinsics(progress: Progress) -> Progress:
    """Keep the given intrinsics unless the refined ones predict held-out corners better.

    "Better" means by `SELECTION_MIN_GAIN` of the mean squared error, each scored under its
    own robot-noise model choice.
    """
    options = progress.problem.options
    fixed_fit = progress.fixed_fit
    selection = progress.selection
    if fixed_fit is None or selection is None:
        return progress
    fixed_fit, fixed_selection = _robot_selection(fixed_fit, options)
    # The chosen robot model can pull the intrinsics further than the tentative fit did
    # (trusting the robot more moves its error into the camera): check them again.
    start = intrinsics_vector(progress.fit.data.camera)
    std = options.intrinsics_std
    pulled = "" if std is None else _pulled_intrinsics(progress.fit, start, std)
    refined_score = selection_score(progress.fit, selection, cv_folds=options.cv_folds)
    fixed_score = selection_score(fixed_fit, fixed_selection, cv_folds=options.cv_folds)
    if not pulled and not refined_score**2 > (1.0 - SELECTION_MIN_GAIN) * fixed_score**2:
        return progress
    msg = (
        f"refine_intrinsics: {pulled} (held-out corners {refined_score:.3f} px refined vs "
        f"{fixed_score:.3f} px given); the given intrinsics are kept"
        if pulled
        else f"refine_intrinsics: refined intrinsics do not predict held-out corners clearly "
        f"better ({refined_score:.3f} px vs {fixed_score:.3f} px, expected a "
        f"{100 * SELECTION_MIN_GAIN:.0f} % lower MSE); the given intrinsics are kept"
    )
    logger.info(msg)
    fit = dataclasses.replace(fixed_fit, iterations=fixed_fit.iterations + progress.fit.iterations)
    return dataclasses.replace(
        progress,
        fit=fit,
        selection=fixed_selection,
        robot_model=fixed_selection.chosen,
        intrinsics_refined=False,
    ).warned(msg)


def _robot_selection(fit: NoiseFit, options: BundleOptions) -> tuple[NoiseFit, ModelSelection]:
    """The robot-noise model by cross-validation, or the VCE estimate with the arm calibrated.

    The candidates other than the VCE estimate stand in for a systematic kinematic error; with
    the kinematics calibrated, what remains is the arm's repeatability, which the VCE
    estimates. Choosing among them anyway picked a deflated robot on 1 of 20 simulated UR10e
    cells and moved the mount 3x its bound (bench_kinematics).
    """
    if not fit.state.kin_free:
        return select_robot_model(
            fit, cv_folds=options.cv_folds, max_iterations=options.max_iterations
        )
    model = RobotModel.EXACT if fit.levels.robot_exact else RobotModel.ESTIMATED
    return fit, ModelSelection(
        chosen=model,
        folds=0,
        candidates=(),
        reason="the arm's kinematics are calibrated: the variance-component estimate of the "
        "remaining robot noise is kept",
    )


def choose_robot_model(progress: Progress) -> Progress:
    """Stage 5: the robot-noise model by cross-validation, unless the noise is given."""
    options = progress.problem.options
    robot_given = (
        options.robot_rot_noise_rad is not None and options.robot_trans_noise_m is not None
    )
    if robot_given:
        return dataclasses.replace(progress, robot_model=RobotModel.GIVEN)
    if progress.problem.pose_only or not options.select_robot_model:
        exact = progress.fit.levels.robot_exact
        model = RobotModel.EXACT if exact else RobotModel.ESTIMATED
        return dataclasses.replace(progress, robot_model=model)
    fit, selection = _robot_selection(progress.fit, options)
    progress = dataclasses.replace(
        progress, fit=fit, selection=selection, robot_model=selection.chosen
    )
    return _keep_given_intrinsics(progress)


__all__ = [
    "INTRINSICS_MAX_REL_CENTRE_STD",
    "INTRINSICS_MAX_REL_FOCAL_STD",
    "add_intrinsics",
    "choose_robot_model",
    "fit_variance_components",
    "recheck_frames",
    "robust_start",
    "screen_frames",
    "try_intrinsics",
]
