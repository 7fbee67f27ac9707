"""Levenberg-Marquardt on the bundle's block structure, with a Schur complement.

The normal matrix has one dense global block (X, Y [, intrinsics]: 12 or 21 parameters) and one
6x6 block per frame (its robot correction), coupled only through the global block:

    [ U    W_1 ... W_n ] [dg  ]     [bg  ]
    [ W_1^T V_1        ] [dl_1]  = -[bl_1]
    [ ...        ...   ] [... ]     [... ]

Eliminating every `dl_i` gives the reduced system `S dg = -bg + sum W_i V_i^-1 bl_i` with
`S = U - sum W_i V_i^-1 W_i^T`, then `dl_i = -V_i^-1 (bl_i + W_i^T dg)`; the cost is linear in
the number of frames. Damping is Marquardt's (`lambda diag(N)`), adapted by Nielsen's rule.

Pixel residuals carry a Huber loss on each corner's 2-vector norm `s` (threshold `k`):
`rho(s) = s^2` for `s <= k`, `2 k s - k^2` beyond, applied by iteratively re-weighting
(`w = min(1, k / s)`) at every linearisation.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from handeye._types import FloatArray
from handeye.errors import SolverError
from handeye.solvers.bundle._model import (
    Linearization,
    ModelData,
    ModelState,
    linearize,
    prior_terms,
)

logger = logging.getLogger(__name__)

INITIAL_DAMPING = 1e-4
"""Starting Marquardt factor (relative to the normal matrix diagonal)."""

STEP_TOL = 1e-10
"""Stop when the largest step component falls below this (radians, metres; intrinsics relative)."""

COST_RTOL = 1e-10
"""Stop when an accepted step lowers the cost by less than this fraction (final fits)."""

LOOSE_COST_RTOL = 1e-6
"""The same for intermediate fits (noise levels still changing)."""

SINGULAR_RCOND = 1e-13
"""Reciprocal condition number (of the scaled reduced system) below which it is singular."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Weights:
    """The noise model as the normal equations see it.

    Attributes:
        pixel_sigma_px: Corner noise, pixels (per coordinate).
        huber_k: Huber threshold in units of `pixel_sigma_px` (inf: plain least squares).
        pose_sigma_rad: Rotation noise of pose-only observations (radians per axis).
        pose_sigma_m: Translation noise of pose-only observations (metres per axis).
        robot_sigma: Prior standard deviation of each correction component (rad x3, m x3);
            0 means that component is exact (fixed at zero).
    """

    pixel_sigma_px: float
    huber_k: float
    pose_sigma_rad: float
    pose_sigma_m: float
    robot_sigma: tuple[float, float, float, float, float, float]

    @property
    def robot_free(self) -> FloatArray:
        """Boolean mask (6,) of the correction components that are estimated."""
        return np.asarray(np.asarray(self.robot_sigma) > 0.0)

    @property
    def prior_info(self) -> FloatArray:
        """Prior information (inverse variance) per component, 0 for exact ones, (6,)."""
        s = np.asarray(self.robot_sigma, dtype=np.float64)
        return np.where(s > 0.0, 1.0 / np.where(s > 0.0, s, 1.0) ** 2, 0.0)

    @property
    def pose_info(self) -> FloatArray:
        """Information per pose-residual component, (6,)."""
        return np.array([1.0 / self.pose_sigma_rad**2] * 3 + [1.0 / self.pose_sigma_m**2] * 3)

    @property
    def huber_threshold_px(self) -> float:
        """Huber threshold in pixels."""
        return float(self.huber_k * self.pixel_sigma_px)


def huber_weights(norms: FloatArray, threshold: float) -> FloatArray:
    """IRLS weights `min(1, k / s)` of residual norms."""
    if not np.isfinite(threshold):
        return np.ones_like(norms)
    return np.asarray(np.where(norms <= threshold, 1.0, threshold / np.maximum(norms, 1e-300)))


