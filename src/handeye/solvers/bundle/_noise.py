"""Noise levels of the bundle adjustment: variance components iterated with the fit.

Method (Foerstner / Helmert variance-component estimation, iterated with the fit):

The observations fall into groups g: corner pixels (one sigma for both coordinates),
pose-only observations (rotation, translation) and the robot-pose pseudo-observations
`d_i = 0` (rotation, translation), each with weight `W_g = I / sigma_g^2`. With the normal
matrix `N = sum_g J_g^T W_g J_g` at the current fit, group g's redundancy is

    r_g = n_g - tr(W_g J_g N^-1 J_g^T),        sum_g r_g = n_obs - n_params,

and its variance is re-estimated as `sigma_g^2 <- v_g^T v_g / r_g` (v: the group's residuals).
The fit and the estimates are alternated until they stop changing. Details:

- The robot groups' traces come from the diagonal 6x6 blocks of `N^-1` for each frame's
  correction (Schur complement, `._lm.covariance_blocks`); the pixel group's
  trace is what remains of `n_params`.
- Pixels carry a Huber loss (threshold `k sigma`, on each corner's 2-vector norm); their
  estimate uses the weighted residuals `sum w_c |e_c|^2` divided by `kappa(k) r_px`, where
  `kappa(k) = (E[s^2; s < k] + k E[s; s > k]) / 2` for a Rayleigh-distributed `s` makes the
  estimate consistent for Gaussian noise.
- The fixed-point map converges linearly, slowly for a group the data barely resolve (rate
  about `1 - r_g / n_g`), so it starts from robust estimates (`._robust`).
- A robot group whose redundancy share `r_g / n_g` falls below `EXACT_REDUNDANCY_SHARE` (the
  pixels cannot see that noise) or whose sigma falls below the floor is declared exact
  (`sigma = 0`: the correction component is fixed at zero).
- The robust variant (used while outlier frames may still be present) weights each frame's
  contribution to a robot group by `min(1, c^2 / z_i)` with `z_i = |d_i|^2 / (sigma^2 r_{g,i})`
  (expected 1; `c^2 = ROBUST_FRAME_C2`), a Huber-type bounded-influence estimate:
  `sigma^2 = sum w_i |d_i|^2 / sum w_i r_{g,i}`.

The robot-noise model choice by cross-validation lives in `._selection`.

Robot noise and pose-only-observation noise are confounded frame by frame (both are a 6-DoF
error per frame); with pose-only data the robot noise stays at its given value (default exact).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from handeye._types import FloatArray
from handeye.solvers.bundle._lm import (
    COST_RTOL,
    LOOSE_COST_RTOL,
    LMInfo,
    NormalEquations,
    Weights,
    covariance_blocks,
    levenberg_marquardt,
    normal_equations,
)
from handeye.solvers.bundle._model import Linearization, ModelData, ModelState, linearize
from handeye.solvers.bundle._types import ROBOT_EXACT_ROT_RAD, ROBOT_EXACT_TRANS_M, NoiseLevels

EXACT_REDUNDANCY_SHARE = 0.05
"""A robot group whose redundancy share r/n falls below this is declared exact."""

MAX_LOG_STEP = math.log(100.0)
"""Largest change of a variance in one update (factor 100)."""

CHI2_3_MEDIAN = 2.3659738843753377
"""Median of chi-square(3) (`scipy.special.chdtri(3, 0.5)`, a test checks it; a constant here
because `scipy.special` costs 0.2 s to import)."""

CHI2_3_MEDIAN_RATIO = CHI2_3_MEDIAN / 3.0
"""Median of chi-square(3) / 3 (robust starting scales)."""

ROBUST_FRAME_C2 = 9.0
"""Robust variant: a frame whose `|d_i|^2 / (sigma^2 r_i)` exceeds this is down-weighted."""


def huber_consistency(k: float) -> float:
    """`kappa(k)`: expected Huber-weighted squared norm per coordinate for unit 2-D Gaussians."""
    if not math.isfinite(k):
        return 1.0
    tail = math.exp(-0.5 * k * k)
    inner = 2.0 - (k * k + 2.0) * tail
    normal_sf = 0.5 * math.erfc(k / math.sqrt(2.0))  # P(N(0, 1) > k)
    outer = k * (k * tail + math.sqrt(2.0 * math.pi) * normal_sf)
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
    estimates: Mapping[str, GroupEstimate],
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


VCE_TOL = 1e-2
"""Variance-component iterations stop when no sigma changes by more than this fraction."""


def robust_scale(values: FloatArray, dof: float = 3.0) -> float:
    """Robust sigma per component from squared norms of dof-vectors (median based)."""
    if values.size == 0:
        return 0.0
    ratio = CHI2_3_MEDIAN_RATIO if dof == 3.0 else 1.0
    return math.sqrt(max(float(np.median(values)) / (dof * ratio), 0.0))


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class NoiseFit:
    """One fit with its noise model: data, state, levels and which levels are estimated.

    Attributes:
        data: Observations of the frames in the fit.
        state: The current estimate.
        levels: The current noise levels.
        estimate: Names of the levels still re-estimated from the data.
        huber_k: Huber threshold in units of the pixel noise.
        iterations: Levenberg-Marquardt iterations spent on this fit so far.
        info: Outcome of the last Levenberg-Marquardt run (None before the first).
        groups: The last variance-component estimates, by level name.
    """

    data: ModelData
    state: ModelState
    levels: NoiseLevels
    estimate: frozenset[str]
    huber_k: float
    iterations: int = 0
    info: LMInfo | None = None
    groups: Mapping[str, GroupEstimate] = field(default_factory=dict)


def run_fit(fit: NoiseFit, max_iterations: int, *, final: bool = False) -> NoiseFit:
    """Levenberg-Marquardt at the fit's current levels (loose tolerance unless `final`)."""
    state, info = levenberg_marquardt(
        fit.data,
        fit.state,
        fit.levels.weights(fit.huber_k),
        max_iterations=max_iterations,
        cost_rtol=COST_RTOL if final else LOOSE_COST_RTOL,
    )
    return dataclasses.replace(
        fit, state=state, info=info, iterations=fit.iterations + info.iterations
    )


