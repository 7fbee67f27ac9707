"""K-fold cross-validation of calibration candidates on held-out corners (`handeye evaluate`).

Protocol: the frames with corners are split into K folds (frame i in fold `i mod K`; K = n is
leave-one-out). Each candidate is fitted on the other folds with `handeye.calibration.
fit_prepared` - the very call `handeye solve` makes, with that candidate's options - and then
predicts the held-out frames' corners through their measured robot poses,
`C_i = X^-1 G_i^-1 Y` (no per-pose correction; a candidate that calibrated the arm's
kinematics moves the held-out poses with it, from their joints, as a user's controller would). The score is the held-out reprojection RMS per
coordinate over all held-out corners, beside the PnP floor (each frame's own best pose).

Candidates: the seven closed-form methods (as `opencv` / `robot-world` results), `hybrid`
(robot-exact reprojection refinement), `bundle` (the default: exactly `handeye solve DATASET`
with no flags) and `bundle-intrinsics` (the same with intrinsics refinement, predicting with
its refined camera). A robot with systematic errors makes held-out frames disagree with any
fixed (X, Y); the score measures what a user of the calibration sees when moving to new poses.

This module sits above `handeye.calibration` (it fits through it); the held-out corners are
scored by `handeye.solvers.bundle.ChainAt.squared_errors`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye._types import FloatArray, IntArray
from handeye.calibration import (
    DEFAULT_OPTIONS,
    MIN_FRAMES,
    CalibrationOptions,
    Solver,
    fit_prepared,
)
from handeye.calibration.doctor import examine
from handeye.calibration.fit import robot_poses
from handeye.calibration.prepare import PreparedFrames, subset
from handeye.choices import Method, MethodFamily, Setup
from handeye.errors import HandEyeError, InvalidInputError
from handeye.solvers.bundle import ChainAt
from handeye.targets.base import Detection
from handeye.validation.folds import fold_assignment

logger = logging.getLogger(__name__)

FORMAT_TAG = "handeye.evaluation/1"
"""Schema tag of the evaluation JSON document."""

CLASSIC_CANDIDATES = tuple(m.value for m in Method)
"""The seven closed-form methods, as candidate keys."""

DEFAULT_CANDIDATE = "bundle"
"""The key of the candidate that is `handeye solve DATASET` with no flags."""

CANDIDATES = (*CLASSIC_CANDIDATES, "hybrid", DEFAULT_CANDIDATE, "bundle-intrinsics")
"""Every candidate key, in table order."""

MIN_CORNERS = 4
"""Frames with fewer corners are left out of the evaluation."""


def candidate_options(key: str, base: CalibrationOptions = DEFAULT_OPTIONS) -> CalibrationOptions:
    """The calibration options a candidate key stands for.

    Args:
        key: A key of `CANDIDATES` (closed-form names case-insensitive).
        base: Options whose bundle settings and workers the refining candidates keep.

    Raises:
        InvalidInputError: If the key is unknown.
    """
    if key.upper() in CLASSIC_CANDIDATES:
        method = Method(key.upper())
        solver = Solver.ROBOT_WORLD if method.family is MethodFamily.ROBOT_WORLD else Solver.OPENCV
        return dataclasses.replace(base, solver=solver, method=method)
    if key == "hybrid":
        return dataclasses.replace(base, solver=Solver.HYBRID, method=None)
    if key == DEFAULT_CANDIDATE:
        return dataclasses.replace(base, solver=Solver.BUNDLE)
    if key == "bundle-intrinsics":
        bundle = dataclasses.replace(base.bundle, refine_intrinsics=True)
        return dataclasses.replace(base, solver=Solver.BUNDLE, bundle=bundle)
    msg = f"cross-validation: expected a candidate in {', '.join(CANDIDATES)}, got {key!r}"
    raise InvalidInputError(msg)


@dataclass(frozen=True, slots=True, kw_only=True)
class SolverScore:
    """Held-out score of one candidate.

    Attributes:
        name: Candidate key (`PARK`, ..., `hybrid`, `bundle`).
        heldout_rmse_px: RMS per coordinate over all held-out corners of the folds that
            solved (NaN if none did).
        per_frame_heldout_rmse_px: Held-out RMS of every input frame (NaN where its fold failed
            or the frame was left out).
        failed_folds: Folds in which the candidate raised.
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
        frame_indices: Data set index of each evaluated frame.
        solvers: Scores, in the requested order.
        default: The key of the candidate `handeye solve` runs with these options.
        pnp_floor_rmse_px: RMS per coordinate of every frame's own PnP fit, pooled.
        per_frame_pnp_rmse_px: The same per evaluated frame.
    """

    setup: Setup
    folds: int
    n_frames: int
    frame_indices: tuple[int, ...]
    solvers: tuple[SolverScore, ...]
    default: str
    pnp_floor_rmse_px: float
    per_frame_pnp_rmse_px: tuple[float, ...]

    def score(self, name: str) -> SolverScore:
        """The score of one candidate.

        Raises:
            InvalidInputError: If the candidate was not evaluated.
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
            "default": self.default,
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
            "frame_indices": list(self.frame_indices),
        }


