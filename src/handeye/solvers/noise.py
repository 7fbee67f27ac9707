"""Noise levels of the bundle adjustment: variance components and the robot-noise model choice.

Method (Foerstner / Helmert variance-component estimation, iterated with the fit):

The observations fall into groups g: corner pixels (one sigma for both coordinates),
pose-only observations (rotation, translation) and the robot-pose pseudo-observations
`d_i = 0` (rotation, translation), each with weight `W_g = I / sigma_g^2`. With the normal
matrix `N = sum_g J_g^T W_g J_g` at the current fit, group g's redundancy is

    r_g = n_g - tr(W_g J_g N^-1 J_g^T),        sum_g r_g = n_obs - n_params,

and its variance is re-estimated as `sigma_g^2 <- v_g^T v_g / r_g` (v: the group's residuals).
The fit and the estimates are alternated until they stop changing. Details:

- The robot groups' traces come from the diagonal 6x6 blocks of `N^-1` for each frame's
  correction (Schur complement, `handeye.solvers._lm.covariance_blocks`); the pixel group's
  trace is what remains of `n_params`.
- Pixels carry a Huber loss (threshold `k sigma`, on each corner's 2-vector norm); their
  estimate uses the weighted residuals `sum w_c |e_c|^2` divided by `kappa(k) r_px`, where
  `kappa(k) = (E[s^2; s < k] + k E[s; s > k]) / 2` for a Rayleigh-distributed `s` makes the
  estimate consistent for Gaussian noise.
- The fixed-point map converges linearly, slowly for a group the data barely resolve (rate
  about `1 - r_g / n_g`), so it starts from robust estimates (`handeye.solvers.robust`).
- A robot group whose redundancy share `r_g / n_g` falls below `EXACT_REDUNDANCY_SHARE` (the
  pixels cannot see that noise) or whose sigma falls below the floor is declared exact
  (`sigma = 0`: the correction component is fixed at zero).
- The robust variant (used while outlier frames may still be present) weights each frame's
  contribution to a robot group by `min(1, c^2 / z_i)` with `z_i = |d_i|^2 / (sigma^2 r_{g,i})`
  (expected 1; `c^2 = ROBUST_FRAME_C2`), a Huber-type bounded-influence estimate:
  `sigma^2 = sum w_i |d_i|^2 / sum w_i r_{g,i}`.

The robot-noise model choice (`select_robot_model`; procedure in `handeye.solvers.bundle`,
stage 5) scores candidate robot sigmas by K-fold cross-validation on held-out corners
(`cv_scores`: each fold's training fit is one exact Gauss-Newton step on the reduced system
with the held-out frames' terms removed).

Robot noise and pose-only-observation noise are confounded frame by frame (both are a 6-DoF
error per frame); with pose-only data the robot noise stays at its given value (default exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from scipy import stats

from handeye._types import FloatArray, IntArray
from handeye.errors import InvalidInputError, SolverError
from handeye.solvers import _bundle_model as bm
from handeye.solvers._bundle_model import Linearization, ModelData, ModelState
from handeye.solvers._lm import (
    COST_RTOL,
    LOOSE_COST_RTOL,
    LMInfo,
    NormalEquations,
    Weights,
    covariance_blocks,
    frame_reduced_blocks,
    levenberg_marquardt,
    normal_equations,
    solve_spd,
)

PIXEL_NOISE_FLOOR_PX = 1e-4
"""Smallest pixel noise used in the weights (noise-free data; keeps the pixel and robot
information within ~1e10 of each other so that the Schur complement stays accurate)."""

POSE_NOISE_FLOOR_RAD = 1e-10
"""Smallest rotation noise of pose-only observations used in the weights."""

POSE_NOISE_FLOOR_M = 1e-10
"""Smallest translation noise of pose-only observations used in the weights."""

ROBOT_EXACT_TRANS_M = 1e-7
"""Robot translation noise at or below this counts as exact (0.1 micrometre)."""

ROBOT_EXACT_ROT_RAD = 1e-8
"""Robot rotation noise at or below this counts as exact."""

EXACT_REDUNDANCY_SHARE = 0.05
"""A robot group whose redundancy share r/n falls below this is declared exact."""

MAX_LOG_STEP = math.log(100.0)
"""Largest change of a variance in one update (factor 100)."""

CHI2_3_MEDIAN_RATIO = float(stats.chi2.median(3) / 3.0)
"""Median of chi-square(3) / 3 (robust starting scales)."""

ROBUST_FRAME_C2 = 9.0
"""Robust variant: a frame whose `|d_i|^2 / (sigma^2 r_i)` exceeds this is down-weighted."""


@dataclass(frozen=True, slots=True, kw_only=True)
class NoiseLevels:
    """Standard deviations of the bundle's noise model (per coordinate or axis).

    Attributes:
        pixel_noise_px: Corner detection noise, pixels per coordinate.
        robot_trans_noise_m: Robot flange translation noise per axis (flange frame), metres;
            0 means the robot translation is treated as exact.
        robot_rot_noise_rad: Robot flange rotation noise per axis (flange frame), radians;
            0 means exact.
        pose_trans_noise_m: Translation noise of pose-only observations (`camera_T_target`
            expressed in the target frame), metres per axis.
        pose_rot_noise_rad: Rotation noise of pose-only observations, radians per axis.
    """

    pixel_noise_px: float = 0.5
    robot_trans_noise_m: float = 0.0
    robot_rot_noise_rad: float = 0.0
    pose_trans_noise_m: float = 1e-3
    pose_rot_noise_rad: float = 1e-3

    def __post_init__(self) -> None:
        for name in (
            "pixel_noise_px",
            "robot_trans_noise_m",
            "robot_rot_noise_rad",
            "pose_trans_noise_m",
            "pose_rot_noise_rad",
        ):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                msg = f"noise levels: expected {name} finite and >= 0, got {value!r}"
                raise InvalidInputError(msg)
            object.__setattr__(self, name, value)

    @property
    def robot_exact(self) -> bool:
        """True when both robot noise levels are zero."""
        return self.robot_trans_noise_m == 0.0 and self.robot_rot_noise_rad == 0.0

    def weights(self, huber_k: float) -> Weights:
        """The normal equations' view of these levels (floors applied)."""
        r = self.robot_rot_noise_rad if self.robot_rot_noise_rad > ROBOT_EXACT_ROT_RAD else 0.0
        t = self.robot_trans_noise_m if self.robot_trans_noise_m > ROBOT_EXACT_TRANS_M else 0.0
        return Weights(
            pixel_sigma_px=max(self.pixel_noise_px, PIXEL_NOISE_FLOOR_PX),
            huber_k=huber_k,
            pose_sigma_rad=max(self.pose_rot_noise_rad, POSE_NOISE_FLOOR_RAD),
            pose_sigma_m=max(self.pose_trans_noise_m, POSE_NOISE_FLOOR_M),
            robot_sigma=(r, r, r, t, t, t),
        )

    def replace(self, **changes: float) -> NoiseLevels:
        """Return a copy with some levels changed."""
        values = {
            "pixel_noise_px": self.pixel_noise_px,
            "robot_trans_noise_m": self.robot_trans_noise_m,
            "robot_rot_noise_rad": self.robot_rot_noise_rad,
            "pose_trans_noise_m": self.pose_trans_noise_m,
            "pose_rot_noise_rad": self.pose_rot_noise_rad,
        }
        values.update(changes)
        return NoiseLevels(**values)