def huber_cost(norms: FloatArray, threshold: float) -> FloatArray:
    """Huber loss of residual norms (equals the squared norm inside the threshold)."""
    if not np.isfinite(threshold):
        return np.asarray(norms**2)
    return np.asarray(
        np.where(norms <= threshold, norms**2, 2.0 * threshold * norms - threshold**2)
    )


def global_prior(data: ModelData, state: ModelState) -> tuple[FloatArray, FloatArray]:
    """Prior information (ng, ng) of the global parameters and its gradient half at `state`.

    The kinematic corrections carry a zero-mean prior (`handeye.kinematics.corrections`
    standard deviations); single mount and target-pose parameters carry the data's priors
    (`ModelData.priors`: the user's and the gauges, `._model.prior_terms`); an estimated target
    scale its nominal size's (mean 1, `ModelData.target_scale_std`).
    """
    info = np.zeros((state.n_global, state.n_global))
    grad = np.zeros(state.n_global)
    if data.kin is not None and state.kin_free:
        k = state.kin_slice
        kin_info = data.kin.prior_information(state.kin_free)
        info[k, k] = kin_info
        grad[k] = kin_info @ state.kin
    if data.priors:
        pose_info, pose_grad, _ = prior_terms(
            data.priors, state.x_R, state.x_t, state.y_R, state.y_t
        )
        info[:12, :12] += pose_info
        grad[:12] += pose_grad
    if state.target_scale is not None:
        weight = 1.0 / data.target_scale_std**2
        info[-1, -1] += weight
        grad[-1] += weight * (state.target_scale - 1.0)
    return info, grad


def cost(data: ModelData, state: ModelState, lin: Linearization, weights: Weights) -> float:
    """Total objective: robust pixel cost + pose cost + robot and kinematic priors (whitened)."""
    norms = np.linalg.norm(lin.pix_res, axis=1)
    total = float(huber_cost(norms, weights.huber_threshold_px).sum()) / weights.pixel_sigma_px**2
    if lin.pose_res.size:
        total += float(np.sum(lin.pose_res**2 * weights.pose_info))
    total += float(np.sum(state.delta**2 * weights.prior_info))
    if state.kin_free and data.kin is not None:
        total += float(state.kin @ data.kin.prior_information(state.kin_free) @ state.kin)
    if data.priors:
        total += prior_terms(data.priors, state.x_R, state.x_t, state.y_R, state.y_t)[2]
    if state.target_scale is not None:
        total += (state.target_scale - 1.0) ** 2 / data.target_scale_std**2
    return total


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class NormalEquations:
    """Blocks of the Gauss-Newton normal equations (module docstring).

    Attributes:
        U: Global block, (ng, ng).
        W: Global-local coupling per frame, (n, ng, 6).
        V: Local blocks including the prior, (n, 6, 6).
        bg: Global gradient half, (ng,).
        bl: Local gradient halves, (n, 6).
        pixel_weights: Robust weight of every corner (without 1/sigma^2), (Nc,).
        free: Mask of estimated correction components, (6,).
        prior_info: The global prior's information (in `U`), (ng, ng).
        prior_grad: Its gradient half (in `bg`), (ng,).
    """

    U: FloatArray
    W: FloatArray
    V: FloatArray
    bg: FloatArray
    bl: FloatArray
    pixel_weights: FloatArray
    free: FloatArray
    prior_info: FloatArray
    prior_grad: FloatArray


