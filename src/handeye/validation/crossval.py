"""K-fold cross-validation of calibration candidates on held-out frames (`handeye evaluate`).

Every candidate is fitted and scored by the one held-out loop (`handeye.validation.folds`):
each fold's fit is `handeye.calibration.fit_prepared` on the other folds - the very call
`handeye solve` makes, with the data set's priors and, for a robot stream, the clock offset
estimated on the training frames - and it predicts the held-out frames through their robot
poses, `C_i = X^-1 G_i^-1 Y` with no per-pose correction (a candidate that calibrated the arm's
kinematics moves the held-out poses with it, from their joints, as a user's controller would).

Scores per candidate: the held-out target pose error (origin distance in millimetres, angle in
degrees, RMS over the held-out frames), which pose-only frames (a tracker, a stream without
images) have too, and for frames with corners the held-out reprojection RMS per coordinate
beside the PnP floor (each frame's own best pose).

Candidates: the seven closed-form methods (as `opencv` / `robot-world` results), `hybrid`
(robot-exact reprojection refinement), `bundle` (the default: exactly `handeye solve DATASET`
with no flags) and `bundle-intrinsics` (the same with intrinsics refinement, predicting with
its refined camera). A robot with systematic errors makes held-out frames disagree with any
fixed (X, Y); the score measures what a user of the calibration sees when moving to new poses.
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
from handeye.calibration import (
    DEFAULT_OPTIONS,
    MIN_FRAMES,
    CalibrationOptions,
    Solver,
)
from handeye.calibration.doctor import examine
from handeye.calibration.prepare import PreparedFrames, subset
from handeye.choices import Method, MethodFamily, Setup
from handeye.errors import InvalidInputError
from handeye.targets.base import Detection
from handeye.validation.folds import HeldOut, counted, fold_assignment, run_folds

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
            solved (NaN if none did; None for pose-only frames).
        per_frame_heldout_rmse_px: Held-out RMS of every evaluated frame (NaN where its fold
            failed or the frame could not be predicted, or it has no corners).
        heldout_rmse_m: RMS over the held-out frames of the predicted target origin's distance
            from the measured one (the camera frame), metres (NaN if no fold solved); the JSON
            document gives it in millimetres, `heldout_rmse_mm`.
        heldout_rmse_rad: RMS of the predicted target orientation's angle from the measured one,
            radians (`heldout_rmse_deg` in the document).
        per_frame_heldout_m: The origin distance of every evaluated frame, metres.
        per_frame_heldout_rad: The orientation angle of every evaluated frame, radians.
        failed_folds: Folds in which the candidate raised.
        messages: The failures' messages.
        time_offsets_s: The clock offset each fold estimated on its training frames (empty:
            no robot stream; NaN where the fold failed).
    """

    name: str
    heldout_rmse_px: float | None
    per_frame_heldout_rmse_px: tuple[float, ...]
    heldout_rmse_m: float
    heldout_rmse_rad: float
    per_frame_heldout_m: tuple[float, ...]
    per_frame_heldout_rad: tuple[float, ...]
    failed_folds: int
    messages: tuple[str, ...] = ()
    time_offsets_s: tuple[float, ...] = ()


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
        pnp_floor_rmse_px: RMS per coordinate of every frame's own PnP fit, pooled (None:
            no frame has corners).
        per_frame_pnp_rmse_px: The same per evaluated frame (NaN for pose-only frames).
    """

    setup: Setup
    folds: int
    n_frames: int
    frame_indices: tuple[int, ...]
    solvers: tuple[SolverScore, ...]
    default: str
    pnp_floor_rmse_px: float | None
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
        solvers = {}
        for s in self.solvers:
            entry: dict[str, Any] = {
                "heldout_rmse_px": s.heldout_rmse_px,
                "heldout_rmse_mm": 1000.0 * s.heldout_rmse_m,
                "heldout_rmse_deg": math.degrees(s.heldout_rmse_rad),
                "failed_folds": s.failed_folds,
                "per_frame_heldout_rmse_px": list(s.per_frame_heldout_rmse_px),
                "per_frame_heldout_mm": [1000.0 * v for v in s.per_frame_heldout_m],
                "per_frame_heldout_deg": [math.degrees(v) for v in s.per_frame_heldout_rad],
                "messages": list(s.messages),
            }
            if s.time_offsets_s:
                entry["time_offsets_s"] = list(s.time_offsets_s)
            solvers[s.name] = entry
        return {
            "format": FORMAT_TAG,
            "setup": self.setup.value,
            "folds": self.folds,
            "n_frames": self.n_frames,
            "default": self.default,
            "solvers": solvers,
            "pnp_floor_rmse_px": self.pnp_floor_rmse_px,
            "frame_indices": list(self.frame_indices),
        }


def _pooled_rmse(sq: FloatArray, counts: IntArray) -> float:
    ok = np.isfinite(sq) & (counts > 0)
    if not ok.any():
        return float("nan")
    return math.sqrt(float(sq[ok].sum()) / (2.0 * float(counts[ok].sum())))


def _rms(values: FloatArray) -> float:
    ok = np.isfinite(values)
    return float(np.sqrt(np.mean(values[ok] ** 2))) if ok.any() else float("nan")


def _scored_frames(prepared: PreparedFrames) -> PreparedFrames:
    """The frames a held-out score can use: pose-only frames, and frames with enough corners."""
    keep = [
        k
        for k, d in enumerate(prepared.detections)
        if d is None or (isinstance(d, Detection) and len(d) >= MIN_CORNERS)
    ]
    if len(keep) < MIN_FRAMES:
        msg = (
            f"cross-validation: expected >= {MIN_FRAMES} frames (pose-only, or with >= "
            f"{MIN_CORNERS} corners), got {len(keep)}"
        )
        raise InvalidInputError(msg)
    return subset(prepared, keep)


def applicable_candidates(prepared: PreparedFrames) -> tuple[str, ...]:
    """The candidates that can fit these frames: all with corners, no pixel refiner without."""
    if any(d is not None for d in prepared.detections):
        return CANDIDATES
    return tuple(key for key in CANDIDATES if key not in _PIXEL_CANDIDATES)


_PIXEL_CANDIDATES = ("hybrid", "bundle-intrinsics")
"""Candidates that refine on corner pixels, so need frames with corners."""


def _score(key: str, frames: PreparedFrames, fits: Sequence[HeldOut]) -> SolverScore:
    """One candidate's score from its fold fits."""
    n = frames.n_used
    sq, counts = np.full(n, np.nan), np.zeros(n, dtype=np.int64)
    dist, angle = np.full(n, np.nan), np.full(n, np.nan)
    failures = []
    for held in fits:
        if held.failure is not None:
            failures.append(held.failure)
            logger.info("%s %s failed", key, held.failure)
        for k, f in zip(held.positions, held.frames, strict=True):
            dist[k] = float(np.linalg.norm(f.error_m))
            angle[k] = f.rotation_error_rad
            if f.rmse_px is not None:
                sq[k], counts[k] = 2.0 * f.n_corners * f.rmse_px**2, f.n_corners
    has_corners = any(d is not None for d in frames.detections)
    per_px = np.sqrt(sq / np.maximum(2.0 * counts, 1))
    return SolverScore(
        name=key,
        heldout_rmse_px=_pooled_rmse(sq, counts) if has_corners else None,
        per_frame_heldout_rmse_px=tuple(float(v) for v in per_px),
        heldout_rmse_m=_rms(dist),
        heldout_rmse_rad=_rms(angle),
        per_frame_heldout_m=tuple(float(v) for v in dist),
        per_frame_heldout_rad=tuple(float(v) for v in angle),
        failed_folds=len(failures),
        messages=tuple(failures),
        time_offsets_s=()
        if frames.alignment is None
        else tuple(float("nan") if h.offset_s is None else h.offset_s for h in fits),
    )