def huber_consistency(k: float) -> float:
    """`kappa(k)`: expected Huber-weighted squared norm per coordinate for unit 2-D Gaussians."""
    if not math.isfinite(k):
        return 1.0
    tail = math.exp(-0.5 * k * k)
    inner = 2.0 - (k * k + 2.0) * tail
    outer = k * (k * tail + math.sqrt(2.0 * math.pi) * float(stats.norm.sf(k)))
    return 0.5 * (inner + outer)


@dataclass(frozen=True, slots=True, kw_only=True)
class GroupEstimate:
    """One variance component: observations, redundancy and weighted residual sum.

    Attributes:
        name: Field of `NoiseLevels` the group estimates.
        n_obs: Number of scalar observations.
        redundancy: `r_g`.
        ssr: Sum of squared residuals (robust-weighted for pixels, unweighted units otherwise).
        sigma: The group's new standard deviation estimate.
    """

    name: str
    n_obs: int
    redundancy: float
    ssr: float
    sigma: float


def variance_components(
    data: ModelData,
    state: ModelState,
    lin: Linearization,
    neq: NormalEquations,
    weights: Weights,
    *,
    robust: bool,
) -> dict[str, GroupEstimate]:
    """Estimate every group's variance at a converged fit (module docstring).

    Returns:
        Group name (a `NoiseLevels` field) -> estimate.
    """
    s_inv, local, cross = covariance_blocks(neq)
    out: dict[str, GroupEstimate] = {}
    free = neq.free
    prior = weights.prior_info
    n = data.n_frames
    used = 0.0
    for name, sl in (("robot_rot_noise_rad", slice(0, 3)), ("robot_trans_noise_m", slice(3, 6))):
        if not free[sl].all() or n == 0:
            continue
        trace_i = np.einsum("nkk->n", local[:, sl, sl]) * prior[sl][0]
        r_i = 3.0 - trace_i
        red = float(r_i.sum())
        used += float(trace_i.sum())
        sq = np.sum(state.delta[:, sl] ** 2, axis=1)
        ssr = float(sq.sum())
        if robust:
            sigma_old = float(weights.robot_sigma[sl.start])
            z = sq / np.maximum(sigma_old**2 * r_i, 1e-300)
            omega = np.minimum(1.0, ROBUST_FRAME_C2 / np.maximum(z, 1e-300))
            var = float(np.sum(omega * sq)) / max(float(np.sum(omega * r_i)), 1e-12)
        else:
            var = ssr / max(red, 1e-12)
        out[name] = GroupEstimate(
            name=name, n_obs=3 * n, redundancy=red, ssr=ssr, sigma=math.sqrt(max(var, 0.0))
        )
    if data.n_poses and lin.pose_jg is not None and lin.pose_jl is not None:
        pf = data.pose_frame
        jg = lin.pose_jg
        jl = lin.pose_jl * free
        q = (
            np.einsum("pig,gh,pjh->pij", jg, s_inv, jg)
            + np.einsum("pig,pgk,pjk->pij", jg, cross[pf], jl)
            + np.einsum("pik,pgk,pjg->pij", jl, cross[pf], jg)
            + np.einsum("pik,pkl,pjl->pij", jl, local[pf], jl)
        )
        info = weights.pose_info
        for name, sl in (("pose_rot_noise_rad", slice(0, 3)), ("pose_trans_noise_m", slice(3, 6))):
            trace = float(np.einsum("pkk->", q[:, sl, sl]) * info[sl][0])
            used += trace
            red = 3.0 * data.n_poses - trace
            ssr = float(np.sum(lin.pose_res[:, sl] ** 2))
            out[name] = GroupEstimate(
                name=name,
                n_obs=3 * data.n_poses,
                redundancy=red,
                ssr=ssr,
                sigma=math.sqrt(ssr / max(red, 1e-12)),
            )
    if data.n_corners:
        n_params = state.n_global + n * int(free.sum())
        red = 2.0 * data.n_corners - (n_params - used)
        norms2 = np.sum(lin.pix_res**2, axis=1)
        ssr = float(np.sum(neq.pixel_weights * norms2))
        kappa = huber_consistency(weights.huber_k)
        var = ssr / (kappa * max(red, 1e-12))
        out["pixel_noise_px"] = GroupEstimate(
            name="pixel_noise_px",
            n_obs=2 * data.n_corners,
            redundancy=red,
            ssr=ssr,
            sigma=math.sqrt(var),
        )
    return out


