"""Outlier frames of the bundle adjustment: tests, evidence and the rejection rule.

Test for frame i (robot pose vs. the rest), at the current fit (X, Y, noise levels):

1. Free correction: the robot correction `d_i^free` that frame i's own observations ask for
   with X and Y fixed and no prior (a per-frame 6-DoF Gauss-Newton on the corners, Huber
   weighted, started from the PnP-implied correction; exact for pose-only observations).
2. Its covariance under "frame i is fine": the prior `Sigma_d` plus the observation noise
   `V_obs^-1` minus what the fit of (X, Y) absorbs because frame i is part of it,
   `V_obs^-1 W_i^T S^-1 W_i V_obs^-1` (`V_obs`, `W_i`: frame i's observation blocks of the
   normal equations, `S^-1`: covariance of the global parameters) - an internally studentised
   residual, as in Baarda's w-test.
3. `m_i^2 = d^T Sigma^-1 d` is chi-square with 6 degrees of freedom; its p-value (Bonferroni
   over the frames) and `m_i^2` relative to the median over frames decide. The median guard
   keeps a mis-scaled noise model (heavy-tailed real robots) from rejecting frames wholesale.

A second test flags frames whose own PnP fit is much worse than the others' (bad detections):
free-fit pixel sigma above `PIXEL_OUTLIER_FACTOR` times the pixel noise with a chi-square
p-value below the same threshold.

Rejection is one frame at a time, worst first, refitting in between, keeping at least
`MIN_FRAMES` frames (`handeye.solvers.chain`) and never rejecting more than
`MAX_REJECT_FRACTION` of them; frames still failing at that cap stay in and are reported as
suspect with a warning.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handeye._types import FloatArray, IntArray
from handeye.geometry import Pose
from handeye.solvers.bundle._lm import (
    NormalEquations,
    Weights,
    covariance_blocks,
    huber_weights,
    normal_equations,
)
from handeye.solvers.bundle._model import (
    ModelData,
    ModelState,
    corrections_from_poses,
    linearize,
)
from handeye.solvers.bundle._noise import (
    CHI2_3_MEDIAN,
    NoiseFit,
    huber_consistency,
    linearize_fit,
    run_fit,
)
from handeye.solvers.bundle._types import FrameReason
from handeye.solvers.chain import MIN_FRAMES

BoolArray = NDArray[np.bool_]

OUTLIER_ALPHA = 1e-4
"""Family-wise false-rejection probability of the frame tests (Bonferroni over frames)."""

MEDIAN_FACTOR = 6.0
"""A frame must also exceed this multiple of the median statistic over frames."""

PIXEL_OUTLIER_FACTOR = 3.0
"""A frame's own pixel sigma must exceed this multiple of the pixel noise to count as bad."""

MAX_REJECT_FRACTION = 1.0 / 3.0
"""Largest fraction of frames rejected automatically."""

MIN_CORNERS_TESTED = 4
"""Frames with fewer corners are not tested (their free correction is not determined)."""

FREE_FIT_ITERATIONS = 3
"""Gauss-Newton iterations of the per-frame free fits."""

FREE_FIT_STEP_TOL = 1e-7
"""The free fits stop when no correction component moves by more than this (rad, m)."""