def _pnp_floor(frames: PreparedFrames) -> tuple[FloatArray, IntArray]:
    """Per-frame squared PnP residual sums and corner counts (NaN, 0 for pose-only frames)."""
    sq, counts = [], []
    for c, d in zip(frames.camera_T_target, frames.detections, strict=True):
        if d is None or frames.camera is None:
            sq.append(float("nan"))
            counts.append(0)
            continue
        sq.append(float(np.sum((frames.camera.project_target(c, d.object_points) - d.pixels) ** 2)))
        counts.append(len(d))
    return np.asarray(sq, dtype=np.float64), np.asarray(counts, dtype=np.int64)


def cross_validate(
    prepared: PreparedFrames,
    *,
    folds: int | None = 5,
    candidates: Sequence[str] | None = None,
    options: CalibrationOptions = DEFAULT_OPTIONS,
    progress: Callable[[int, int], None] | None = None,
    processes: int = 1,
) -> CrossValidation:
    """Score calibration candidates by K-fold cross-validation (module docstring).

    Args:
        prepared: Prepared frames (`handeye.calibration.prepare_dataset`: with the data set's
            priors and its robot stream); frames with too few corners are left out.
        folds: K; None for leave-one-out (K = number of frames).
        candidates: Keys among `CANDIDATES`; None for every candidate that applies to the
            frames (`applicable_candidates`: no pixel refiner on pose-only frames).
        options: The options `handeye solve` would run with; the `bundle` candidate is exactly
            these, the others change the solver (and method) only.
        progress: Called with (done, total) fits.
        processes: Worker processes for the fits (`handeye evaluate` passes `--workers`); 1 fits
            in this process (`handeye.validation.folds.run_folds`).

    Returns:
        The scores and the PnP floor.

    Raises:
        InvalidInputError: If a candidate is unknown or there are too few frames for the folds.
    """
    frames = _scored_frames(examine(prepared).prepared)  # a duplicate must not score itself
    keys = applicable_candidates(frames) if candidates is None else tuple(candidates)
    chosen = {key: candidate_options(key, options) for key in keys}
    n = frames.n_used
    folds = n if folds is None else folds
    fold_of = fold_assignment(n, folds)
    if n - int(np.max(np.bincount(fold_of))) < MIN_FRAMES:
        msg = f"cross-validation: expected >= {MIN_FRAMES} training frames per fold, got fewer"
        raise InvalidInputError(msg)
    fits = run_folds(
        frames, chosen, fold_of, processes=processes, tick=counted(folds * len(chosen), progress)
    )
    scores = []
    for key in chosen:
        scores.append(_score(key, frames, [fits[key, f] for f in range(folds)]))
        logger.info(
            "%s: held-out RMS %.3g m, %.3g rad",
            key,
            scores[-1].heldout_rmse_m,
            scores[-1].heldout_rmse_rad,
        )
    pnp_sq, counts = _pnp_floor(frames)
    return CrossValidation(
        setup=frames.setup,
        folds=folds,
        n_frames=n,
        frame_indices=frames.indices,
        solvers=tuple(scores),
        default=DEFAULT_CANDIDATE,
        pnp_floor_rmse_px=_pooled_rmse(pnp_sq, counts) if counts.any() else None,
        per_frame_pnp_rmse_px=tuple(
            float(v) for v in np.sqrt(pnp_sq / np.maximum(2.0 * counts, 1))
        ),
    )


__all__ = [
    "CANDIDATES",
    "CLASSIC_CANDIDATES",
    "DEFAULT_CANDIDATE",
    "FORMAT_TAG",
    "CrossValidation",
    "SolverScore",
    "applicable_candidates",
    "candidate_options",
    "cross_validate",
]
