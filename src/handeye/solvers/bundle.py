"""Hand-eye bundle adjustment with pixel noise and robot-pose noise (`solve_bundle`).

Model:
    One chain for both setups, `Y = G_i X C_i` with `C_i = camera_T_target[i]`:
    eye-in-hand `G_i = base_T_flange[i]`, `X = flange_T_camera`, `Y = base_T_target`;
    eye-to-hand `G_i = inv(base_T_flange[i])`, `X = base_T_camera`, `Y = flange_T_target`.

    The measured flange pose `M_i` is corrected in the flange frame, `base_T_flange_i =
    M_i (Exp(d_r), d_t)`, with prior `d_i = (d_r, d_t) ~ N(0, diag(s_r^2 I3, s_t^2 I3))`.
    Corner j of frame i is observed at `u_ij = project(K, dist, C_i(X, Y, d_i) P_j) + e`,
    `e ~ N(0, s_px^2 I2)`, with a Huber loss on each corner's residual norm (threshold
    `huber_k s_px`, applied by iterative re-weighting). Pose-only frames (`camera_T_target`
    given without corners) contribute `log(C~_i^-1 C_i(X, Y, d_i))` with their own rotation and
    translation noise. The estimate is the MAP over X (6), Y (6), every d_i (6) and optionally
    the intrinsics (fx, fy, cx, cy, k1, k2, p1, p2, k3):

        min  sum_ij rho(|u_ij - u^_ij|) / s_px^2 + sum_i |pose res_i|^2_W + sum_i d_i^T P d_i.

    Solver: Levenberg-Marquardt on the manifold (`X <- (Exp(w) R_X, t_X + v)`) with analytic
    Jacobians and a Schur complement eliminating each frame's 6x6 correction block
    (`handeye.solvers._bundle_model`, `handeye.solvers._lm`); cost linear in frames.

Stages of `solve_bundle`:
    1. Start: a warm-up fit from the given X, Y with the robot exact (unless its noise is
       given) and a pixel scale matching the residuals; per-frame free fits (each frame's own
       best correction, the PnP floor) give a robust pixel noise (median over frames) and an
       upper-biased robot noise.
    2. Screening: robust robot noise levels from the free corrections (`robust_robot_sigma`,
       a median equation with 50 % breakdown), alternated with the fit, pixel noise fixed.
    3. Outlier frames (`handeye.solvers.robust`): the worst frame failing the robot-pose or
       pixel test is rejected, then stages 2-3 repeat, within the caps; a last check follows
       stage 4.
    4. Plain variance components (`handeye.solvers.noise`) on the kept frames, started from the
       screening estimates; optional intrinsics (fx, fy, cx, cy, k1,
       k2, p1, p2, k3 as global parameters), kept only if the views determine them (focal and
       principal-point standard deviations) and - when the robot model is cross-validated -
       only if they predict held-out corners clearly better than the given intrinsics.
    5. Robot-noise model choice (`handeye.solvers._selection`): internal K-fold
       cross-validation over candidate models (the VCE estimate, deflated x0.1, inflated x3,
       and an isotropic variant with rotation and translation noise matched at the target
       distance; not the exact robot, which pushes a systematic kinematic error wholly into
       the mount). Each is
       fitted on all frames with its own re-estimated pixel noise; each fold's training fit is
       then one exact Gauss-Newton step on the reduced system without the held-out frames'
       terms, and the held-out corners are predicted through their measured robot poses. The
       VCE estimate stays unless another candidate predicts clearly better: by
       `SELECTION_MIN_GAIN` of its mean squared error and by more than `SELECTION_Z` standard
       errors of the paired per-frame differences. Random robot noise (the VCE model is then
       right) gives a few per cent at most; systematic errors of real robots tens of per cent,
       in favour of trusting the robot more (the deflated model).
    6. Covariance of the fitted model: the mount block of the inverse reduced information
       matrix (Y, d and intrinsics marginalised by the Schur complement), with the estimated
       noise levels and robot priors; its rotation / translation blocks are scaled up when a
       frame-level jackknife shows the frames disagreeing more than the noise model predicts
       (systematic robot errors; `handeye.solvers._honesty`).

Conventions:
    Covariances are of the perturbation `X_true = (Exp(w) R^, t^ + v)`: `w` in radians about the
    parent frame's axes (flange for eye-in-hand, base for eye-to-hand), `v` in metres; order
    (w, v). `std_rot_rad`, `std_trans_m` are the square roots of the diagonal.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence

import numpy as np

from handeye._types import FloatArray
from handeye.camera import CameraModel
from handeye.errors import DegenerateMotionError, InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.setup import Setup
from handeye.solvers import _bundle_model as bm
from handeye.solvers._bundle_stages import (
    check_bundle_motion,
    consensus_target,
    pnp_pose,
    robust_scale,
    try_intrinsics,
)
from handeye.solvers._bundle_types import BundleOptions, BundleResult
from handeye.solvers._honesty import honest_covariance
from handeye.solvers._lm import (
    covariance_blocks,
    frame_reduced_blocks,
    levenberg_marquardt,
    normal_equations,
)
from handeye.solvers._selection import (
    SELECTION_MIN_GAIN,
    ModelCandidate,
    ModelSelection,
    RobotModel,
    select_robot_model,
    selection_score,
)
from handeye.solvers.noise import (
    NoiseFit,
    NoiseLevels,
    iterate_variance_components,
    run_fit,
)
from handeye.solvers.robust import (
    FrameReason,
    FrameStatus,
    FrameTests,
    failing_frames,
    fit_frame_tests,
    frame_statuses,
    free_corrections,
    max_rejections,
    pnp_corrections,
    screen_robot_noise,
)
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)

MIN_FRAMES = 3
"""Fewest frames a bundle adjustment accepts."""

MIN_START_ROBOT_ROT_RAD = 1e-5
"""Smallest starting robot rotation noise (unless the free fits show exact data)."""

MIN_START_ROBOT_TRANS_M = 1e-5
"""Smallest starting robot translation noise (unless the free fits show exact data)."""

WARM_MIN_PX = 1e-3
"""Smallest pixel scale of the warm-up fit."""

EXACT_DATA_TOL = 1e-12
"""Free corrections below this (rad, m) mean noise-free robot data."""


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

    Returns:
        The mount, target pose, covariance, noise levels, robot model and per-frame evidence.

    Raises:
        InvalidInputError: If the inputs are malformed.
        DegenerateMotionError: Fewer than 3 usable frames, pure translations or rotations
            about one axis.
        SolverError: If the data do not constrain the mount.
    """
    setup = Setup.parse(setup)
    if len(base_T_flange) != len(observations):
        msg = (
            f"base_T_flange and observations: expected equal lengths, got "
            f"{len(base_T_flange)} and {len(observations)}"
        )
        raise InvalidInputError(msg)
    if camera_T_target is not None and len(camera_T_target) != len(observations):
        msg = (
            f"camera_T_target: expected one pose (or None) per frame ({len(observations)}), "
            f"got {len(camera_T_target)}"
        )
        raise InvalidInputError(msg)
    for name, value in (("init_mount", init_mount), ("init_target", init_target)):
        if value is not None and not isinstance(value, Pose):
            msg = f"{name}: expected a Pose, got {type(value).__name__}"
            raise InvalidInputError(msg)
    data_all = bm.build_data(setup, base_T_flange, observations, camera)
    n_all = len(observations)
    empty = [
        i for i, obs in enumerate(observations) if isinstance(obs, Detection) and len(obs) == 0
    ]
    usable = [i for i in range(n_all) if i not in set(empty)]
    if len(usable) < MIN_FRAMES:
        msg = (
            f"bundle adjustment: expected >= {MIN_FRAMES} frames with corners or poses, got "
            f"{len(usable)}; add views rotated about two non-parallel axes"
        )
        raise DegenerateMotionError(
            msg, rotation_spread_rad=0.0, n_pairs=len(usable) * (len(usable) - 1) // 2
        )
    check_bundle_motion(setup, [base_T_flange[i] for i in usable])
    warnings: list[str] = []

    # PnP poses of corner frames (for the start and the free fits).
    pnp: dict[int, Pose] = {}
    for i in usable:
        obs = observations[i]
        known = camera_T_target[i] if camera_T_target is not None else None
        if isinstance(obs, Pose):
            pnp[i] = obs
        elif known is not None:
            pnp[i] = known
        elif isinstance(obs, Detection) and len(obs) >= 4:
            try:
                pnp[i] = pnp_pose(camera, obs)
            except SolverError as err:
                logger.info("frame %d: %s", i, err)
    if init_target is None:
        keys = sorted(pnp)
        if len(keys) < 1:
            msg = "bundle adjustment: expected init_target or frames with a PnP pose, got neither"
            raise InvalidInputError(msg)
        init_target = consensus_target(
            setup, [base_T_flange[i] for i in keys], [pnp[i] for i in keys], init_mount
        )

    intr0 = bm.intrinsics_vector(camera) if options.refine_intrinsics else None
    active = list(usable)
    data = data_all.subset(active)
    state = bm.ModelState.from_poses(init_mount, init_target, data.n_frames)
    pnp_local = {k: pnp[i] for k, i in enumerate(active) if i in pnp}
    has_pixels = data.n_corners > 0
    pose_only = data.n_poses > 0

    # ---- 1. robust start ----------------------------------------------------------------
    given = NoiseLevels(
        pixel_noise_px=options.pixel_noise_px or 1.0,
        robot_trans_noise_m=options.robot_trans_noise_m or 0.0,
        robot_rot_noise_rad=options.robot_rot_noise_rad or 0.0,
        pose_trans_noise_m=options.pose_trans_noise_m or 1e-3,
        pose_rot_noise_rad=options.pose_rot_noise_rad or 1e-3,
    )
    # Warm-up: robot as given (exact when unknown), a pixel scale matching the starting
    # residuals (so that the Huber loss stays quadratic far from the solution).
    warm_iterations = 0
    if has_pixels:
        norms = np.linalg.norm(bm.linearize(data, state, jacobian=False).pix_res, axis=1)
        warm_px = max(float(np.median(norms)) / 1.1774, WARM_MIN_PX)
        state, warm_info = levenberg_marquardt(
            data,
            state,
            given.replace(pixel_noise_px=warm_px).weights(options.huber_k),
            max_iterations=options.max_iterations,
        )
        warm_iterations = warm_info.iterations
    start = pnp_corrections(data, state, pnp_local)
    probe = given.replace(pixel_noise_px=1.0).weights(math.inf)
    free_delta, free_ssr, _free_rms = free_corrections(data, state, probe, start)
    counts = data.corners_per_frame()
    if options.pixel_noise_px is None and has_pixels:
        ok = counts >= 4
        dof = np.maximum(2 * counts[ok] - 6, 1)
        per_frame = free_ssr[ok] / dof
        # Median of chi2(d)/d is about (1 - 2/(9d))^3 (Wilson-Hilferty).
        median_ratio = float(np.median((1.0 - 2.0 / (9.0 * dof)) ** 3)) if dof.size else 1.0
        var0 = float(np.median(per_frame)) / median_ratio if per_frame.size else 1.0
        sigma_px0 = math.sqrt(var0) if var0 > 0.0 and math.isfinite(var0) else 1e-6
    else:
        sigma_px0 = given.pixel_noise_px
    estimate: set[str] = set()
    if options.pixel_noise_px is None and has_pixels:
        estimate.add("pixel_noise_px")
    robot_rot0 = given.robot_rot_noise_rad
    robot_trans0 = given.robot_trans_noise_m
    if pose_only:
        # Robot and pose noise are confounded per frame: estimate the pose noise only.
        frames = data.pose_frame
        if options.pose_rot_noise_rad is None:
            s = robust_scale(np.sum(free_delta[frames, :3] ** 2, axis=1))
            given = given.replace(pose_rot_noise_rad=max(s, 1e-12))
            estimate.add("pose_rot_noise_rad")
        if options.pose_trans_noise_m is None:
            s = robust_scale(np.sum(free_delta[frames, 3:] ** 2, axis=1))
            given = given.replace(pose_trans_noise_m=max(s, 1e-12))
            estimate.add("pose_trans_noise_m")
        if has_pixels:
            warnings.append(
                "mixed corner and pose-only frames: robot noise is estimated from all frames"
            )
    if not pose_only or has_pixels:
        pix = data.pixel_frames if not pose_only else np.arange(data.n_frames)
        if options.robot_rot_noise_rad is None:
            s = robust_scale(np.sum(free_delta[pix, :3] ** 2, axis=1))
            robot_rot0 = 0.0 if s < EXACT_DATA_TOL else max(s, MIN_START_ROBOT_ROT_RAD)
            if robot_rot0 > 0.0:
                estimate.add("robot_rot_noise_rad")
        if options.robot_trans_noise_m is None:
            s = robust_scale(np.sum(free_delta[pix, 3:] ** 2, axis=1))
            robot_trans0 = 0.0 if s < EXACT_DATA_TOL else max(s, MIN_START_ROBOT_TRANS_M)
            if robot_trans0 > 0.0:
                estimate.add("robot_trans_noise_m")
    levels0 = given.replace(
        pixel_noise_px=sigma_px0, robot_rot_noise_rad=robot_rot0, robot_trans_noise_m=robot_trans0
    )
    estimated_names = tuple(sorted(estimate))
    fit = NoiseFit(
        data=data,
        state=state,
        levels=levels0,
        estimate=frozenset(estimate),
        huber_k=options.huber_k,
        iterations=warm_iterations,
    )

    # ---- 2-3. robust noise levels and outlier frames ---------------------------------------
    rejected: dict[int, tuple[FrameReason, FrameTests, int]] = {}
    cap = max_rejections(len(usable))
    suspects: list[tuple[int, FrameReason]] = []
    robot_estimated = {name for name in estimate if name.startswith("robot")}

    def reject(tests: FrameTests, local: int, reason: FrameReason) -> None:
        nonlocal active, pnp_local
        frame = active[local]
        rejected[frame] = (reason, tests, local)
        logger.info(
            "rejecting frame %d (%s): m^2 = %.1f",
            frame,
            reason.value,
            float(tests.mahalanobis_sq[local]),
        )
        keep = [k for k in range(len(active)) if k != local]
        active = [active[k] for k in keep]
        fit.data = data_all.subset(active)
        fit.state = fit.state.with_delta(fit.state.delta[keep])
        pnp_local = {k: pnp[i] for k, i in enumerate(active) if i in pnp}

    if options.reject_outliers:
        while True:
            tests = screen_robot_noise(fit, robot_estimated, pnp_local, options.max_iterations)
            bad = failing_frames(tests, fit.levels.pixel_noise_px)
            if not bad:
                break
            if len(rejected) >= cap:
                suspects = [(active[i], reason) for i, reason, _ in bad]
                break
            reject(tests, bad[0][0], bad[0][1])
        # Plain variance components next. A robot group the (noisier, median-based) screening
        # put at zero restarts where the pixels resolve half of it, so that the plain estimate
        # decides (it declares the group exact if the data do not support it).
        restart: dict[str, float] = {}
        for name in robot_estimated:
            if float(getattr(fit.levels, name)) == 0.0:
                block = slice(0, 3) if name == "robot_rot_noise_rad" else slice(3, 6)
                mask = tests.tested.astype(bool)
                if mask.any():
                    var = np.trace(tests.obs_covariance[mask][:, block, block], axis1=1, axis2=2)
                    restart[name] = math.sqrt(max(float(np.median(var)) / 3.0, 0.0))
        fit.levels = fit.levels.replace(**restart)
    fit.estimate = frozenset(
        name
        for name in estimate
        if not name.startswith("robot") or float(getattr(fit.levels, name)) > 0.0
    )
    iterate_variance_components(
        fit, robust=False, max_vce=options.max_vce_iterations, max_iterations=options.max_iterations
    )
    last_tests: FrameTests | None = None
    if options.reject_outliers and not suspects:
        # A last check at the plain estimates (they can be tighter than the robust ones).
        while True:
            tests = fit_frame_tests(fit, pnp_local)
            last_tests = tests
            bad = failing_frames(tests, fit.levels.pixel_noise_px)
            if not bad:
                break
            if len(rejected) >= cap:
                suspects = [(active[i], reason) for i, reason, _ in bad]
                break
            reject(tests, bad[0][0], bad[0][1])
            iterate_variance_components(
                fit,
                robust=False,
                max_vce=options.max_vce_iterations,
                max_iterations=options.max_iterations,
            )
    if suspects:
        names = ", ".join(f"{i} ({r.value})" for i, r in suspects)
        msg = (
            f"{len(suspects)} more frame(s) look inconsistent but were kept: {names}; rejecting "
            f"them would drop more than {cap} of {len(usable)} frames. Check the robot-pose/"
            f"image pairing, the intrinsics and the noise model"
        )
        logger.warning(msg)
        warnings.append(msg)

    # ---- 4. intrinsics ------------------------------------------------------------------
    intrinsics_refined = False
    fixed_fit: NoiseFit | None = None
    if options.refine_intrinsics:
        fixed_fit = dataclasses.replace(fit, groups=dict(fit.groups))
        intrinsics_refined = try_intrinsics(fit, intr0, options, warnings)
        if not intrinsics_refined:
            fixed_fit = None

    # ---- 5. robot-noise model (and whether refined intrinsics predict better) -------------
    selection: ModelSelection | None = None
    robot_model = RobotModel.GIVEN
    robot_given = (
        options.robot_rot_noise_rad is not None and options.robot_trans_noise_m is not None
    )
    if not robot_given and not pose_only and options.select_robot_model:
        selection = select_robot_model(
            fit, cv_folds=options.cv_folds, max_iterations=options.max_iterations
        )
        robot_model = selection.chosen
        if fixed_fit is not None:
            fixed_selection = select_robot_model(
                fixed_fit, cv_folds=options.cv_folds, max_iterations=options.max_iterations
            )
            refined_score = selection_score(fit, selection, cv_folds=options.cv_folds)
            fixed_score = selection_score(fixed_fit, fixed_selection, cv_folds=options.cv_folds)
            if refined_score**2 > (1.0 - SELECTION_MIN_GAIN) * fixed_score**2:
                fixed_fit.iterations += fit.iterations
                fit = fixed_fit
                selection = fixed_selection
                robot_model = selection.chosen
                intrinsics_refined = False
                msg = (
                    f"refine_intrinsics: refined intrinsics do not predict held-out corners clearly "
                    f"better ({refined_score:.3f} px vs {fixed_score:.3f} px, expected a "
                    f"{100 * SELECTION_MIN_GAIN:.0f} % lower MSE); the given intrinsics are kept"
                )
                logger.info(msg)
                warnings.append(msg)
    elif not robot_given:
        robot_model = RobotModel.EXACT if fit.levels.robot_exact else RobotModel.ESTIMATED

    # ---- 6. covariance and evidence ----------------------------------------------------------
    run_fit(fit, options.max_iterations, final=True)
    weights = fit.levels.weights(fit.huber_k)
    lin = bm.linearize(fit.data, fit.state)
    neq = normal_equations(fit.data, fit.state, lin, weights)
    try:
        s_inv, _, _ = covariance_blocks(neq)
    except SolverError as err:
        msg = f"bundle adjustment: {err}"
        raise SolverError(msg) from None
    info = fit.info
    if info is not None and not info.success:
        warnings.append(f"final fit did not converge: {info.message}")
    unchanged = (
        last_tests is not None
        and robot_model in (RobotModel.ESTIMATED, RobotModel.EXACT, RobotModel.GIVEN)
        and (selection is None or selection.chosen is RobotModel.ESTIMATED or selection.folds == 0)
        and not intrinsics_refined
    )
    final_tests = (
        last_tests
        if unchanged and last_tests is not None
        else fit_frame_tests(fit, pnp_local, last_tests)
    )
    statuses = frame_statuses(
        data_all=data_all,
        fit=fit,
        active=active,
        empty=empty,
        rejected=rejected,
        suspects=dict(suspects),
        final_tests=final_tests,
        pnp=pnp,
    )
    corrections = [Pose.identity()] * n_all
    for k, i in enumerate(active):
        d = fit.state.delta[k]
        corrections[i] = Pose.from_rotvec(d[:3], d[3:])
    rmse = float(np.sqrt(np.mean(lin.pix_res**2))) if fit.data.n_corners else 0.0
    blocks: tuple[FloatArray, FloatArray] | None
    try:
        blocks = frame_reduced_blocks(fit.data, lin, weights, neq)
    except SolverError:
        blocks = None
    cov, inflation = honest_covariance(s_inv[:6, :6], blocks)
    if inflation != (1.0, 1.0):
        logger.info(
            "covariance scaled by the frame jackknife: rotation x%.2f, translation x%.2f (variance)",
            *inflation,
        )
    result = BundleResult(
        setup=setup,
        mount=fit.state.mount,
        target_pose=fit.state.target_pose,
        covariance=cov,
        target_covariance=s_inv[6:12, 6:12],
        std_rot_rad=np.sqrt(np.maximum(np.diag(cov)[:3], 0.0)),
        std_trans_m=np.sqrt(np.maximum(np.diag(cov)[3:6], 0.0)),
        noise=fit.levels if has_pixels else fit.levels.replace(pixel_noise_px=0.0),
        noise_estimated=estimated_names,
        robot_model=robot_model,
        model_selection=selection,
        frames=statuses,
        robot_corrections=tuple(corrections),
        rmse_px=rmse,
        iterations=fit.iterations,
        success=bool(info.success) if info is not None else False,
        message=info.message if info is not None else "",
        warnings=tuple(warnings),
        camera=bm.camera_of(fit.data, fit.state),
        intrinsics_refined=intrinsics_refined,
        covariance_inflation=inflation,
    )
    logger.info(
        "bundle (%s): %d/%d frames, rmse %.3f px, robot model %s",
        setup.value,
        len(active),
        n_all,
        rmse,
        robot_model.value,
    )
    return result


__all__ = [
    "BundleOptions",
    "BundleResult",
    "FrameReason",
    "FrameStatus",
    "ModelCandidate",
    "ModelSelection",
    "NoiseLevels",
    "RobotModel",
    "pnp_pose",
    "solve_bundle",
]

_consensus_target = consensus_target  # kept for handeye.solvers.refine
