"""Solve prepared frames with a chosen solver and gather every quality measure.

`calibrate_prepared` is what `handeye solve`, the Python facade and the demo call: it runs
the closed-form methods (always, as comparison and bootstrap), then the chosen solver, and
returns a frozen `Calibration` with the mount, its quality measures and a one-line verdict.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any

import numpy as np

from handeye.camera import CameraModel
from handeye.errors import InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.pipeline import FrameStatus, PreparedFrames
from handeye.quality import (
    DiversityReport,
    MethodAgreement,
    PoseResiduals,
    RotationVariety,
    TargetConsistency,
    analyze_rotation_variety,
    compare_methods,
    compute_pose_diversity,
    target_consistency,
    target_residuals,
)
from handeye.setup import Setup
from handeye.solvers import MethodComparison, chain_poses, solve_all
from handeye.solvers.bundle import BundleOptions, BundleResult, solve_bundle
from handeye.solvers.refine import RefineSolver, solve_hybrid
from handeye.solvers.results import Method, MethodFamily
from handeye.targets import Detection

logger = logging.getLogger(__name__)

RECOMMENDED_FRAMES = 10
"""Fewer used frames than this makes the verdict ask for more poses."""

LOOSE_STD_M = 0.002
"""A mount translation 1-sigma above this makes the verdict ask for better poses."""

LOOSE_STD_RAD = float(np.deg2rad(0.2))
"""A mount rotation 1-sigma above this makes the verdict ask for better poses."""

POSE_ONLY_CAMERA = CameraModel.from_focal(1, 1, 1.0, 1.0, 0.0, 0.0)
"""Placeholder camera for data sets without pixels (the bundle then uses poses only)."""


class Solver(str, Enum):
    """Which estimate becomes the result.

    OPENCV / ROBOT_WORLD: a closed-form method. HYBRID / REPROJECTION: the seed's corner
    reprojection refinement with the robot poses taken as exact. BUNDLE: the maximum-likelihood
    bundle adjustment with pixel and robot-pose noise, outlier frames and a covariance.
    """

    OPENCV = "opencv"
    ROBOT_WORLD = "robot-world"
    HYBRID = "hybrid"
    REPROJECTION = "reprojection"
    BUNDLE = "bundle"

    @property
    def refines(self) -> bool:
        """True for the solvers that refine a closed-form start."""
        return self in (Solver.HYBRID, Solver.REPROJECTION, Solver.BUNDLE)

    @classmethod
    def parse(cls, value: str | Solver, *, where: str = "solver") -> Solver:
        """Parse a solver name, naming `where` in the error."""
        if isinstance(value, Solver):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            names = ", ".join(s.value for s in cls)
            msg = f"{where}: expected one of {names}, got {value!r}"
            raise InvalidInputError(msg) from None


@dataclass(frozen=True, slots=True, kw_only=True)
class Calibration:
    """The result of one calibration run.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        solver: The solver whose estimate is `mount`.
        method: The closed-form method of the result (or the refinement's bootstrap).
        mount: `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).
        target_pose: `base_T_target` (eye-in-hand) or `flange_T_target` (eye-to-hand).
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
        verdict: One line a user can act on.
    """

    setup: Setup
    solver: Solver
    method: Method | None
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

    @property
    def std_rotation_rad(self) -> Any:
        """Standard deviation of the mount rotation about each parent axis (3,), or None."""
        if self.covariance is None:
            return None
        return np.sqrt(np.diag(np.asarray(self.covariance))[:3])

    @property
    def std_translation_m(self) -> Any:
        """Standard deviation of the mount translation along each parent axis (3,), or None."""
        if self.covariance is None:
            return None
        return np.sqrt(np.diag(np.asarray(self.covariance))[3:])

    def _named(self, setup: Setup, name: str, pose: Pose) -> Pose:
        if self.setup is not setup:
            msg = f"{name}: not defined for an {self.setup.value} calibration (use .mount / .target_pose)"
            raise InvalidInputError(msg)
        return pose

    @property
    def flange_T_camera(self) -> Pose:
        """The camera mount of an eye-in-hand calibration."""
        return self._named(Setup.EYE_IN_HAND, "flange_T_camera", self.mount)

    @property
    def base_T_target(self) -> Pose:
        """The target pose of an eye-in-hand calibration."""
        return self._named(Setup.EYE_IN_HAND, "base_T_target", self.target_pose)

    @property
    def base_T_camera(self) -> Pose:
        """The camera pose of an eye-to-hand calibration."""
        return self._named(Setup.EYE_TO_HAND, "base_T_camera", self.mount)

    @property
    def flange_T_target(self) -> Pose:
        """The target pose of an eye-to-hand calibration."""
        return self._named(Setup.EYE_TO_HAND, "flange_T_target", self.target_pose)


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


def _verdict(
    cal_warnings: Sequence[str],
    agreement: MethodAgreement,
    residuals: PoseResiduals,
    n_used: int,
    n_total: int,
) -> str:
    """One line a user can act on (text in mm and degrees)."""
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
        return f"CHECK: only {facts}; capture at least {RECOMMENDED_FRAMES}-15 diverse poses"
    if agreement.warnings or cal_warnings or len(agreement.deviations) < 2:
        return f"CHECK: {facts}; see the warnings and the pose diversity feedback"
    return f"GOOD: {facts}"


def _refine(
    prepared: PreparedFrames,
    solver: Solver,
    method: Method,
    start: Any,
    options: BundleOptions | None,
) -> tuple[Any, list[bool], tuple[FrameStatus, ...]]:
    """Run a refining solver from a closed-form start.

    Returns:
        (its result, per used frame whether it is in the final fit, every frame's status).
    """
    detections = prepared.detections
    if solver is not Solver.BUNDLE:
        if prepared.camera is None or any(d is None for d in detections):
            msg = (
                f"solver {solver.value}: expected corners in every frame (it minimises pixel "
                "reprojection error); this data set has pose-only frames: use --solver bundle"
            )
            raise InvalidInputError(msg)
        hybrid = solve_hybrid(
            setup=prepared.setup,
            base_T_flange=prepared.base_T_flange,
            detections=[d for d in detections if d is not None],
            camera=prepared.camera,
            method=method,
            camera_T_target=prepared.camera_T_target,
            solver=RefineSolver(solver.value),
        )
        return hybrid, [True] * prepared.n_used, prepared.status
    observations: list[Detection | Pose] = [
        d if d is not None else c for d, c in zip(detections, prepared.camera_T_target, strict=True)
    ]
    camera = prepared.camera if prepared.camera is not None else POSE_ONLY_CAMERA
    bundle = solve_bundle(
        setup=prepared.setup,
        base_T_flange=prepared.base_T_flange,
        observations=observations,
        camera=camera,
        init_mount=start.mount,
        init_target=start.target_pose,
        camera_T_target=prepared.camera_T_target,
        options=options if options is not None else BundleOptions(),
    )
    in_fit = [f.used for f in bundle.frames]
    rejected = {prepared.indices[f.index]: f.message for f in bundle.frames if not f.used}
    status = tuple(
        replace(s, used=False, reason=rejected[s.index]) if s.index in rejected else s
        for s in prepared.status
    )
    return bundle, in_fit, status


def _bundle_verdict(
    bundle: BundleResult, n_used: int, n_total: int, warnings: Sequence[str]
) -> str:
    """One line a user can act on, from the bundle's error bar (text in mm and degrees)."""
    rot = float(np.degrees(np.sqrt(np.sum(bundle.std_rot_rad**2))))
    trans = float(np.sqrt(np.sum(bundle.std_trans_m**2))) * 1000.0
    rejected = n_total - n_used
    facts = (
        f"mount known to {trans:.2f} mm / {rot:.3f} deg (1 sigma); {n_used}/{n_total} frames "
        f"used; corners fit to {bundle.rmse_px:.2f} px after the robot-pose corrections"
    )
    if not bundle.success:
        return f"CHECK: the bundle adjustment did not converge ({bundle.message}); {facts}"
    if trans > LOOSE_STD_M * 1000.0 or rot > np.degrees(LOOSE_STD_RAD):
        return f"CHECK: {facts}; add poses with larger rotations about different axes"
    if rejected:
        return f"CHECK: {facts}; {rejected} frame(s) rejected, see their reasons"
    if n_used < RECOMMENDED_FRAMES or warnings:
        return f"CHECK: {facts}; see the warnings and the pose diversity feedback"
    return f"GOOD: {facts}"


def calibrate_prepared(
    prepared: PreparedFrames,
    *,
    solver: Solver | str = Solver.BUNDLE,
    method: Method | str = "all",
    bundle_options: BundleOptions | None = None,
) -> Calibration:
    """Solve prepared frames.

    Args:
        prepared: Output of `handeye.pipeline.prepare_frames` / `prepare_dataset`.
        solver: Which estimate becomes the result.
        method: A closed-form method name, or "all" to run every method and pick the one
            closest to their consensus (within the solver's family; any family as the start
            of a refining solver).
        bundle_options: Noise levels and switches of the bundle solver.

    Raises:
        DegenerateMotionError: If the motions do not constrain the mount.
        SolverError: If no method produces a result.
        InvalidInputError: If names are unknown or fewer than 3 frames are usable.
    """
    solver = Solver.parse(solver)
    if prepared.n_used < 3:
        reasons = "; ".join(
            f"frame {s.index}: {s.reason}" for s in prepared.status if not s.used and s.reason
        )
        msg = (
            f"expected >= 3 usable frames, got {prepared.n_used} of {len(prepared.status)}"
            + (f" ({reasons})" if reasons else "")
            + "; capture more poses with the target fully in view"
        )
        raise InvalidInputError(msg)
    wanted = None if str(method).lower() == "all" else Method.parse(method)
    methods = tuple(Method) if wanted is None else (wanted,)
    comparison = solve_all(
        prepared.base_T_flange, prepared.camera_T_target, setup=prepared.setup, methods=methods
    )
    agreement = compare_methods(comparison)
    lever = float(np.median([np.linalg.norm(c.translation) for c in prepared.camera_T_target]))
    family: MethodFamily | None = (
        MethodFamily.ROBOT_WORLD if solver is Solver.ROBOT_WORLD else MethodFamily.HAND_EYE
    )
    if solver.refines:
        family = None
    if wanted is not None and family is not None and wanted.family is not family:
        msg = (
            f"method: {wanted.value} is a {wanted.family.value} method, but solver "
            f"{solver.value} takes {family.value} methods (or 'all')"
        )
        raise InvalidInputError(msg)
    if wanted is not None:
        outcome = comparison.outcome(wanted)
        if outcome.failed or outcome.result is None:
            msg = f"method {wanted.value} failed: {outcome.reason}"
            raise SolverError(msg)
        chosen = wanted
    else:
        chosen = _choose_method(comparison, agreement, family=family, lever_m=lever)
    result = comparison.outcome(chosen).result
    if result is None:  # pragma: no cover - guarded above
        msg = f"method {chosen.value} produced no result"
        raise SolverError(msg)
    mount, target_pose = result.mount, result.target_pose
    covariance = None
    refinement: Any = None
    frames = prepared.status
    solver_warnings: list[str] = list(result.warnings)
    in_fit = [True] * prepared.n_used
    if solver.refines:
        refinement, in_fit, frames = _refine(prepared, solver, chosen, result, bundle_options)
        mount, target_pose = refinement.mount, refinement.target_pose
        covariance = np.asarray(refinement.covariance)
        solver_warnings.extend(refinement.warnings)
    fit_positions = [k for k, keep in enumerate(in_fit) if keep]
    residuals = target_residuals(
        prepared.base_T_flange, prepared.camera_T_target, setup=prepared.setup, mount=mount
    )
    diversity = compute_pose_diversity(prepared.base_T_flange)
    variety = analyze_rotation_variety(prepared.base_T_flange, setup=prepared.setup)
    rmse: float | None = None
    per_frame: tuple[float | None, ...] = tuple(None for _ in prepared.indices)
    camera = prepared.camera
    if isinstance(refinement, BundleResult) and refinement.intrinsics_refined:
        camera = refinement.camera
    if camera is not None:
        _, per_frame = chain_reprojection_px(
            setup=prepared.setup,
            camera=camera,
            mount=mount,
            target_pose=target_pose,
            base_T_flange=prepared.base_T_flange,
            detections=prepared.detections,
        )
        # Overall RMSE over the frames in the final fit, pooled by corner count.
        pooled = [
            (value**2, len(det))
            for k in fit_positions
            if (det := prepared.detections[k]) is not None and (value := per_frame[k]) is not None
        ]
        if pooled:
            rmse = float(np.sqrt(sum(m * n for m, n in pooled) / sum(n for _, n in pooled)))
    warnings = [*prepared.warnings, *solver_warnings, *agreement.warnings, *diversity.warnings]
    n_fit = len(fit_positions)
    if isinstance(refinement, BundleResult):
        verdict = _bundle_verdict(
            refinement, n_fit, len(prepared.status), [*solver_warnings, *diversity.warnings]
        )
    else:
        verdict = _verdict(
            [*solver_warnings, *diversity.warnings],
            agreement,
            residuals,
            n_fit,
            len(prepared.status),
        )
    return Calibration(
        setup=prepared.setup,
        solver=solver,
        method=chosen,
        mount=mount,
        target_pose=target_pose,
        camera=camera,
        prepared=prepared,
        comparison=comparison,
        agreement=agreement,
        residuals=residuals,
        diversity=diversity,
        variety=variety,
        consistency=target_consistency(
            prepared.base_T_flange, prepared.camera_T_target, setup=prepared.setup, mount=mount
        ),
        frames=frames,
        reprojection_rmse_px=rmse,
        per_frame_rmse_px=per_frame,
        covariance=covariance,
        refinement=refinement,
        warnings=tuple(dict.fromkeys(warnings)),
        verdict=verdict,
    )


__all__ = ["Calibration", "Solver", "calibrate_prepared", "chain_reprojection_px"]
