"""The solve stage: closed-form methods (always, as comparison and start), then the solver.

`fit_prepared` returns a frozen `Fit`: the mount and target pose of the chosen solver, the
closed-form comparison, and which frames the final fit kept. Cross-validation fits its
training folds through this same function, so a held-out score is the score of exactly what
`handeye solve` runs.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from handeye._types import FloatArray
from handeye.calibration.options import DEFAULT_OPTIONS, CalibrationOptions, Solver, require_frames
from handeye.calibration.prepare import FrameStatus, PreparedFrames
from handeye.camera import CameraModel
from handeye.choices import KinematicsMode, Method, MethodFamily
from handeye.data.priors import merge_priors
from handeye.errors import HandEyeError, InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.quality import MethodAgreement, method_agreement, skipped_agreement
from handeye.solvers import MethodComparison, solve_all
from handeye.solvers.bundle import BundleOptions, BundleResult, solve_bundle
from handeye.solvers.chain import spread_indices
from handeye.solvers.motion import ClassStart, class_start, skipped_comparison
from handeye.solvers.refine import RefinementResult, refine_reprojection
from handeye.solvers.results import HandEyeResult
from handeye.targets import Detection

logger = logging.getLogger(__name__)

POSE_ONLY_CAMERA = CameraModel.from_focal(1, 1, 1.0, 1.0, 0.0, 0.0)
"""Placeholder camera for data sets without pixels (the bundle then uses poses only)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Fit:
    """What the solve stage produced.

    Attributes:
        options: The options it ran with.
        method: The closed-form method taken (the result of a closed-form solver, the start
            of a refining one); None when the motion class skips them (`handeye.solvers.motion`).
        mount: The solver's `flange_T_camera` / `base_T_camera`.
        target_pose: The solver's `base_T_target` / `flange_T_target`.
        camera: The camera model of the result (refined intrinsics when the bundle kept them).
        comparison: Every closed-form method's outcome.
        agreement: Their spread.
        covariance: 6x6 mount covariance (None for closed forms).
        refinement: The refining solver's own result (None for closed forms): a
            `BundleResult` (`bundle`) or a `RefinementResult` (`hybrid`).
        in_fit: Per used frame, whether the final fit kept it.
        frames: Status of every input frame (rejections by the solver included).
        warnings: The solver's warnings.
        joint_branch: Which of the frames' inverse-kinematics branches
            (`PreparedFrames.joint_branches`) the fit's joints are (None: recorded or none).
    """

    options: CalibrationOptions
    method: Method | None
    mount: Pose
    target_pose: Pose
    camera: CameraModel | None
    comparison: MethodComparison
    agreement: MethodAgreement
    covariance: FloatArray | None = None
    refinement: BundleResult | RefinementResult | None = None
    in_fit: tuple[bool, ...] = ()
    frames: tuple[FrameStatus, ...] = ()
    warnings: tuple[str, ...] = ()
    joint_branch: int | None = None

    @property
    def bundle(self) -> BundleResult | None:
        """The bundle adjustment's result (None for other solvers)."""
        return self.refinement if isinstance(self.refinement, BundleResult) else None

    @property
    def target_scale(self) -> float:
        """The target's size over its nominal size that the mount was solved with (1: nominal)."""
        bundle = self.bundle
        return 1.0 if bundle is None or bundle.target_scale is None else bundle.target_scale.used


def _choose_method(
    comparison: MethodComparison,
    agreement: MethodAgreement,
    *,
    family: MethodFamily | None,
    lever_m: float,
) -> Method:
    """Pick the successful method closest to the median of all methods (lever-weighted)."""
    candidates = [d for d in agreement.deviations if family is None or d.method.family is family]
    if not candidates:
        reasons = "; ".join(f"{o.method.value}: {o.reason}" for o in comparison.failed)
        msg = f"every method of the {family.value if family else 'closed-form'} family failed ({reasons})"
        raise SolverError(msg)
    best = min(
        candidates, key=lambda d: d.rotation_deviation_rad * lever_m + d.translation_deviation_m
    )
    return best.method