def normal_equations(
    data: ModelData, state: ModelState, lin: Linearization, weights: Weights
) -> NormalEquations:
    """Assemble the normal equations at a linearisation (robust weights from its residuals)."""
    if lin.pix_jg is None or lin.pix_jl is None or lin.pose_jg is None or lin.pose_jl is None:
        msg = "normal equations need a linearisation with Jacobians"
        raise SolverError(msg)
    ng = state.n_global
    n = data.n_frames
    free = weights.robot_free
    norms = np.linalg.norm(lin.pix_res, axis=1)
    rw = huber_weights(norms, weights.huber_threshold_px)
    w = rw / weights.pixel_sigma_px**2
    jg = lin.pix_jg
    jl = lin.pix_jl * free
    jg_w = jg * w[:, None, None]
    jl_w = jl * w[:, None, None]
    jg2 = jg.reshape(-1, ng)
    U = jg_w.reshape(-1, ng).T @ jg2
    bg = jg_w.reshape(-1, ng).T @ lin.pix_res.reshape(-1)
    W = data.frame_gram(jg_w, jl)
    V = data.frame_gram(jl_w, jl)
    bl = data.frame_sums(np.einsum("cik,ci->ck", jl_w, lin.pix_res))
    if data.n_poses:
        info = weights.pose_info
        pjg = lin.pose_jg
        pjl = lin.pose_jl * free
        pjg_w = pjg * info[None, :, None]
        pjl_w = pjl * info[None, :, None]
        U = U + np.einsum("pig,pih->gh", pjg_w, pjg)
        bg = bg + np.einsum("pig,pi->g", pjg_w, lin.pose_res)
        pf = data.pose_frame
        np.add.at(W, pf, np.matmul(np.transpose(pjg_w, (0, 2, 1)), pjl))
        np.add.at(V, pf, np.matmul(np.transpose(pjl_w, (0, 2, 1)), pjl))
        np.add.at(bl, pf, np.einsum("pik,pi->pk", pjl_w, lin.pose_res))
    g_info, g_grad = global_prior(data, state)
    U = U + g_info
    bg = bg + g_grad
    prior = weights.prior_info
    idx = np.arange(6)
    V[:, idx, idx] += np.where(free, prior, 1.0)
    bl = (bl + state.delta * prior) * free
    if n == 0:
        W = np.zeros((0, ng, 6))
    return NormalEquations(
        U=U,
        W=W,
        V=V,
        bg=bg,
        bl=bl,
        pixel_weights=rw,
        free=free,
        prior_info=g_info,
        prior_grad=g_grad,
    )