def _pooled_rmse(sq: FloatArray, counts: IntArray) -> float:
    ok = np.isfinite(sq) & (counts > 0)
    if not ok.any():
        return float("nan")
    return math.sqrt(float(sq[ok].sum()) / (2.0 * float(counts[ok].sum())))


def _corner_frames(prepared: PreparedFrames) -> PreparedFrames:
    keep = [
        k
        for k, d in enumerate(prepared.detections)
        if isinstance(d, Detection) and len(d) >= MIN_CORNERS
    ]
    if prepared.camera is None or len(keep) < MIN_FRAMES:
        msg = (
            f"cross-validation: expected >= {MIN_FRAMES} frames with >= {MIN_CORNERS} corners and a camera "
            f"model, got {len(keep)} corner frames"
        )
        raise InvalidInputError(msg)
    return subset(prepared, keep)


def _fold_heldout(
    prepared: PreparedFrames, options: CalibrationOptions, fold_of: IntArray, fold: int
) -> tuple[FloatArray | None, str | None]:
    """One candidate's fit without `fold`: the held-out frames' squared errors, or the failure."""
    test = np.flatnonzero(fold_of == fold)
    train = np.flatnonzero(fold_of != fold)
    try:
        fit = fit_prepared(subset(prepared, train.tolist()), options)
    except HandEyeError as err:
        return None, f"fold {fold}: {err}"
    camera = fit.camera if fit.camera is not None else prepared.camera
    if camera is None:  # pragma: no cover - _corner_frames guarantees a camera
        msg = "cross-validation: no camera model"
        raise InvalidInputError(msg)
    dets = [d for d in prepared.detections if d is not None]
    squared, _ = ChainAt(
        setup=prepared.setup,
        mount=fit.mount,
        target_pose=fit.target_pose,
        base_T_flange=list(robot_poses(fit, subset(prepared, test.tolist()))),
        detections=[dets[i] for i in test],
        camera=camera,
    ).squared_errors()
    return squared, None


_WORKER: dict[str, Any] = {}
"""A fold process's frames and fold assignment (set once by `_start_worker`)."""


def _start_worker(prepared: PreparedFrames, fold_of: IntArray, log_level: int | None) -> None:
    # One BLAS thread per process: the processes already fill the cores, and the bundle's
    # small matrices run slower on several BLAS threads than on one (the in-process path
    # runs on one too, so the numbers are the same either way).
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    if log_level is not None:  # the parent logs: so do the fold fits, to the same stderr
        logging.basicConfig(
            level=log_level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr
        )
    _WORKER.update(prepared=prepared, fold_of=fold_of)


def _worker_fold(options: CalibrationOptions, fold: int) -> tuple[FloatArray | None, str | None]:
    return _fold_heldout(_WORKER["prepared"], options, _WORKER["fold_of"], fold)


FoldTask = tuple[str, int]
"""(candidate key, fold)."""