def updated_levels(
    levels: NoiseLevels,
    estimates: dict[str, GroupEstimate],
    estimate: frozenset[str],
) -> tuple[NoiseLevels, float]:
    """Apply the update to the groups in `estimate`.

    Args:
        levels: Current levels.
        estimates: This iteration's group estimates.
        estimate: Groups to update.

    Returns:
        (new levels, largest relative change of a standard deviation).
    """
    changes: dict[str, float] = {}
    worst = 0.0
    for name in estimate:
        est = estimates.get(name)
        old = float(getattr(levels, name))
        if est is None or old <= 0.0:
            continue
        if est.sigma <= 0.0:
            changes[name] = 0.0
            worst = max(worst, 1.0)
            continue
        share = est.redundancy / max(est.n_obs, 1)
        log_step = math.log(est.sigma**2 / old**2)
        log_step = max(-MAX_LOG_STEP, min(MAX_LOG_STEP, log_step))
        new = old * math.exp(0.5 * log_step)
        if name.startswith("robot"):
            floor = ROBOT_EXACT_ROT_RAD if name == "robot_rot_noise_rad" else ROBOT_EXACT_TRANS_M
            if new <= floor or share < EXACT_REDUNDANCY_SHARE:
                new = 0.0
        changes[name] = new
        worst = max(worst, abs(new - old) / old)
    return levels.replace(**changes), worst


def redundancy_shares(estimates: dict[str, GroupEstimate]) -> dict[str, float]:
    """`r_g / n_g` per group (how much of a group's information is its own)."""
    return {k: v.redundancy / max(v.n_obs, 1) for k, v in estimates.items()}