def _closed_forms(
    prepared: PreparedFrames, options: CalibrationOptions
) -> tuple[MethodComparison, MethodAgreement, Method, HandEyeResult]:
    """Run the closed-form methods and take the configured (or the most central) one.

    When they only start a refinement, they run on at most `START_MAX_FRAMES` frames, evenly
    spread (`handeye.solvers.chain.START_MAX_FRAMES`); the refinement uses every frame.
    """
    wanted = options.method
    methods = tuple(Method) if wanted is None else (wanted,)
    frames = (
        spread_indices(prepared.n_used) if options.solver.refines else list(range(prepared.n_used))
    )
    if len(frames) < prepared.n_used:
        logger.info(
            "closed forms on %d of %d frames, evenly spread (the %s refinement uses all)",
            len(frames),
            prepared.n_used,
            options.solver.value,
        )
    comparison = solve_all(
        [prepared.base_T_flange[i] for i in frames],
        [prepared.camera_T_target[i] for i in frames],
        setup=prepared.setup,
        methods=methods,
    )
    agreement = method_agreement(comparison)
    if wanted is not None:
        outcome = comparison.outcome(wanted)
        if outcome.failed or outcome.result is None:
            msg = f"method {wanted.value} failed: {outcome.reason}"
            raise SolverError(msg)
        return comparison, agreement, wanted, outcome.result
    lever = float(np.median([np.linalg.norm(c.translation) for c in prepared.camera_T_target]))
    chosen = _choose_method(comparison, agreement, family=options.solver.family, lever_m=lever)
    result = comparison.outcome(chosen).result
    if result is None:  # pragma: no cover - _choose_method only returns successful methods
        msg = f"method {chosen.value} produced no result"
        raise SolverError(msg)
    return comparison, agreement, chosen, result


def _hybrid(
    prepared: PreparedFrames, options: CalibrationOptions, start: HandEyeResult | ClassStart
) -> tuple[RefinementResult, tuple[bool, ...], tuple[FrameStatus, ...]]:
    detections = prepared.detections
    if prepared.camera is None or any(d is None for d in detections):
        msg = (
            f"solver {options.solver.value}: expected corners in every frame (it minimises pixel "
            "reprojection error); this data set has pose-only frames: use --solver bundle"
        )
        raise InvalidInputError(msg)
    hybrid = refine_reprojection(
        setup=prepared.setup,
        base_T_flange=prepared.base_T_flange,
        detections=[d for d in detections if d is not None],
        camera=prepared.camera,
        init_mount=start.mount,
        camera_T_target=prepared.camera_T_target,
        solver=options.solver,
    )
    return hybrid, (True,) * prepared.n_used, prepared.status


def _bundle_options(prepared: PreparedFrames, options: CalibrationOptions) -> BundleOptions:
    """The bundle's options, with the image-only intrinsics' uncertainty if calibrated here.

    Their covariance (propagated into the mount's when not refined) and, with
    `refine_intrinsics`, their std (how far the refinement may pull them).
    """
    bundle = options.bundle
    intrinsics = prepared.intrinsics
    if intrinsics is None:
        return bundle
    if bundle.intrinsics_covariance is None and intrinsics.camera.dist.size <= N_DIST_PADDED:
        n = intrinsics.covariance.shape[0]
        cov = np.zeros((4 + N_DIST_PADDED, 4 + N_DIST_PADDED))
        cov[:n, :n] = intrinsics.covariance
        bundle = replace(bundle, intrinsics_covariance=tuple(tuple(row) for row in cov))
    if not bundle.refine_intrinsics or bundle.intrinsics_std:
        return bundle
    std = intrinsics.std
    return replace(bundle, intrinsics_std=(std.fx, std.fy, std.cx, std.cy))


N_DIST_PADDED = 5
"""Distortion terms of the bundle's intrinsics vector (k1 k2 p1 p2 k3; `._model`)."""


def _bundle(
    prepared: PreparedFrames, options: CalibrationOptions, start: HandEyeResult | ClassStart
) -> tuple[BundleResult, tuple[bool, ...], tuple[FrameStatus, ...]]:
    observations: list[Detection | Pose] = [
        d if d is not None else c
        for d, c in zip(prepared.detections, prepared.camera_T_target, strict=True)
    ]
    bundle = solve_bundle(
        setup=prepared.setup,
        base_T_flange=prepared.base_T_flange,
        observations=observations,
        camera=prepared.camera if prepared.camera is not None else POSE_ONLY_CAMERA,
        init_mount=start.mount,
        init_target=start.target_pose,
        camera_T_target=prepared.camera_T_target,
        options=_bundle_options(prepared, options),
        robot=prepared.robot,
        joints_rad=prepared.joints_rad or None,
    )
    rejected = {prepared.indices[f.index]: f.message for f in bundle.frames if not f.used}
    status = tuple(
        replace(s, used=False, reason=rejected[s.index]) if s.index in rejected else s
        for s in prepared.status
    )
    return bundle, tuple(f.used for f in bundle.frames), status