LOOSE_PRIOR_SIGMA = 1e6
"""Prior sigma used to switch every correction component on when assembling frame blocks."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class FrameTests:
    """Per-frame evidence at one fit (arrays over the data's frames).

    Attributes:
        correction: Free robot correction `d_i^free` (rotation rad, translation m), (n, 6).
        mahalanobis_sq: `m_i^2`, (n,).
        log_p_robot: Natural log of the robot test's p-value, (n,).
        log_p_pixels: Natural log of the pixel test's p-value (0 for pose frames), (n,).
        free_rmse_px: Pixel RMS per coordinate of the free fit (PnP floor), NaN for pose frames.
        fit_rmse_px: Pixel RMS per coordinate of the current fit, NaN for pose frames.
        tested: Frames the tests apply to, (n,) bool.
        obs_covariance: Covariance of `d_i^free` from the frame's own observation noise,
            `V_obs^-1`, (n, 6, 6).
        leverage: The part of it the fit of (X, Y) absorbs because the frame is in the fit,
            `V_obs^-1 W_i^T S^-1 W_i V_obs^-1`, (n, 6, 6).
    """

    correction: FloatArray
    mahalanobis_sq: FloatArray
    log_p_robot: FloatArray
    log_p_pixels: FloatArray
    free_rmse_px: FloatArray
    fit_rmse_px: FloatArray
    tested: BoolArray
    obs_covariance: FloatArray
    leverage: FloatArray


def chi2_logsf_even(x: FloatArray, dof: int | IntArray) -> FloatArray:
    """Chi-square tail `log P(chi2_dof > x)`, even `dof`: `-x/2 + log sum_{j<dof/2} (x/2)^j/j!`.

    The closed form of the even-dof chi-square tail, summed in log space, so it stays finite
    far into the tail (where `scipy.stats.chi2.logsf` underflows to -inf and severe outliers
    would tie); a test checks it against scipy where scipy is finite. Not `scipy.special`:
    importing it costs every command 0.2 s, and the tests here only need even dof (6 for a
    robot correction, 2 x corners - 6 for a frame's pixels).

    Raises:
        ValueError: If a dof is odd or below 2.
    """
    x = np.asarray(x, dtype=np.float64)
    dofs = np.asarray(dof, dtype=np.int64)
    if np.any(dofs % 2) or np.any(dofs < 2):
        msg = f"chi-square tail: expected even dof >= 2, got {np.unique(dofs).tolist()}"
        raise ValueError(msg)
    half_dof, shape = np.broadcast_to(dofs // 2, x.shape).reshape(-1), x.shape
    flat = x.reshape(-1)
    if flat.size == 0:
        return np.zeros(shape)
    beyond = np.isposinf(flat)  # an infinite statistic is in the tail for sure: log 0
    half_x = np.where(beyond, 0.0, np.maximum(flat, 0.0)) / 2.0
    j = np.arange(int(half_dof.max()))
    log_fact = np.concatenate([[0.0], np.cumsum(np.log(np.arange(1, len(j))))])
    with np.errstate(divide="ignore", invalid="ignore"):  # x = 0: log 0, and 0 * -inf unused
        log_half = np.log(half_x)
        powers = np.where(j[None, :] == 0, 0.0, j[None, :] * log_half[:, None])
    terms = powers - log_fact[None, :]
    terms = np.where(j[None, :] < half_dof[:, None], terms, -np.inf)
    top = terms.max(axis=1)
    log_sum = top + np.log(np.exp(terms - top[:, None]).sum(axis=1))
    return np.asarray(np.where(beyond, -np.inf, log_sum - half_x).reshape(shape), dtype=np.float64)


def free_corrections(
    data: ModelData,
    state: ModelState,
    weights: Weights,
    start: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-frame free robot corrections with X, Y fixed (no prior).

    Args:
        data: Observations.
        state: X, Y (its corrections are the default start).
        weights: Pixel noise and Huber threshold.
        start: Starting corrections (n, 6), e.g. implied by PnP poses.

    Returns:
        (corrections (n, 6), Huber-weighted pixel SSR per frame (n,), pixel RMS per frame (n,)).
    """
    delta = np.array(state.delta if start is None else start, dtype=np.float64)
    if data.n_poses:
        delta[data.pose_frame] = corrections_from_poses(
            data, state, data.pose_frame, data.pose_R, data.pose_t
        )
    pix = data.pixel_frames
    k = weights.huber_threshold_px
    lin = linearize(data, state.with_delta(delta))
    for _ in range(FREE_FIT_ITERATIONS):
        if lin.pix_jl is None or not data.n_corners:
            break
        w = huber_weights(np.linalg.norm(lin.pix_res, axis=1), k)
        jl_w = lin.pix_jl * w[:, None, None]
        v = data.frame_gram(jl_w, lin.pix_jl)[pix]
        b = np.add.reduceat(np.einsum("cik,ci->ck", jl_w, lin.pix_res), data.corner_starts)
        v = v + 1e-12 * np.trace(v, axis1=1, axis2=2)[:, None, None] * np.eye(6)
        step = -np.linalg.solve(v, b[..., None])[..., 0]
        delta[pix] += step
        lin = linearize(data, state.with_delta(delta))
        if float(np.max(np.abs(step))) < FREE_FIT_STEP_TOL:
            break
    norms = np.linalg.norm(lin.pix_res, axis=1)
    w = huber_weights(norms, k)
    return delta, data.frame_sums(w * norms**2), data.frame_rms_px(lin.pix_res)


def frame_tests(
    data: ModelData,
    state: ModelState,
    weights: Weights,
    neq: NormalEquations,
    s_inv: FloatArray,
    *,
    start: FloatArray | None = None,
) -> FrameTests:
    """Run the robot-pose and pixel tests on every frame (module docstring).

    Args:
        data: Observations of the frames in the fit.
        state: The current fit.
        weights: Its noise model.
        neq: Its normal equations (for the fitted model's global covariance).
        s_inv: Covariance of the global parameters, (ng, ng).
        start: Starting corrections for the free fits (PnP-implied), (n, 6).
    """
    n = data.n_frames
    delta_free, ssr, free_rms = free_corrections(data, state, weights, start)
    lin = linearize(data, state)
    fit_rms = data.frame_rms_px(lin.pix_res)
    loose = Weights(
        pixel_sigma_px=weights.pixel_sigma_px,
        huber_k=weights.huber_k,
        pose_sigma_rad=weights.pose_sigma_rad,
        pose_sigma_m=weights.pose_sigma_m,
        robot_sigma=(LOOSE_PRIOR_SIGMA,) * 6,
    )
    blocks = normal_equations(data, state, lin, loose)
    idx = np.arange(6)
    v_obs = blocks.V.copy()
    v_obs[:, idx, idx] -= 1.0 / LOOSE_PRIOR_SIGMA**2
    counts = data.corners_per_frame()
    has_pose = np.zeros(n, dtype=bool)
    has_pose[data.pose_frame] = True
    tested = (counts >= MIN_CORNERS_TESTED) | has_pose
    reg = 1e-12 * np.maximum(np.trace(v_obs, axis1=1, axis2=2), 1e-300)
    v_obs_reg = v_obs + reg[:, None, None] * np.eye(6)
    v_inv = np.linalg.inv(v_obs_reg)
    prop = v_inv @ np.transpose(blocks.W, (0, 2, 1)) @ s_inv @ blocks.W @ v_inv
    v_inv = 0.5 * (v_inv + np.transpose(v_inv, (0, 2, 1)))
    prop = 0.5 * (prop + np.transpose(prop, (0, 2, 1)))
    sigma_d = np.asarray(weights.robot_sigma, dtype=np.float64)
    m2 = np.where(tested, residual_mahalanobis_sq(delta_free, v_inv, prop, sigma_d), 0.0)
    log_p_robot = chi2_logsf_even(m2, 6)
    dof = np.maximum(2 * counts - 6, 1)
    kappa = huber_consistency(weights.huber_k)
    t_pix = ssr / (kappa * weights.pixel_sigma_px**2)
    pix_tested = counts >= MIN_CORNERS_TESTED
    log_p_pix = np.zeros(len(counts))
    log_p_pix[pix_tested] = chi2_logsf_even(t_pix[pix_tested], dof[pix_tested])
    return FrameTests(
        correction=delta_free,
        mahalanobis_sq=m2,
        log_p_robot=log_p_robot,
        log_p_pixels=log_p_pix,
        free_rmse_px=free_rms,
        fit_rmse_px=fit_rms,
        tested=tested,
        obs_covariance=v_inv,
        leverage=prop,
    )


MAX_LEVERAGE = 0.95
"""Largest share of a frame's residual variance the fit may absorb in one direction."""


def residual_mahalanobis_sq(
    residuals: FloatArray, obs_cov: FloatArray, leverage: FloatArray, sigma: FloatArray
) -> FloatArray:
    """Internally studentised squared residuals of the free corrections.

    With `C = obs_cov + diag(sigma^2)` the residual covariance of a frame that is part of the
    fit is `C - leverage` (linear model, GLS); in `C`-whitened coordinates it is
    `I - L^-1 leverage L^-T`, whose eigenvalues are clipped to `1 - MAX_LEVERAGE` so that
    directions the frame alone determines do not blow the statistic up.

    Args:
        residuals: (n, k) free corrections.
        obs_cov: (n, k, k) observation covariances.
        leverage: (n, k, k) absorbed parts.
        sigma: (k,) prior standard deviations.
    """
    c = obs_cov + np.diag(np.asarray(sigma, dtype=np.float64) ** 2)[None]
    d = np.sqrt(np.maximum(np.diagonal(c, axis1=1, axis2=2), 1e-300))
    c_s = c / (d[:, :, None] * d[:, None, :])
    lev_s = leverage / (d[:, :, None] * d[:, None, :])
    k = residuals.shape[1]
    c_s = c_s + 1e-12 * np.eye(k)
    chol = np.linalg.cholesky(c_s)
    inv_l = np.linalg.inv(chol)
    m = np.eye(k) - inv_l @ lev_s @ np.transpose(inv_l, (0, 2, 1))
    evals, evecs = np.linalg.eigh(0.5 * (m + np.transpose(m, (0, 2, 1))))
    evals = np.clip(evals, 1.0 - MAX_LEVERAGE, None)
    z = np.einsum("nij,nj->ni", inv_l, residuals / d)
    proj = np.einsum("nji,nj->ni", evecs, z)
    return np.asarray(np.sum(proj**2 / evals, axis=1))


ROBUST_SIGMA_BOUNDS = (1e-9, 1.0)
"""Search interval of the robust robot sigma (radians or metres)."""

ROBUST_BISECTIONS = 18
"""Bisection steps of the robust sigma in log space (relative precision ~1e-4)."""

"""Median of chi-square(3)."""


def robust_robot_sigma(tests: FrameTests, block: slice) -> float:
    """Robust robot sigma of one block (rotation 0:3 or translation 3:6) from free corrections.

    Solves `median_i(m_i^2(s)) = median(chi2(3))` for `s` (bisection in log s), with `m_i^2`
    the internally studentised squared block of frame i's free correction
    (`residual_mahalanobis_sq`): a 50 %-breakdown estimate that uses each frame's geometry.

    Returns:
        The sigma, 0 when even `s = 0` leaves the median below the chi-square median.
    """
    mask = tests.tested.astype(bool)
    if mask.sum() < 2:
        return 0.0
    d = tests.correction[mask][:, block]
    c = tests.obs_covariance[mask][:, block, block]
    lev = tests.leverage[mask][:, block, block]

    def excess(sigma: float) -> float:
        m2 = residual_mahalanobis_sq(d, c, lev, np.full(3, sigma))
        return float(np.median(m2)) - CHI2_3_MEDIAN

    lo, hi = math.log(ROBUST_SIGMA_BOUNDS[0]), math.log(ROBUST_SIGMA_BOUNDS[1])
    if excess(0.0) <= 0.0:
        return 0.0
    if excess(math.exp(hi)) > 0.0:
        return math.exp(hi)
    for _ in range(ROBUST_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if excess(math.exp(mid)) > 0.0:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))


def failing_frames(
    tests: FrameTests, pixel_sigma_px: float
) -> list[tuple[int, FrameReason, float]]:
    """Frames that fail a test, worst first.

    Returns:
        (frame, reason, log p-value) sorted by log p-value ascending.
    """
    n = len(tests.mahalanobis_sq)
    if n == 0:
        return []
    log_alpha = math.log(OUTLIER_ALPHA / n)
    tested = tests.tested.astype(bool)
    median_m2 = float(np.median(tests.mahalanobis_sq[tested])) if tested.any() else 0.0
    out: list[tuple[int, FrameReason, float]] = []
    for i in range(n):
        if not tested[i]:
            continue
        robot_bad = (
            tests.log_p_robot[i] < log_alpha and tests.mahalanobis_sq[i] > MEDIAN_FACTOR * median_m2
        )
        pix_bad = (
            tests.log_p_pixels[i] < log_alpha
            and np.isfinite(tests.free_rmse_px[i])
            and tests.free_rmse_px[i] > PIXEL_OUTLIER_FACTOR * pixel_sigma_px
        )
        if robot_bad and (not pix_bad or tests.log_p_robot[i] <= tests.log_p_pixels[i]):
            out.append((i, FrameReason.ROBOT_POSE, float(tests.log_p_robot[i])))
        elif pix_bad:
            out.append((i, FrameReason.PIXELS, float(tests.log_p_pixels[i])))
    out.sort(key=lambda item: item[2])
    return out


def max_rejections(n_frames: int) -> int:
    """Most frames the automatic rejection may remove from `n_frames` (keeping `MIN_FRAMES`)."""
    return max(0, min(math.floor(MAX_REJECT_FRACTION * n_frames), n_frames - MIN_FRAMES))


def fit_frame_tests(
    fit: NoiseFit, pnp_local: Mapping[int, Pose], previous: FrameTests | None = None
) -> FrameTests:
    """Frame tests at the current fit (free fits start from `previous` when it matches)."""
    weights, _, neq = linearize_fit(fit)
    s_inv, _, _ = covariance_blocks(neq)
    if previous is not None and previous.correction.shape[0] == fit.data.n_frames:
        start = previous.correction
    else:
        start = pnp_corrections(fit.data, fit.state, pnp_local)
    return frame_tests(fit.data, fit.state, weights, neq, s_inv, start=start)


ROBUST_ITERATIONS = 2
"""Alternations of fit and robust robot sigma in the screening stage."""

ROBUST_TOL = 0.1
"""The screening stage stops when the robust sigmas change by less than this fraction."""


def screen_robot_noise(
    fit: NoiseFit,
    robot_estimated: frozenset[str],
    pnp_local: Mapping[int, Pose],
    max_iterations: int,
) -> tuple[NoiseFit, FrameTests]:
    """Screening stage: alternate the median-based robot sigmas and the fit (pixels fixed).

    The first robust sigmas come from the free corrections at the current state (the warm-up
    or the previous screening fit).

    Returns:
        The screened fit and the frame tests at it.
    """
    tests = fit_frame_tests(fit, pnp_local)
    for _ in range(ROBUST_ITERATIONS):
        changes: dict[str, float] = {}
        if "robot_rot_noise_rad" in robot_estimated:
            changes["robot_rot_noise_rad"] = robust_robot_sigma(tests, slice(0, 3))
        if "robot_trans_noise_m" in robot_estimated:
            changes["robot_trans_noise_m"] = robust_robot_sigma(tests, slice(3, 6))
        if not changes:
            break
        worst = max(
            abs(v - float(getattr(fit.levels, k))) / max(float(getattr(fit.levels, k)), 1e-300)
            for k, v in changes.items()
        )
        fit = run_fit(
            dataclasses.replace(fit, levels=fit.levels.replace(**changes)), max_iterations
        )
        tests = fit_frame_tests(fit, pnp_local, tests)
        if worst < ROBUST_TOL:
            break
    return fit, tests


def pnp_corrections(data: ModelData, state: ModelState, pnp: Mapping[int, Pose]) -> FloatArray:
    """Robot corrections implied by per-frame PnP poses (zero where none)."""
    out = np.zeros((data.n_frames, 6))
    if not pnp:
        return out
    frames = np.array(sorted(pnp), dtype=np.int64)
    c_R = np.array([pnp[int(i)].rotation for i in frames])
    c_t = np.array([pnp[int(i)].translation for i in frames])
    out[frames] = corrections_from_poses(data, state, frames, c_R, c_t)
    return out


__all__ = [
    "MAX_REJECT_FRACTION",
    "OUTLIER_ALPHA",
    "FrameTests",
    "chi2_logsf_even",
    "failing_frames",
    "fit_frame_tests",
    "frame_tests",
    "free_corrections",
    "max_rejections",
    "pnp_corrections",
    "residual_mahalanobis_sq",
    "robust_robot_sigma",
    "screen_robot_noise",
]