def linearize_fit(fit: NoiseFit) -> tuple[Weights, Linearization, NormalEquations]:
    """The weights, linearisation and normal equations at a fit's state and levels."""
    weights = fit.levels.weights(fit.huber_k)
    lin = linearize(fit.data, fit.state)
    return weights, lin, normal_equations(fit.data, fit.state, lin, weights)


def update_levels(fit: NoiseFit, *, robust: bool) -> tuple[NoiseFit, float]:
    """One variance-component update at the current fit (robot groups found exact leave it).

    Returns:
        (the fit with new levels and group estimates, largest relative change of a sigma).
    """
    weights, lin, neq = linearize_fit(fit)
    groups = variance_components(fit.data, fit.state, lin, neq, weights, robust=robust)
    new_levels, change = updated_levels(fit.levels, groups, fit.estimate)
    exact = {
        name
        for name in fit.estimate
        if name.startswith("robot") and float(getattr(new_levels, name)) == 0.0
    }
    updated = dataclasses.replace(
        fit, groups=groups, estimate=fit.estimate - exact, levels=new_levels
    )
    return updated, change


def variance_component_fits(
    fit: NoiseFit, *, robust: bool, max_vce: int, max_iterations: int, tol: float = VCE_TOL
) -> Iterator[NoiseFit]:
    """Alternate fits and variance-component updates, yielding the fit after every step.

    The last value is the settled fit (no sigma changes by more than `tol`, or `max_vce`
    updates). A caller that gives up on an attempt midway (an error) keeps the last value, with
    the iterations spent so far.
    """
    fit = run_fit(fit, max_iterations)
    yield fit
    for _ in range(max_vce):
        if not fit.estimate:
            break
        fit, change = update_levels(fit, robust=robust)
        yield fit
        if change < tol:
            break
        fit = run_fit(fit, max_iterations)
        yield fit


def iterate_variance_components(
    fit: NoiseFit, *, robust: bool, max_vce: int, max_iterations: int, tol: float = VCE_TOL
) -> NoiseFit:
    """Alternate fits and variance-component updates until the levels settle (`tol`)."""
    for step in variance_component_fits(
        fit, robust=robust, max_vce=max_vce, max_iterations=max_iterations, tol=tol
    ):
        fit = step
    return fit


__all__ = [
    "CHI2_3_MEDIAN",
    "CHI2_3_MEDIAN_RATIO",
    "EXACT_REDUNDANCY_SHARE",
    "VCE_TOL",
    "GroupEstimate",
    "NoiseFit",
    "huber_consistency",
    "iterate_variance_components",
    "linearize_fit",
    "robust_scale",
    "run_fit",
    "update_levels",
    "updated_levels",
    "variance_component_fits",
    "variance_components",
]