FULL_BRANCHES = 2
"""Configuration branches calibrated in full (noise model, held-out corners); the others are
left out by a plain least-squares calibration of the whole DH table first (their corners fit
worse: a wrong branch's joints take the DH error where it is not)."""


def _screened(
    prepared: PreparedFrames, options: CalibrationOptions, start: HandEyeResult | ClassStart
) -> list[float]:
    """Each branch's corner RMS after a plain least-squares DH calibration (robot trusted)."""
    plain = replace(
        options.bundle,
        kinematics=KinematicsMode.DH,
        select_robot_model=False,
        reject_outliers=False,
        pixel_noise_px=1.0,
        robot_trans_noise_m=0.0,
        robot_rot_noise_rad=0.0,
        huber_k=math.inf,
    )
    quick = replace(options, bundle=plain)
    scores = []
    for branch in prepared.joint_branches:
        try:
            bundle, _, _ = _bundle(replace(prepared, joints_rad=branch.joints_rad), quick, start)
        except HandEyeError:
            scores.append(math.inf)
            continue
        scores.append(bundle.rmse_px if math.isfinite(bundle.rmse_px) else math.inf)
    return scores


TWIN_RTOL = 1e-9
"""Branches whose screen scores agree to this fraction are twins (a wrist turned half a turn
each way gives the same flange poses and the same fit): one of them is calibrated in full."""


def _distinct_best(screen: list[float]) -> list[int]:
    """The `FULL_BRANCHES` best-screened branches, one of each set of twins."""
    kept: list[int] = []
    for k in sorted(range(len(screen)), key=lambda i: screen[i]):
        if not math.isfinite(screen[k]):
            break
        if all(abs(screen[k] - screen[j]) > TWIN_RTOL * screen[j] for j in kept):
            kept.append(k)
        if len(kept) == FULL_BRANCHES:
            break
    return kept or [int(np.argmin(screen))]


def _branch_bundle(
    prepared: PreparedFrames, options: CalibrationOptions, start: HandEyeResult | ClassStart
) -> tuple[BundleResult, tuple[bool, ...], tuple[FrameStatus, ...], int | None]:
    """The bundle on the joints of the branch whose calibrated arm predicts held-out frames best.

    With recorded joints (or none, or the nominal kinematics asked for) it is `_bundle` on
    them. With inverse-kinematics joints the `FULL_BRANCHES` branches whose plain DH
    calibration fits the corners best are calibrated in full, and the one with the smallest
    held-out corner RMS (`BundleResult.heldout_rmse_px`, frames predicted through their
    measured poses and the branch's calibrated arm) is kept.
    """
    branches = prepared.joint_branches
    if not branches or KinematicsMode.parse(options.bundle.kinematics) is KinematicsMode.NONE:
        bundle, in_fit, frames = _bundle(prepared, options, start)
        return bundle, in_fit, frames, None
    screen = _screened(prepared, options, start) if len(branches) > FULL_BRANCHES else []
    full = _distinct_best(screen) if screen else list(range(len(branches)))
    fits = {
        k: _bundle(replace(prepared, joints_rad=branches[k].joints_rad), options, start)
        for k in full
    }
    heldout = {
        k: h if math.isfinite(h := f[0].heldout_rmse_px) else math.inf for k, f in fits.items()
    }
    best = min(full, key=lambda k: heldout[k])
    bundle, in_fit, frames = fits[best]
    calibration = bundle.robot_calibration
    if calibration is not None:
        calibration = replace(
            calibration,
            joints_source="inverse_kinematics",
            branch_heldout_rmse_px=tuple(heldout.get(k, math.nan) for k in range(len(branches))),
            branch_fit_rmse_px=tuple(screen),
            branch=best,
        )
        bundle = replace(bundle, robot_calibration=calibration)
    logger.info(
        "joints from the nominal inverse kinematics: branch %d of %d (held-out corners %s px)",
        best + 1,
        len(branches),
        ", ".join(f"{v:.3f}" for v in heldout.values()),
    )
    for k in branches[best].jumps:  # a fast joint turn on the way there: a wrist singularity
        logger.info("frame %d: its joints came past a singularity", prepared.indices[k])
    return bundle, in_fit, frames, best


def fit_options(prepared: PreparedFrames, options: CalibrationOptions) -> CalibrationOptions:
    """The options with the frames' (the data set's) priors added; the options' own win."""
    if not prepared.priors:
        return options
    priors = merge_priors(prepared.priors, options.bundle.priors)
    return replace(options, bundle=replace(options.bundle, priors=priors))