def frame_global_blocks(
    data: ModelData, lin: Linearization, weights: Weights, neq: NormalEquations
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Each frame's own part of the global block, gradient and whitened sum of squares.

    `U_i` (n, ng, ng) and `bg_i` (n, ng) without the global prior (`sum_i U_i + prior = U`),
    and the frame's robust-weighted squared residuals over their variances (n,).
    """
    if lin.pix_jg is None or lin.pose_jg is None:
        msg = "frame blocks need a linearisation with Jacobians"
        raise SolverError(msg)
    w = neq.pixel_weights / weights.pixel_sigma_px**2
    jg_w = lin.pix_jg * w[:, None, None]
    ui = data.frame_gram(jg_w, lin.pix_jg)
    bgi = data.frame_sums(np.einsum("cig,ci->cg", jg_w, lin.pix_res))
    ss = data.frame_sums(w * np.sum(lin.pix_res**2, axis=1))
    if data.n_poses:
        info = weights.pose_info
        pjg_w = lin.pose_jg * info[None, :, None]
        np.add.at(ui, data.pose_frame, np.matmul(np.transpose(pjg_w, (0, 2, 1)), lin.pose_jg))
        np.add.at(bgi, data.pose_frame, np.einsum("pig,pi->pg", pjg_w, lin.pose_res))
        np.add.at(ss, data.pose_frame, np.sum(lin.pose_res**2 * info[None, :], axis=1))
    return ui, bgi, ss


def frame_reduced_blocks(
    data: ModelData, lin: Linearization, weights: Weights, neq: NormalEquations
) -> tuple[FloatArray, FloatArray]:
    """Each frame's contribution to the reduced system: `S_i` (n, ng, ng) and `b_i` (n, ng).

    `S_i = U_i - W_i V_i^-1 W_i^T` and `b_i = bg_i - W_i V_i^-1 bl_i`, with `U_i`, `bg_i` the
    frame's own part of the global block and gradient; `sum_i S_i = S` and `sum_i b_i` is the
    reduced gradient. Removing frames from a fit removes exactly their terms. The global prior
    (kinematic corrections, `global_prior`) is shared evenly among the frames, so a fit
    without some frames keeps the rest of it (it is weak: the difference is small).
    """
    ui, bgi, _ = frame_global_blocks(data, lin, weights, neq)
    ng = ui.shape[1]
    v_inv = np.linalg.inv(neq.V)
    wv = neq.W @ v_inv
    si = ui - wv @ np.transpose(neq.W, (0, 2, 1))
    bi = bgi - np.einsum("ngk,nk->ng", wv, neq.bl)
    n = si.shape[0]
    if n:
        si = si + neq.prior_info[None] / n
        bi = bi + neq.prior_grad[None] / n
    if si.shape[1:] != (ng, ng):
        msg = "frame blocks: inconsistent global dimension"
        raise SolverError(msg)
    return si, bi


def solve_spd(matrix: FloatArray, rhs: FloatArray) -> FloatArray:
    """Solve a symmetric positive definite system after Jacobi scaling.

    Raises:
        SolverError: If the matrix is not positive definite or numerically singular.
    """
    d = np.sqrt(np.maximum(np.diag(matrix), 1e-300))
    scaled = matrix / np.outer(d, d)
    try:
        c = np.linalg.cholesky(scaled)
    except np.linalg.LinAlgError:
        msg = (
            "the reduced normal matrix is not positive definite (the data do not constrain X and Y)"
        )
        raise SolverError(msg) from None
    diag = np.diag(c)
    if diag.min() ** 2 < SINGULAR_RCOND * diag.max() ** 2:
        msg = (
            f"the reduced normal matrix is singular (scaled rcond ~ "
            f"{(diag.min() / diag.max()) ** 2:.2e}); the data do not constrain X and Y"
        )
        raise SolverError(msg)
    scale = d if rhs.ndim == 1 else d[:, None]
    y = np.linalg.solve(c, rhs / scale)
    return np.asarray(np.linalg.solve(c.T, y) / scale, dtype=np.float64)


def reduced_system(
    neq: NormalEquations, damping: float = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Schur complement: (S, rhs, V_damped^-1, W V^-1) for a Marquardt factor `damping`."""
    U = neq.U + damping * np.diag(np.diag(neq.U))
    V = neq.V.copy()
    if damping > 0.0:
        idx = np.arange(6)
        V[:, idx, idx] *= 1.0 + damping
    v_inv = np.linalg.inv(V)
    wv = neq.W @ v_inv
    S = U - np.einsum("ngk,nhk->gh", wv, neq.W)
    rhs = -neq.bg + np.einsum("ngk,nk->g", wv, neq.bl)
    return np.asarray(S), np.asarray(rhs), np.asarray(v_inv), np.asarray(wv)


def solve_step(neq: NormalEquations, damping: float) -> tuple[FloatArray, FloatArray]:
    """Damped Gauss-Newton step (global (ng,), local (n, 6)).

    Raises:
        SolverError: If the reduced system is singular.
    """
    S, rhs, v_inv, _ = reduced_system(neq, damping)
    dg = solve_spd(S, rhs)
    dl = -np.einsum("nkl,nl->nk", v_inv, neq.bl + np.einsum("ngk,g->nk", neq.W, dg))
    return dg, dl * neq.free


def covariance_blocks(neq: NormalEquations) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Inverse-information blocks: (S^-1 (ng, ng), Cov(dl_i) (n, 6, 6), Cov(g, dl_i) (n, ng, 6)).

    Raises:
        SolverError: If the reduced system is singular.
    """
    S, _, v_inv, wv = reduced_system(neq, 0.0)
    s_inv = solve_spd(S, np.eye(S.shape[0]))
    s_inv = 0.5 * (s_inv + s_inv.T)
    cross = -np.einsum("gh,nhk->ngk", s_inv, wv)
    local = v_inv + np.einsum("ngk,gh,nhl->nkl", wv, s_inv, wv)
    local = local * np.outer(neq.free, neq.free)
    cross = cross * neq.free
    return s_inv, local, cross


@dataclass(frozen=True, slots=True, kw_only=True)
class LMInfo:
    """Outcome of one Levenberg-Marquardt run."""

    iterations: int
    cost: float
    success: bool
    message: str


def levenberg_marquardt(
    data: ModelData,
    state: ModelState,
    weights: Weights,
    *,
    max_iterations: int = 100,
    cost_rtol: float = COST_RTOL,
) -> tuple[ModelState, LMInfo]:
    """Minimise the bundle objective from `state` (damping keeps every step solvable).

    Raises:
        SolverError: If a damped reduced system is still not positive definite.
    """
    # Exact correction components are zero, whatever the starting state says.
    state = state.with_delta(state.delta * weights.robot_free)
    lin = linearize(data, state)
    f = cost(data, state, lin, weights)
    lam = INITIAL_DAMPING
    nu = 2.0
    message = f"reached the iteration limit ({max_iterations})"
    success = False
    it = 0
    # Step sizes: poses and kinematic corrections in rad / m, intrinsics relative.
    step_scale = np.ones(state.n_global)
    if state.intrinsics is not None:
        step_scale[state.intrinsics_slice] = np.maximum(np.abs(state.intrinsics), 1.0)
    for it in range(1, max_iterations + 1):
        neq = normal_equations(data, state, lin, weights)
        dg, dl = solve_step(neq, lam)
        step = max(
            float(np.max(np.abs(dg) / step_scale)),
            float(np.max(np.abs(dl))) if dl.size else 0.0,
        )
        if step < STEP_TOL:
            message = "converged (step below tolerance)"
            success = True
            break
        grad_dot = float(neq.bg @ dg + np.sum(neq.bl * dl))
        diag_term = float(
            np.sum(np.diag(neq.U) * dg**2) + np.sum(np.diagonal(neq.V, axis1=1, axis2=2) * dl**2)
        )
        predicted = -grad_dot + lam * diag_term
        if 0.0 <= predicted <= cost_rtol * f and lam < 1.0:
            message = "converged (predicted decrease below tolerance)"
            success = True
            break
        new_state = state.retract(dg, dl)
        new_lin = linearize(data, new_state)
        f_new = cost(data, new_state, new_lin, weights)
        actual = f - f_new
        if predicted > 0 and actual > 0:
            rho = actual / predicted
            state, lin = new_state, new_lin
            f_old = f
            f = f_new
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            if actual <= cost_rtol * f_old:
                message = "converged (cost change below tolerance)"
                success = True
                break
        else:
            if actual >= 0 and abs(actual) <= cost_rtol * max(f, 1e-300):
                message = "converged (no further decrease)"
                success = True
                break
            lam *= nu
            nu *= 2.0
            if lam > 1e16:
                message = "converged (damping limit: no decrease possible)"
                success = True
                break
        logger.debug("lm %d: cost %.6g lambda %.2e", it, f, lam)
    return state, LMInfo(iterations=it, cost=f, success=success, message=message)


__all__ = [
    "COST_RTOL",
    "LOOSE_COST_RTOL",
    "LMInfo",
    "NormalEquations",
    "Weights",
    "cost",
    "covariance_blocks",
    "frame_global_blocks",
    "frame_reduced_blocks",
    "global_prior",
    "huber_cost",
    "huber_weights",
    "levenberg_marquardt",
    "normal_equations",
    "reduced_system",
    "solve_spd",
    "solve_step",
]
