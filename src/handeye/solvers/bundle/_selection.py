"""Robot-noise model choice of the bundle adjustment by internal K-fold cross-validation.

`select_robot_model` (stage 5 of `handeye.solvers.bundle`) scores candidate robot sigmas - the
variance-component (VCE) estimate, deflated x0.1, inflated x3, an isotropic variant and the
exact robot - on held-out corners (`cv_scores`: each fold's training fit is one exact
Gauss-Newton step on the reduced system with the held-out frames' terms removed; held-out
corners are predicted through their measured robot poses). The VCE estimate stays unless a
candidate predicts clearly better (`SELECTION_MIN_GAIN` of its mean squared error and
`SELECTION_Z` standard errors of the paired per-frame differences). The exact robot must gain
more (`SELECTION_MIN_GAIN_EXACT`): on real robots with systematic kinematic errors it can
push the whole kinematic error into the mount; a robot the pixels cannot resolve at all is
declared exact by the variance components themselves.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from handeye._types import FloatArray, IntArray
from handeye.errors import SolverError
from handeye.solvers.bundle._lm import frame_reduced_blocks, solve_spd
from handeye.solvers.bundle._model import ModelData, chain, linearize
from handeye.solvers.bundle._noise import NoiseFit, iterate_variance_components, linearize_fit
from handeye.solvers.bundle._types import ModelCandidate, ModelSelection, RobotModel

SELECTION_Z = 2.0
"""Standard errors by which a candidate must beat the VCE model to be chosen instead."""

SELECTION_MIN_GAIN = 0.10
"""Smallest relative reduction of the held-out mean squared error for a candidate to replace
the VCE model (random robot noise gives a few per cent at most; systematic real-robot errors
tens of per cent)."""

SELECTION_MIN_GAIN_EXACT = 0.15
"""Smallest relative gain for the robot-exact candidate. Trusting the robot fully gives the
smallest error bars, so it must earn its place more clearly than the other candidates: on
the real sets it gains 21 % (Tabb) and 57 % (industrial); on simulated arms with kinematic
error it gains less and the estimated noise is kept."""

INFLATION_FACTOR = 3.0
"""Robot sigma multiplier of the inflated candidate model."""

DEFLATION_FACTOR = 0.1
"""Robot sigma multiplier of the deflated candidate model (trusting the robot more)."""

CANDIDATE_VCE_ITERATIONS = 3
"""Pixel-noise re-estimation iterations of each candidate model's full fit."""

CANDIDATE_VCE_TOL = 0.1
"""A candidate's pixel noise is refitted only while it changes by more than this fraction."""

MIN_CV_FRAMES = 6
"""Fewest corner frames for the robot-model cross-validation."""


CandidateSpec = tuple[RobotModel, float, float, float]
"""A candidate model: (model, scale, rotation sigma rad, translation sigma m)."""


def _candidate_specs(fit: NoiseFit) -> list[CandidateSpec]:
    """The candidate models, the VCE estimate first (module docstring)."""
    r, t = fit.levels.robot_rot_noise_rad, fit.levels.robot_trans_noise_m
    specs: list[CandidateSpec] = [
        (RobotModel.ESTIMATED, 1.0, r, t),
        (RobotModel.DEFLATED, DEFLATION_FACTOR, DEFLATION_FACTOR * r, DEFLATION_FACTOR * t),
        (RobotModel.INFLATED, INFLATION_FACTOR, INFLATION_FACTOR * r, INFLATION_FACTOR * t),
        (RobotModel.EXACT, 0.0, 0.0, 0.0),
    ]
    lever = float(np.median(np.linalg.norm(chain(fit.data, fit.state).c_t, axis=1)))
    if r > 0.0 and t > 0.0 and lever > 0.0:
        specs.append((RobotModel.ISOTROPIC, 1.0, max(r, t / lever), max(t, r * lever)))
    return specs


def _unscored(spec: CandidateSpec, pixel_noise_px: float) -> ModelCandidate:
    model, scale, rot, trans = spec
    return ModelCandidate(
        model=model,
        scale=scale,
        robot_trans_noise_m=trans,
        robot_rot_noise_rad=rot,
        pixel_noise_px=pixel_noise_px,
        heldout_rmse_px=float("nan"),
        diff_vs_estimated_px2=0.0,
        diff_se_px2=0.0,
    )