def fit_prepared(prepared: PreparedFrames, options: CalibrationOptions = DEFAULT_OPTIONS) -> Fit:
    """Solve prepared frames with the configured solver.

    The frames' priors (the data set's, `PreparedFrames.priors`) are added to the options'
    (`fit_options`): the solve and every cross-validation fold fit the same problem.

    Raises:
        NotEnoughFramesError: With fewer than 3 usable frames.
        DegenerateMotionError: If the motions do not constrain the mount.
        SolverError: If no method produces a result.
        InvalidInputError: If the solver cannot run on these frames.
    """
    require_frames(
        prepared.n_used,
        what="usable frames",
        n_total=len(prepared.status),
        reasons=[
            f"frame {s.index}: {s.reason}" for s in prepared.status if not s.used and s.reason
        ],
        hint="capture more poses with the target fully in view",
    )
    options = fit_options(prepared, options)
    motion = prepared.motion
    if motion is None:  # pragma: no cover - require_frames guarantees >= 3 frames
        msg = "fit: expected >= 2 usable frames to classify the motion"
        raise InvalidInputError(msg)
    if motion.motion_class.degenerate and options.solver is Solver.BUNDLE:
        start: HandEyeResult | ClassStart = class_start(
            prepared.setup,
            prepared.base_T_flange,
            prepared.camera_T_target,
            motion,
            options.bundle.priors,
        )
        comparison = skipped_comparison(prepared.setup, prepared.n_used, motion)
        agreement = skipped_agreement(comparison, start.mount)
        method: Method | None = None
    else:
        comparison, agreement, method, start = _closed_forms(prepared, options)
    closed_form = Fit(
        options=options,
        method=method,
        mount=start.mount,
        target_pose=start.target_pose,
        camera=prepared.camera,
        comparison=comparison,
        agreement=agreement,
        in_fit=(True,) * prepared.n_used,
        frames=prepared.status,
        warnings=tuple(start.warnings),
    )
    solver = options.solver
    if not solver.refines:
        return closed_form
    camera = prepared.camera
    refinement: BundleResult | RefinementResult
    branch: int | None = None
    if solver is Solver.BUNDLE:
        bundle, in_fit, frames, branch = _branch_bundle(prepared, options, start)
        if bundle.intrinsics_refined:
            camera = bundle.camera
        refinement = bundle
    else:
        refinement, in_fit, frames = _hybrid(prepared, options, start)
    logger.info("%s solved %d of %d frames", solver.value, sum(in_fit), len(in_fit))
    return replace(
        closed_form,
        mount=refinement.mount,
        target_pose=refinement.target_pose,
        camera=camera,
        # The reprojection refinement trusts the robot poses: its pixel-only covariance leaves
        # their error out (13 of its own sigma off on the demo's arm), so it gives no error bar.
        covariance=np.asarray(refinement.covariance) if solver is Solver.BUNDLE else None,
        refinement=refinement,
        in_fit=in_fit,
        frames=frames,
        warnings=(*start.warnings, *refinement.warnings),
        joint_branch=branch,
    )


def robot_poses(fit: Fit, prepared: PreparedFrames) -> tuple[Pose, ...]:
    """Each frame's flange pose under the fit's kinematics (the reported pose without them).

    With a kinematic calibration (`BundleResult.robot_calibration`) and the frames' joints,
    the reported `base_T_flange` moves to where the corrected arm model puts it: the poses
    the fit's mount and target pose are consistent with. `prepared` may hold other frames
    than the fit's (held-out frames of a cross-validation).
    """
    calibration = None if fit.bundle is None else fit.bundle.robot_calibration
    joints = fit_joints(fit, prepared)
    if calibration is None or not calibration.parameters or not joints:
        return prepared.base_T_flange
    return tuple(
        pose if q is None else calibration.corrected_flange(pose, q)
        for pose, q in zip(prepared.base_T_flange, joints, strict=True)
    )


def fit_joints(fit: Fit, prepared: PreparedFrames) -> tuple[tuple[float, ...] | None, ...]:
    """The frames' joints on the fit's branch (`Fit.joint_branch`), else their own."""
    branches = prepared.joint_branches
    if fit.joint_branch is not None and fit.joint_branch < len(branches):
        return branches[fit.joint_branch].joints_rad
    return prepared.joints_rad


__all__ = ["POSE_ONLY_CAMERA", "Fit", "fit_joints", "fit_options", "fit_prepared", "robot_poses"]