def as_array(levels: NoiseLevels) -> FloatArray:
    """Robot prior standard deviations (rad x3, m x3) of a level set."""
    r, t = levels.robot_rot_noise_rad, levels.robot_trans_noise_m
    return np.array([r, r, r, t, t, t])


VCE_TOL = 1e-2
"""Variance-component iterations stop when no sigma changes by more than this fraction."""


@dataclass(slots=True)
class NoiseFit:
    """Mutable bookkeeping of one solve: data, state, levels and what is being estimated."""

    """Mutable bookkeeping of one solve (internal)."""

    data: bm.ModelData
    state: bm.ModelState
    levels: NoiseLevels
    estimate: frozenset[str]
    huber_k: float
    iterations: int = 0
    info: LMInfo | None = None
    groups: dict[str, GroupEstimate] = field(default_factory=dict)


def run_fit(fit: NoiseFit, max_iterations: int, *, final: bool = False) -> None:
    """Levenberg-Marquardt at the fit's current levels (loose tolerance unless `final`)."""
    fit.state, fit.info = levenberg_marquardt(
        fit.data,
        fit.state,
        fit.levels.weights(fit.huber_k),
        max_iterations=max_iterations,
        cost_rtol=COST_RTOL if final else LOOSE_COST_RTOL,
    )
    fit.iterations += fit.info.iterations


def iterate_variance_components(
    fit: NoiseFit, *, robust: bool, max_vce: int, max_iterations: int, tol: float = VCE_TOL
) -> None:
    """Alternate fits and variance-component updates until the levels settle (`tol`)."""
    run_fit(fit, max_iterations)
    for _ in range(max_vce):
        if not fit.estimate:
            break
        weights = fit.levels.weights(fit.huber_k)
        lin = bm.linearize(fit.data, fit.state)
        neq = normal_equations(fit.data, fit.state, lin, weights)
        fit.groups = variance_components(fit.data, fit.state, lin, neq, weights, robust=robust)
        new_levels, change = updated_levels(fit.levels, fit.groups, fit.estimate)
        exact = {
            name
            for name in fit.estimate
            if name.startswith("robot") and float(getattr(new_levels, name)) == 0.0
        }
        fit.estimate = fit.estimate - exact
        fit.levels = new_levels
        if change < tol:
            break
        run_fit(fit, max_iterations)


SELECTION_Z = 2.0
"""Standard errors by which a candidate must beat the VCE model to be chosen instead."""

SELECTION_MIN_GAIN = 0.10
"""Smallest relative reduction of the held-out mean squared error for a candidate to replace
the VCE model (random robot noise gives a few per cent at most; systematic real-robot errors
tens of per cent)."""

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
        (RobotModel.EXACT, 0.0, 0.0, 0.0),
        (RobotModel.DEFLATED, DEFLATION_FACTOR, DEFLATION_FACTOR * r, DEFLATION_FACTOR * t),
        (RobotModel.INFLATED, INFLATION_FACTOR, INFLATION_FACTOR * r, INFLATION_FACTOR * t),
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
    best = min(range(len(cands_list)), key=lambda i: cands_list[i].diff_vs_estimated_px2)
    cb = cands_list[best]
    base_mse = float(np.mean(base))
    gain = -cb.diff_vs_estimated_px2 / base_mse if base_mse > 0.0 else 0.0
    if (
        best != 0
        and -cb.diff_vs_estimated_px2 > SELECTION_Z * cb.diff_se_px2
        and gain >= SELECTION_MIN_GAIN
    ):
        reason = (
            f"{cb.model.value} (x{cb.scale:g}) predicts held-out corners better than the VCE "
            f"estimate by {-cb.diff_vs_estimated_px2:.3g} px^2 per frame ({100 * gain:.0f} % of "
            f"its MSE, > {SELECTION_Z:g} SE = {SELECTION_Z * cb.diff_se_px2:.3g})"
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
    "EXACT_REDUNDANCY_SHARE",
    "PIXEL_NOISE_FLOOR_PX",
    "ROBOT_EXACT_ROT_RAD",
    "ROBOT_EXACT_TRANS_M",
    "VCE_TOL",
    "GroupEstimate",
    "ModelCandidate",
    "ModelSelection",
    "NoiseFit",
    "NoiseLevels",
    "RobotModel",
    "cv_scores",
    "huber_consistency",
    "iterate_variance_components",
    "redundancy_shares",
    "run_fit",
    "select_robot_model",
    "selection_score",
    "updated_levels",
    "variance_components",
]
