"""Solve prepared frames with a chosen solver and gather every quality measure.

`calibrate_prepared` is what `handeye solve`, the Python facade and the demo call: it runs
the closed-form methods (always, as comparison and bootstrap), then the chosen solver, and
returns a frozen `Calibration` with the mount, its quality measures and a one-line verdict.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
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
from handeye.solvers.results import Method, MethodFamily
from handeye.targets import Detection

logger = logging.getLogger(__name__)

RECOMMENDED_FRAMES = 10
"""Fewer used frames than this makes the verdict ask for more poses."""


class Solver(str, Enum):
    """Which estimate becomes the result."""

    OPENCV = "opencv"
    ROBOT_WORLD = "robot-world"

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
        per_frame.append(float(np.sqrt(sq.mean())))
        total_sq += float(sq.sum())
        total_n += len(sq)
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
    facts = (
        f"{n_used}/{n_total} frames used; methods agree within {np.degrees(spread_rad):.2f} deg / "
        f"{spread_m * 1000.0:.1f} mm; target scatter up to {scatter * 1000.0:.1f} mm"
    )
    if n_used < RECOMMENDED_FRAMES:
        return f"CHECK: only {facts}; capture at least {RECOMMENDED_FRAMES}-15 diverse poses"
    if agreement.warnings or cal_warnings:
        return f"CHECK: {facts}; see the warnings and the pose diversity feedback"
    return f"GOOD: {facts}"


def calibrate_prepared(
    prepared: PreparedFrames,
    *,
    solver: Solver | str = Solver.OPENCV,
    method: Method | str = "all",
) -> Calibration:
    """Solve prepared frames.

    Args:
        prepared: Output of `handeye.pipeline.prepare_frames` / `prepare_dataset`.
        solver: Which estimate becomes the result.
        method: A closed-form method name, or "all" to run every method and pick the one
            closest to their consensus (within the solver's family).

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
    family = MethodFamily.ROBOT_WORLD if solver is Solver.ROBOT_WORLD else MethodFamily.HAND_EYE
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
    residuals = target_residuals(
        prepared.base_T_flange, prepared.camera_T_target, setup=prepared.setup, mount=mount
    )
    diversity = compute_pose_diversity(prepared.base_T_flange)
    variety = analyze_rotation_variety(prepared.base_T_flange, setup=prepared.setup)
    rmse: float | None = None
    per_frame: tuple[float | None, ...] = tuple(None for _ in prepared.indices)
    if prepared.camera is not None:
        rmse, per_frame = chain_reprojection_px(
            setup=prepared.setup,
            camera=prepared.camera,
            mount=mount,
            target_pose=target_pose,
            base_T_flange=prepared.base_T_flange,
            detections=prepared.detections,
        )
    warnings = [*prepared.warnings, *result.warnings, *agreement.warnings, *diversity.warnings]
    verdict = _verdict(
        [*result.warnings, *diversity.warnings],
        agreement,
        residuals,
        prepared.n_used,
        len(prepared.status),
    )
    return Calibration(
        setup=prepared.setup,
        solver=solver,
        method=chosen,
        mount=mount,
        target_pose=target_pose,
        camera=prepared.camera,
        prepared=prepared,
        comparison=comparison,
        agreement=agreement,
        residuals=residuals,
        diversity=diversity,
        variety=variety,
        consistency=target_consistency(
            prepared.base_T_flange, prepared.camera_T_target, setup=prepared.setup, mount=mount
        ),
        frames=prepared.status,
        reprojection_rmse_px=rmse,
        per_frame_rmse_px=per_frame,
        warnings=tuple(dict.fromkeys(warnings)),
        verdict=verdict,
    )


__all__ = ["Calibration", "Solver", "calibrate_prepared", "chain_reprojection_px"]
