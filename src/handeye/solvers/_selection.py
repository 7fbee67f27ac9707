"""Robot-noise model choice of the bundle adjustment by internal K-fold cross-validation.

`select_robot_model` (procedure in `handeye.solvers.bundle`, stage 5) scores candidate robot
sigmas - the variance-component estimate, deflated x0.1, inflated x3 and an isotropic variant -
on held-out corners (`cv_scores`: each fold's training fit is one exact Gauss-Newton step on the
reduced system with the held-out frames' terms removed; held-out corners are predicted through
their measured robot poses). The exact-robot model is not a candidate: on real robots with
systematic kinematic errors the held-out corners can favour it while it pushes the whole
kinematic error into the mount (worse than the closed forms); a robot the pixels cannot
resolve is declared exact by the variance components themselves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from handeye._types import FloatArray, IntArray
from handeye.errors import SolverError
from handeye.solvers import _bundle_model as bm
from handeye.solvers._lm import frame_reduced_blocks, normal_equations, solve_spd
from handeye.solvers.noise import NoiseFit, iterate_variance_components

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


class RobotModel(str, Enum):
    """How the robot poses' noise is modelled in the fit."""

    EXACT = "exact"
    DEFLATED = "deflated"
    ESTIMATED = "estimated"
    INFLATED = "inflated"
    ISOTROPIC = "isotropic"
    GIVEN = "given"


@dataclass(frozen=True, slots=True, kw_only=True)
class ModelCandidate:
    """One robot-noise model scored by the internal cross-validation.

    Attributes:
        model: Which candidate.
        scale: Its robot sigmas relative to the VCE estimate (0: exact).
        robot_trans_noise_m: Its translation sigma (0: exact).
        robot_rot_noise_rad: Its rotation sigma (0: exact).
        pixel_noise_px: Pixel noise re-estimated under this model.
        heldout_rmse_px: Held-out corner RMS per coordinate, predicted through measured poses.
        diff_vs_estimated_px2: Mean per-frame MSE minus the VCE model's, px^2 (negative: better).
        diff_se_px2: Standard error of that paired difference.
    """

    model: RobotModel
    scale: float
    robot_trans_noise_m: float
    robot_rot_noise_rad: float
    pixel_noise_px: float
    heldout_rmse_px: float
    diff_vs_estimated_px2: float
    diff_se_px2: float


@dataclass(frozen=True, slots=True, kw_only=True)
class ModelSelection:
    """Outcome of the robot-noise model choice.

    Attributes:
        chosen: The model used for the final fit.
        folds: Cross-validation folds (0 when no cross-validation ran).
        candidates: Scores of every candidate.
        reason: One-line explanation.
    """

    chosen: RobotModel
    folds: int
    candidates: tuple[ModelCandidate, ...]
    reason: str