def fold_assignment(data: ModelData, cv_folds: int) -> tuple[IntArray, int]:
    """Fold of every frame (-1: not held out, no corners) and the number of folds."""
    pix = data.pixel_frames
    folds = min(cv_folds, len(pix))
    fold_of = np.full(data.n_frames, -1)
    fold_of[pix] = np.arange(len(pix)) % folds
    return fold_of, folds


def _candidate_fit(fit: NoiseFit, spec: CandidateSpec, max_iterations: int) -> NoiseFit:
    """A candidate's fit on all frames, its pixel noise re-estimated (if the fit's is)."""
    _, _, rot, trans = spec
    levels = fit.levels.replace(robot_rot_noise_rad=rot, robot_trans_noise_m=trans)
    pixel_estimated = "pixel_noise_px" in fit.estimate or "pixel_noise_px" in fit.groups
    return iterate_variance_components(
        NoiseFit(
            data=fit.data,
            state=fit.state,
            levels=levels,
            estimate=frozenset({"pixel_noise_px"}) if pixel_estimated else frozenset(),
            huber_k=fit.huber_k,
        ),
        robust=False,
        max_vce=CANDIDATE_VCE_ITERATIONS,
        max_iterations=max_iterations,
        tol=CANDIDATE_VCE_TOL,
    )


def _scored(
    spec: CandidateSpec, fit: NoiseFit, mse: FloatArray, base: FloatArray
) -> ModelCandidate:
    """A candidate with its held-out score, paired against the VCE model's per-frame MSE."""
    model, scale, rot, trans = spec
    diff = mse - base
    se = float(np.std(diff, ddof=1) / math.sqrt(len(diff))) if len(diff) > 1 else 0.0
    return ModelCandidate(
        model=model,
        scale=scale,
        robot_trans_noise_m=trans,
        robot_rot_noise_rad=rot,
        pixel_noise_px=fit.levels.pixel_noise_px,
        heldout_rmse_px=float(np.sqrt(np.mean(mse))),
        diff_vs_estimated_px2=float(np.mean(diff)),
        diff_se_px2=se,
    )


def _best_candidate(candidates: list[ModelCandidate], base_mse: float) -> tuple[int, str]:
    """Index of the candidate that replaces the VCE model (0: none does) and why."""

    def gain_of(c: ModelCandidate) -> float:
        return -c.diff_vs_estimated_px2 / base_mse if base_mse > 0.0 else 0.0

    def qualifies(c: ModelCandidate) -> bool:
        needed = SELECTION_MIN_GAIN_EXACT if c.model is RobotModel.EXACT else SELECTION_MIN_GAIN
        return -c.diff_vs_estimated_px2 > SELECTION_Z * c.diff_se_px2 and gain_of(c) >= needed

    eligible = [i for i in range(1, len(candidates)) if qualifies(candidates[i])]
    if not eligible:
        return (
            0,
            "no candidate predicts held-out corners significantly better than the VCE estimate",
        )
    best = min(eligible, key=lambda i: candidates[i].diff_vs_estimated_px2)
    cb = candidates[best]
    reason = (
        f"{cb.model.value} (x{cb.scale:g}) predicts held-out corners better than the VCE "
        f"estimate by {-cb.diff_vs_estimated_px2:.3g} px^2 per frame ({100 * gain_of(cb):.0f} % "
        f"of its MSE, > {SELECTION_Z:g} SE = {SELECTION_Z * cb.diff_se_px2:.3g})"
    )
    return best, reason