def _run_folds(
    prepared: PreparedFrames,
    chosen: dict[str, CalibrationOptions],
    fold_of: IntArray,
    *,
    processes: int,
    tick: Callable[[], None],
) -> dict[FoldTask, tuple[FloatArray | None, str | None]]:
    """Every (candidate, fold) fit, in `processes` worker processes (1: in this process).

    The fits are independent, so the results do not depend on the order they finish in. The
    refining candidates (seconds per fit) go first and the closed forms (milliseconds) fill in
    behind them, so the processes finish together.
    """
    tasks = [(key, f) for key in chosen for f in range(int(fold_of.max()) + 1)]
    tasks.sort(key=lambda task: task[0].upper() in CLASSIC_CANDIDATES)
    results: dict[FoldTask, tuple[FloatArray | None, str | None]] = {}
    if processes <= 1 or len(tasks) <= 1:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            for key, f in tasks:
                results[key, f] = _fold_heldout(prepared, chosen[key], fold_of, f)
                tick()
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    root = logging.getLogger()
    log_level = root.getEffectiveLevel() if root.handlers else None
    with ProcessPoolExecutor(
        max_workers=min(processes, len(tasks)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
        initargs=(prepared, fold_of, log_level),
    ) as pool:
        futures = {pool.submit(_worker_fold, chosen[key], f): (key, f) for key, f in tasks}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            tick()
    return results


def cross_validate(
    prepared: PreparedFrames,
    *,
    folds: int | None = 5,
    candidates: Sequence[str] = CANDIDATES,
    options: CalibrationOptions = DEFAULT_OPTIONS,
    progress: Callable[[int, int], None] | None = None,
    processes: int = 1,
) -> CrossValidation:
    """Score calibration candidates by K-fold cross-validation (module docstring).

    Args:
        prepared: Prepared frames (`handeye.calibration.prepare`); frames without corners are left out.
        folds: K; None for leave-one-out (K = number of frames).
        candidates: Keys among `CANDIDATES`.
        options: The options `handeye solve` would run with; the `bundle` candidate is exactly
            these, the others change the solver (and method) only.
        progress: Called with (done, total) fits.
        processes: Worker processes for the fits (`handeye evaluate` passes `--workers`); 1 fits
            in this process. More than 1 starts `spawn` processes, so a script that calls this
            needs the usual `if __name__ == "__main__":` guard.

    Every fit runs on one BLAS thread, in this process or a worker, so the scores do not
    depend on `processes`.

    Returns:
        The scores and the PnP floor.

    Raises:
        InvalidInputError: If a candidate is unknown or there are too few frames for the folds.
    """
    chosen = {key: candidate_options(key, options) for key in candidates}
    frames = _corner_frames(examine(prepared).prepared)  # a duplicate must not score itself
    n = frames.n_used
    folds = n if folds is None else folds
    fold_of = fold_assignment(n, folds)
    if n - int(np.max(np.bincount(fold_of))) < MIN_FRAMES:
        msg = f"cross-validation: expected >= {MIN_FRAMES} training frames per fold, got fewer"
        raise InvalidInputError(msg)
    dets = [d for d in frames.detections if d is not None]
    counts = np.array([len(d) for d in dets])
    pnp_sq = np.array(
        [
            float(np.sum((frames.camera.project_target(c, d.object_points) - d.pixels) ** 2))
            for c, d in zip(frames.camera_T_target, dets, strict=True)
        ]
        if frames.camera is not None
        else []
    )
    total, done = folds * len(chosen), 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    fits = _run_folds(frames, chosen, fold_of, processes=processes, tick=tick)
    scores = []
    for key in chosen:
        sq = np.full(n, np.nan)
        failures = []
        for f in range(folds):
            squared, failure = fits[key, f]
            if squared is None:
                failures.append(str(failure))
                logger.info("%s %s failed", key, failure)
            else:
                sq[fold_of == f] = squared
        scores.append(
            SolverScore(
                name=key,
                heldout_rmse_px=_pooled_rmse(sq, counts),
                per_frame_heldout_rmse_px=tuple(float(v) for v in np.sqrt(sq / (2.0 * counts))),
                failed_folds=len(failures),
                messages=tuple(failures),
            )
        )
        logger.info("%s: held-out RMS %.3f px", key, scores[-1].heldout_rmse_px)
    return CrossValidation(
        setup=frames.setup,
        folds=folds,
        n_frames=n,
        frame_indices=frames.indices,
        solvers=tuple(scores),
        default=DEFAULT_CANDIDATE,
        pnp_floor_rmse_px=_pooled_rmse(pnp_sq, counts),
        per_frame_pnp_rmse_px=tuple(float(v) for v in np.sqrt(pnp_sq / (2.0 * counts))),
    )


__all__ = [
    "CANDIDATES",
    "CLASSIC_CANDIDATES",
    "DEFAULT_CANDIDATE",
    "FORMAT_TAG",
    "CrossValidation",
    "SolverScore",
    "candidate_options",
    "cross_validate",
]