def select_robot_model(fit: NoiseFit, *, cv_folds: int, max_iterations: int) -> ModelSelection:
    """Choose the robot-noise model by K-fold cross-validation (module docstring, stage 5).

    Every candidate is fitted on all frames with its own re-estimated pixel noise (so that its
    Huber threshold matches its residuals); the chosen candidate's fit replaces `fit`'s.
    """
    levels = fit.levels
    r, t = levels.robot_rot_noise_rad, levels.robot_trans_noise_m
    if levels.robot_exact:
        cand = ModelCandidate(
            model=RobotModel.EXACT,
            scale=0.0,
            robot_trans_noise_m=0.0,
            robot_rot_noise_rad=0.0,
            pixel_noise_px=levels.pixel_noise_px,
            heldout_rmse_px=float("nan"),
            diff_vs_estimated_px2=0.0,
            diff_se_px2=0.0,
        )
        return ModelSelection(
            chosen=RobotModel.EXACT,
            folds=0,
            candidates=(cand,),
            reason="variance components found no robot noise the pixels can resolve",
        )
    data = fit.data
    pix = data.pixel_frames
    specs: list[tuple[RobotModel, float, float, float]] = [
        (RobotModel.ESTIMATED, 1.0, r, t),
        (RobotModel.DEFLATED, DEFLATION_FACTOR, DEFLATION_FACTOR * r, DEFLATION_FACTOR * t),
        (RobotModel.INFLATED, INFLATION_FACTOR, INFLATION_FACTOR * r, INFLATION_FACTOR * t),
        (RobotModel.EXACT, 0.0, 0.0, 0.0),
    ]
    lever = float(np.median(np.linalg.norm(bm.chain(data, fit.state).c_t, axis=1)))
    if r > 0.0 and t > 0.0 and lever > 0.0:
        specs.append((RobotModel.ISOTROPIC, 1.0, max(r, t / lever), max(t, r * lever)))
    if len(pix) < MIN_CV_FRAMES:
        cands = tuple(
            ModelCandidate(
                model=m,
                scale=f,
                robot_trans_noise_m=tt,
                robot_rot_noise_rad=rr,
                pixel_noise_px=levels.pixel_noise_px,
                heldout_rmse_px=float("nan"),
                diff_vs_estimated_px2=0.0,
                diff_se_px2=0.0,
            )
            for m, f, rr, tt in specs
        )
        return ModelSelection(
            chosen=RobotModel.ESTIMATED,
            folds=0,
            candidates=cands,
            reason=f"too few corner frames for cross-validation ({len(pix)} < {MIN_CV_FRAMES})",
        )
    folds = min(cv_folds, len(pix))
    fold_of = np.full(data.n_frames, -1)
    fold_of[pix] = np.arange(len(pix)) % folds
    pixel_estimated = "pixel_noise_px" in fit.estimate or "pixel_noise_px" in fit.groups
    fits: list[NoiseFit] = []
    mse: list[FloatArray] = []
    for k, (_, _, rr, tt) in enumerate(specs):
        cand_fit = NoiseFit(
            data=data,
            state=fit.state,
            levels=levels.replace(robot_rot_noise_rad=rr, robot_trans_noise_m=tt),
            estimate=frozenset({"pixel_noise_px"}) if pixel_estimated and k > 0 else frozenset(),
            huber_k=fit.huber_k,
        )
        if k == 0:
            cand_fit.info = fit.info
        else:
            iterate_variance_components(
                cand_fit,
                robust=False,
                max_vce=CANDIDATE_VCE_ITERATIONS,
                max_iterations=max_iterations,
                tol=CANDIDATE_VCE_TOL,
            )
        fit.iterations += cand_fit.iterations
        fits.append(cand_fit)
        mse.append(cv_scores(cand_fit, fold_of, folds)[pix])
    base = mse[0]
    cands_list: list[ModelCandidate] = []
    for (model, factor, rr, tt), cf, m in zip(specs, fits, mse, strict=True):
        diff = m - base
        se = float(np.std(diff, ddof=1) / math.sqrt(len(diff))) if len(diff) > 1 else 0.0
        cands_list.append(
            ModelCandidate(
                model=model,
                scale=factor,
                robot_trans_noise_m=tt,
                robot_rot_noise_rad=rr,
                pixel_noise_px=cf.levels.pixel_noise_px,
                heldout_rmse_px=float(np.sqrt(np.mean(m))),
                diff_vs_estimated_px2=float(np.mean(diff)),
                diff_se_px2=se,
            )
        )
    base_mse = float(np.mean(base))

    def gain_of(c: ModelCandidate) -> float:
        return -c.diff_vs_estimated_px2 / base_mse if base_mse > 0.0 else 0.0

    def qualifies(c: ModelCandidate) -> bool:
        needed = SELECTION_MIN_GAIN_EXACT if c.model is RobotModel.EXACT else SELECTION_MIN_GAIN
        return -c.diff_vs_estimated_px2 > SELECTION_Z * c.diff_se_px2 and gain_of(c) >= needed

    eligible = [i for i in range(1, len(cands_list)) if qualifies(cands_list[i])]
    if eligible:
        best = min(eligible, key=lambda i: cands_list[i].diff_vs_estimated_px2)
        cb = cands_list[best]
        reason = (
            f"{cb.model.value} (x{cb.scale:g}) predicts held-out corners better than the VCE "
            f"estimate by {-cb.diff_vs_estimated_px2:.3g} px^2 per frame ({100 * gain_of(cb):.0f} % "
            f"of its MSE, > {SELECTION_Z:g} SE = {SELECTION_Z * cb.diff_se_px2:.3g})"
        )
        chosen_fit = fits[best]
        fit.state, fit.levels, fit.info = chosen_fit.state, chosen_fit.levels, chosen_fit.info
        chosen = cb.model
    else:
        chosen = RobotModel.ESTIMATED
        reason = "no candidate predicts held-out corners significantly better than the VCE estimate"
    return ModelSelection(chosen=chosen, folds=folds, candidates=tuple(cands_list), reason=reason)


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
    folds = min(cv_folds, len(pix))
    fold_of = np.full(fit.data.n_frames, -1)
    fold_of[pix] = np.arange(len(pix)) % folds
    return float(np.sqrt(np.mean(cv_scores(fit, fold_of, folds)[pix])))


def cv_scores(fit: NoiseFit, fold_of: IntArray, folds: int) -> FloatArray:
    """Held-out mean squared pixel error per frame of a fitted model (K-fold).

    Each fold's training fit is one exact Gauss-Newton step from the all-frames fit on the
    reduced system with the held-out frames' terms removed (`frame_reduced_blocks`); held-out
    corners are predicted through their measured robot poses (no correction).
    """
    data = fit.data
    state = fit.state
    weights = fit.levels.weights(fit.huber_k)
    lin = bm.linearize(data, state)
    neq = normal_equations(data, state, lin, weights)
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
        pred = bm.linearize(d_te, moved.with_delta(np.zeros((len(test), 6))), jacobian=False)
        counts = d_te.corners_per_frame()
        sq = np.add.reduceat(np.sum(pred.pix_res**2, axis=1), d_te.corner_starts)
        frames = d_te.pixel_frames
        out[test[frames]] = sq / (2.0 * counts[frames])
    return out


__all__ = [
    "CANDIDATE_VCE_ITERATIONS",
    "DEFLATION_FACTOR",
    "INFLATION_FACTOR",
    "MIN_CV_FRAMES",
    "SELECTION_MIN_GAIN",
    "SELECTION_Z",
    "ModelCandidate",
    "ModelSelection",
    "RobotModel",
    "cv_scores",
    "select_robot_model",
    "selection_score",
]