def select_robot_model(
    fit: NoiseFit, *, cv_folds: int, max_iterations: int
) -> tuple[NoiseFit, ModelSelection]:
    """Choose the robot-noise model by K-fold cross-validation (module docstring, stage 5).

    Every candidate is fitted on all frames with its own re-estimated pixel noise (so that its
    Huber threshold matches its residuals).

    Returns:
        The fit to continue with (the chosen candidate's state, levels and LM outcome; the
        candidates' iterations added) and the evidence of the choice.
    """
    levels = fit.levels
    if levels.robot_exact:
        exact: CandidateSpec = (RobotModel.EXACT, 0.0, 0.0, 0.0)
        return fit, ModelSelection(
            chosen=RobotModel.EXACT,
            folds=0,
            candidates=(_unscored(exact, levels.pixel_noise_px),),
            reason="variance components found no robot noise the pixels can resolve",
        )
    specs = _candidate_specs(fit)
    pix = fit.data.pixel_frames
    if len(pix) < MIN_CV_FRAMES:
        return fit, ModelSelection(
            chosen=RobotModel.ESTIMATED,
            folds=0,
            candidates=tuple(_unscored(spec, levels.pixel_noise_px) for spec in specs),
            reason=f"too few corner frames for cross-validation ({len(pix)} < {MIN_CV_FRAMES})",
        )
    fold_of, folds = fold_assignment(fit.data, cv_folds)
    fits = [fit] + [_candidate_fit(fit, spec, max_iterations) for spec in specs[1:]]
    mse = [cv_scores(f, fold_of, folds)[pix] for f in fits]
    candidates = [_scored(s, f, m, mse[0]) for s, f, m in zip(specs, fits, mse, strict=True)]
    best, reason = _best_candidate(candidates, float(np.mean(mse[0])))
    spent = sum(f.iterations for f in fits[1:])
    chosen = fits[best]
    fit = dataclasses.replace(
        fit,
        state=chosen.state,
        levels=chosen.levels,
        info=chosen.info,
        iterations=fit.iterations + spent,
    )
    selection = ModelSelection(
        chosen=candidates[best].model, folds=folds, candidates=tuple(candidates), reason=reason
    )
    return fit, selection


def selection_score(fit: NoiseFit, selection: ModelSelection, *, cv_folds: int) -> float:
    """Held-out RMS of a selection's chosen candidate.

    Cross-validates `fit` itself when the selection ran none (robot exact); inf with too few
    frames.
    """
    for c in selection.candidates:
        if c.model is selection.chosen and math.isfinite(c.heldout_rmse_px):
            return float(c.heldout_rmse_px)
    pix = fit.data.pixel_frames
    if len(pix) < MIN_CV_FRAMES:
        return float("inf")
    fold_of, folds = fold_assignment(fit.data, cv_folds)
    return float(np.sqrt(np.mean(cv_scores(fit, fold_of, folds)[pix])))


def cv_scores(fit: NoiseFit, fold_of: IntArray, folds: int) -> FloatArray:
    """Held-out mean squared pixel error per frame of a fitted model (K-fold).

    Each fold's training fit is one exact Gauss-Newton step from the all-frames fit on the
    reduced system with the held-out frames' terms removed (`frame_reduced_blocks`); held-out
    corners are predicted through their measured robot poses (no correction).
    """
    data = fit.data
    state = fit.state
    weights, lin, neq = linearize_fit(fit)
    si, bi = frame_reduced_blocks(data, lin, weights, neq)
    s_all = si.sum(axis=0)
    b_all = bi.sum(axis=0)
    out = np.full(data.n_frames, np.nan)
    for f in range(folds):
        test = np.flatnonzero(fold_of == f)
        s_tr = s_all - si[test].sum(axis=0)
        b_tr = b_all - bi[test].sum(axis=0)
        try:
            step = -solve_spd(s_tr, b_tr)
        except SolverError:
            step = np.zeros(state.n_global)
        moved = state.retract(step, np.zeros_like(state.delta))
        d_te = data.subset(test)
        pred = linearize(d_te, moved.with_delta(np.zeros((len(test), 6))), jacobian=False)
        counts = d_te.corners_per_frame()
        sq = d_te.frame_sums(np.sum(pred.pix_res**2, axis=1))
        frames = d_te.pixel_frames
        out[test[frames]] = sq[frames] / (2.0 * counts[frames])
    return out


__all__ = [
    "CANDIDATE_VCE_ITERATIONS",
    "DEFLATION_FACTOR",
    "INFLATION_FACTOR",
    "MIN_CV_FRAMES",
    "SELECTION_MIN_GAIN",
    "SELECTION_MIN_GAIN_EXACT",
    "SELECTION_Z",
    "cv_scores",
    "fold_assignment",
    "select_robot_model",
    "selection_score",
]
