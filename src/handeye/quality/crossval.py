"""K-fold cross-validation of hand-eye solvers on held-out corners.

Protocol: frames are split into K folds (frame i in fold `i mod K`; K = n is leave-one-out).
Each solver is fitted on the other folds - the closed-form methods on the training frames' PnP
poses, with their target pose from those frames; `hybrid` (robot-exact reprojection
refinement), `bundle` (`handeye.solvers.bundle`) and `bundle-intrinsics` (the same with joint
intrinsics refinement, predicting with its refined camera) on the training frames' corners - and then
predicts the held-out frames' corners through their measured robot poses,
`C_i = X^-1 G_i^-1 Y` (no correction). The score is the held-out reprojection RMS per
coordinate over all held-out corners, beside the PnP floor (each frame's own best pose).

A robot with systematic errors makes held-out frames disagree with any fixed (X, Y); the score
measures exactly what a user of the calibration sees when moving to new poses.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye._types import FloatArray, IntArray
from handeye.camera import CameraModel
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.setup import Setup
from handeye.solvers.bundle import BundleOptions, chain_squared_errors, pnp_pose, solve_bundle
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)

FORMAT_TAG = "handeye.evaluation/1"
"""Schema tag of the evaluation JSON document."""

CLASSIC_SOLVERS = ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS", "SHAH", "LI")
"""The seven closed-form methods (names of `handeye.solvers.classic.Method`)."""

DEFAULT_SOLVERS = (*CLASSIC_SOLVERS, "hybrid", "bundle", "bundle-intrinsics")
"""Solvers evaluated by default (`bundle-intrinsics`: the bundle with `refine_intrinsics=True`,
which keeps the refined intrinsics only when they predict held-out corners clearly better)."""

BOOTSTRAP_METHODS = ("PARK", "TSAI", "HORAUD")
"""Closed-form methods tried in turn to start `hybrid` and `bundle`."""

MIN_TRAIN_FRAMES = 3
"""Fewest training frames a fold needs."""


@dataclass(frozen=True, slots=True, kw_only=True)
class SolverScore:
    """Held-out score of one solver.

    Attributes:
        name: Solver name (`PARK`, ..., `hybrid`, `bundle`).
        heldout_rmse_px: RMS per coordinate over all held-out corners of the folds that
            solved (NaN if none did).
        per_frame_heldout_rmse_px: Held-out RMS of every frame (NaN where its fold failed).
        failed_folds: Folds in which the solver raised.
        messages: The failures' messages.
    """

    name: str
    heldout_rmse_px: float
    per_frame_heldout_rmse_px: tuple[float, ...]
    failed_folds: int
    messages: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True, kw_only=True)
class CrossValidation:
    """Result of `cross_validate`.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        folds: Number of folds.
        n_frames: Frames evaluated.
        solvers: Scores, in the requested order.
        pnp_floor_rmse_px: RMS per coordinate of every frame's own PnP fit, pooled.
        per_frame_pnp_rmse_px: The same per frame.
    """

    setup: Setup
    folds: int
    n_frames: int
    solvers: tuple[SolverScore, ...]
    pnp_floor_rmse_px: float
    per_frame_pnp_rmse_px: tuple[float, ...]

    def score(self, name: str) -> SolverScore:
        """The score of one solver.

        Raises:
            InvalidInputError: If the solver was not evaluated.
        """
        for s in self.solvers:
            if s.name == name:
                return s
        names = ", ".join(s.name for s in self.solvers)
        msg = f"cross-validation: expected one of {names}, got {name!r}"
        raise InvalidInputError(msg)

    def as_dict(self) -> dict[str, Any]:
        """The evaluation JSON document (`handeye.evaluation/1`)."""
        return {
            "format": FORMAT_TAG,
            "setup": self.setup.value,
            "folds": self.folds,
            "n_frames": self.n_frames,
            "solvers": {
                s.name: {
                    "heldout_rmse_px": s.heldout_rmse_px,
                    "failed_folds": s.failed_folds,
                    "per_frame_heldout_rmse_px": list(s.per_frame_heldout_rmse_px),
                    "messages": list(s.messages),
                }
                for s in self.solvers
            },
            "pnp_floor_rmse_px": self.pnp_floor_rmse_px,
        }


def fold_assignment(n_frames: int, folds: int) -> IntArray:
    """Fold of every frame, `i mod folds`.

    Raises:
        InvalidInputError: If `folds` is not in 2 .. n_frames.
    """
    if not 2 <= folds <= n_frames:
        msg = f"cross-validation: expected 2 <= folds <= {n_frames} frames, got {folds}"
        raise InvalidInputError(msg)
    return np.asarray(np.arange(n_frames) % folds, dtype=np.int64)


def heldout_squared_errors(
    *,
    setup: Setup,
    mount: Pose,
    target_pose: Pose,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection],
    camera: CameraModel,
) -> tuple[FloatArray, IntArray]:
    """Squared pixel errors of corners predicted through measured robot poses.

    Returns:
        (sum of squared scalar residuals per frame (n,), number of corners per frame (n,)).
    """
    return chain_squared_errors(
        setup=setup,
        mount=mount,
        target_pose=target_pose,
        base_T_flange=base_T_flange,
        detections=detections,
        camera=camera,
    )


def _pooled_rmse(sq: FloatArray, counts: IntArray) -> float:
    ok = np.isfinite(sq) & (counts > 0)
    if not ok.any():
        return float("nan")
    return math.sqrt(float(sq[ok].sum()) / (2.0 * float(counts[ok].sum())))


def _bootstrap(
    setup: Setup, base_T_flange: Sequence[Pose], cams: Sequence[Pose]
) -> tuple[Pose, Pose]:
    from handeye.solvers.classic import solve_classic

    last: HandEyeError | None = None
    for method in BOOTSTRAP_METHODS:
        try:
            r = solve_classic(base_T_flange, cams, setup=setup, method=method)
        except HandEyeError as err:
            last = err
            continue
        return r.mount, r.target_pose
    msg = f"no closed-form start: {last}"
    raise InvalidInputError(msg)


def fit_solver(
    name: str,
    *,
    setup: Setup,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection],
    camera_T_target: Sequence[Pose],
    camera: CameraModel,
    bundle_options: BundleOptions,
) -> tuple[Pose, Pose, CameraModel]:
    """Fit one solver on frames; return its (mount X, target pose Y, camera model).

    Raises:
        HandEyeError: If the solver fails.
        InvalidInputError: If the name is unknown.
    """
    if name in CLASSIC_SOLVERS:
        from handeye.solvers.classic import solve_classic

        r = solve_classic(base_T_flange, camera_T_target, setup=setup, method=name)
        return r.mount, r.target_pose, camera
    if name == "hybrid":
        from handeye.solvers.refine import refine_reprojection

        x0, y0 = _bootstrap(setup, base_T_flange, camera_T_target)
        h = refine_reprojection(
            setup=setup,
            base_T_flange=base_T_flange,
            detections=detections,
            camera=camera,
            init_mount=x0,
            camera_T_target=camera_T_target,
        )
        return h.mount, h.target_pose, camera
    if name in ("bundle", "bundle-intrinsics"):
        x0, y0 = _bootstrap(setup, base_T_flange, camera_T_target)
        options = (
            dataclasses.replace(bundle_options, refine_intrinsics=True)
            if name == "bundle-intrinsics"
            else bundle_options
        )
        b = solve_bundle(
            setup=setup,
            base_T_flange=base_T_flange,
            observations=detections,
            camera=camera,
            init_mount=x0,
            init_target=y0,
            camera_T_target=camera_T_target,
            options=options,
        )
        return b.mount, b.target_pose, b.camera
    msg = f"cross-validation: expected a solver in {', '.join(DEFAULT_SOLVERS)}, got {name!r}"
    raise InvalidInputError(msg)


def cross_validate(
    *,
    setup: Setup | str,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection],
    camera: CameraModel,
    folds: int = 5,
    solvers: Sequence[str] = DEFAULT_SOLVERS,
    camera_T_target: Sequence[Pose] | None = None,
    bundle_options: BundleOptions = BundleOptions(),  # noqa: B008 - frozen value object
    progress: Callable[[int, int], None] | None = None,
) -> CrossValidation:
    """Score solvers by K-fold cross-validation on held-out corners (module docstring).

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Measured flange poses, one per frame (metres).
        detections: Corners per frame (frames without corners are left out).
        camera: Camera model.
        folds: K (use the number of frames for leave-one-out).
        solvers: Names among `DEFAULT_SOLVERS`.
        camera_T_target: Per-frame PnP poses (computed when missing).
        bundle_options: Options of the bundle solver.
        progress: Called with (done, total) fits.

    Returns:
        The scores and the PnP floor.

    Raises:
        InvalidInputError: If the inputs are malformed, a solver name is unknown or there are
            too few frames for the folds.
    """
    setup = Setup.parse(setup)
    if len(base_T_flange) != len(detections):
        msg = (
            f"base_T_flange and detections: expected equal lengths, got {len(base_T_flange)} "
            f"and {len(detections)}"
        )
        raise InvalidInputError(msg)
    unknown = [s for s in solvers if s not in DEFAULT_SOLVERS]
    if unknown:
        msg = f"cross-validation: expected solvers in {', '.join(DEFAULT_SOLVERS)}, got {unknown}"
        raise InvalidInputError(msg)
    keep = [i for i, d in enumerate(detections) if len(d) >= 4]
    flange = [base_T_flange[i] for i in keep]
    dets = [detections[i] for i in keep]
    if camera_T_target is not None:
        cams = [camera_T_target[i] for i in keep]
    else:
        cams = [pnp_pose(camera, d) for d in dets]
    n = len(keep)
    fold_of = fold_assignment(n, folds)
    if n - int(np.max(np.bincount(fold_of))) < MIN_TRAIN_FRAMES:
        msg = (
            f"cross-validation: expected >= {MIN_TRAIN_FRAMES} training frames per fold, got fewer"
        )
        raise InvalidInputError(msg)
    # PnP floor.
    pnp_sq = np.zeros(n)
    counts = np.array([len(d) for d in dets])
    for k, (c, d) in enumerate(zip(cams, dets, strict=True)):
        pnp_sq[k] = float(np.sum((camera.project_target(c, d.object_points) - d.pixels) ** 2))
    total = folds * len(solvers)
    done = 0
    scores: list[SolverScore] = []
    for name in solvers:
        sq = np.full(n, np.nan)
        failures: list[str] = []
        for f in range(folds):
            test = np.flatnonzero(fold_of == f)
            train = np.flatnonzero(fold_of != f)
            try:
                mount, target, fitted_camera = fit_solver(
                    name,
                    setup=setup,
                    base_T_flange=[flange[i] for i in train],
                    detections=[dets[i] for i in train],
                    camera_T_target=[cams[i] for i in train],
                    camera=camera,
                    bundle_options=bundle_options,
                )
            except HandEyeError as err:
                failures.append(f"fold {f}: {err}")
                logger.info("%s fold %d failed: %s", name, f, err)
            else:
                s, _ = heldout_squared_errors(
                    setup=setup,
                    mount=mount,
                    target_pose=target,
                    base_T_flange=[flange[i] for i in test],
                    detections=[dets[i] for i in test],
                    camera=fitted_camera,
                )
                sq[test] = s
            done += 1
            if progress is not None:
                progress(done, total)
        per_frame = np.sqrt(sq / (2.0 * counts))
        per_frame_all = [float("nan")] * len(detections)
        for k, i in enumerate(keep):
            per_frame_all[i] = float(per_frame[k])
        scores.append(
            SolverScore(
                name=name,
                heldout_rmse_px=_pooled_rmse(sq, counts),
                per_frame_heldout_rmse_px=tuple(per_frame_all),
                failed_folds=len(failures),
                messages=tuple(failures),
            )
        )
        logger.info("%s: held-out RMS %.3f px", name, scores[-1].heldout_rmse_px)
    pnp_all = [float("nan")] * len(detections)
    for k, i in enumerate(keep):
        pnp_all[i] = float(np.sqrt(pnp_sq[k] / (2.0 * counts[k])))
    return CrossValidation(
        setup=setup,
        folds=folds,
        n_frames=n,
        solvers=tuple(scores),
        pnp_floor_rmse_px=_pooled_rmse(pnp_sq, counts),
        per_frame_pnp_rmse_px=tuple(pnp_all),
    )


__all__ = [
    "CLASSIC_SOLVERS",
    "DEFAULT_SOLVERS",
    "FORMAT_TAG",
    "CrossValidation",
    "SolverScore",
    "cross_validate",
    "fit_solver",
    "fold_assignment",
    "heldout_squared_errors",
]
