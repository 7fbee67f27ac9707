"""Covariance of the bundle adjustment that stays honest when the noise model is wrong.

The model-based covariance (the mount block of `S^-1`, S the reduced information matrix)
is right when every frame's robot error is an independent draw from the fitted noise model.
Real robots are systematically wrong (kinematic, DH-parameter errors): the per-frame errors
are then neither Gaussian with the fitted levels nor equally sized, and `S^-1` can be several
times too small.

Method (frame-level delete-one jackknife, linearised):
    Each frame's contribution to the reduced system is `S_i`, `b_i` (`frame_reduced_blocks`,
    the frame's robot correction eliminated). Without frame i the fit moves by the exact
    Gauss-Newton step `delta_i = -(S - S_i)^-1 (b - b_i)`; at the optimum `b = 0`, so
    `delta_i = (S - S_i)^-1 b_i` (no refit). The jackknife covariance is

        C_jk = (n - 1) / n * sum_i (delta_i - mean)(delta_i - mean)^T,

    a sandwich-type estimate that relies only on the frames being exchangeable, not on the
    noise levels. For the mount's rotation and translation blocks separately the variance
    ratio `r = tr(C_jk) / tr(C_model)` is formed; when it exceeds `JACKKNIFE_MIN_RATIO` (the
    noise model then under-predicts how much the frames disagree) the block is scaled by `r`
    (`C = D C_model D`, `D = diag(sqrt(r_rot) I3, sqrt(r_trans) I3)`, which keeps the
    correlations of the model). With i.i.d. per-frame noise `r` scatters about 1 (its
    relative spread with 20 frames is ~ 30 %), below the threshold, and the model-based
    covariance is kept.

Spatial blocks (`block_jackknife_covariance`): an arm's kinematic error is alike at nearby
poses, so frames are not exchangeable one by one: deleting one frame leaves its neighbours,
which carry the same error. Where no kinematic calibration models the arm and the correlated
model (`._correlated`, which covers this case from the data's likelihood) does not run (a robot
noise level given, or fewer than its minimum of frames), the frames are grouped into
`SPATIAL_BLOCKS` regions of the workspace (k-means on the flange positions) and the same
linearised jackknife deletes a region at a time, `delta_G = (S - S_G)^-1 b_G`; the larger of
the two ratios scales each block (any ratio above 1: with five blocks it scatters widely).

Limit: a robot error common to every pose (the configuration-independent part of a
kinematic error) is indistinguishable from the mount itself; no jackknife sees it. Neither
does it see an error that varies smoothly across the whole workspace, as a base-side kinematic
error does eye-to-hand: every region then shares it. Only a prior on how the error varies
(`._correlated`) carries that part into the error bar.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.cluster.vq import kmeans2

from handeye._types import FloatArray, IntArray
from handeye.errors import SolverError
from handeye.solvers.bundle._lm import solve_spd

JACKKNIFE_MIN_RATIO = 1.5
"""A mount block's covariance is scaled only when the jackknife variance exceeds the
model's by this factor (i.i.d. noise: the ratio scatters about 1)."""

MIN_JACKKNIFE_FRAMES = 8
"""Fewest frames for the jackknife (fewer: the model-based covariance is kept)."""

SPATIAL_BLOCKS = 5
"""Workspace regions of the spatial-block jackknife."""

MIN_FRAMES_PER_BLOCK = 3
"""The spatial blocks are used only with at least this many frames per block on average."""


def spatial_groups(positions: FloatArray, n_groups: int = SPATIAL_BLOCKS) -> IntArray:
    """Region of each frame: k-means (k-means++ start, fixed seed) on standardised positions."""
    x = np.asarray(positions, dtype=np.float64)
    scale = x.std(axis=0)
    z = (x - x.mean(axis=0)) / np.where(scale > 0.0, scale, 1.0)
    _, labels = kmeans2(z, n_groups, seed=np.random.default_rng(0), minit="++")
    return np.asarray(labels, dtype=np.int64)


def block_jackknife_covariance(si: FloatArray, bi: FloatArray, groups: IntArray) -> FloatArray:
    """Linearised delete-one-block jackknife covariance (blocks `groups`, module docstring).

    Raises:
        SolverError: If the system without a block is singular.
    """
    s_all = si.sum(axis=0)
    labels = [g for g in np.unique(groups) if np.any(groups == g)]
    steps = np.array(
        [
            solve_spd(s_all - si[groups == g].sum(axis=0), bi[groups == g].sum(axis=0))
            for g in labels
        ]
    )
    m = len(labels)
    centred = steps - steps.mean(axis=0)
    cov = (m - 1) / m * centred.T @ centred
    return np.asarray(0.5 * (cov + cov.T))


def jackknife_covariance(si: FloatArray, bi: FloatArray) -> FloatArray:
    """Linearised delete-one-frame jackknife covariance of the global parameters.

    Args:
        si: Per-frame reduced information blocks `S_i`, (n, ng, ng).
        bi: Per-frame reduced gradients `b_i` at the optimum, (n, ng).

    Returns:
        `C_jk`, (ng, ng).

    Raises:
        SolverError: If the system without a frame is singular.
    """
    n = si.shape[0]
    s_all = si.sum(axis=0)
    steps = np.array([solve_spd(s_all - si[k], bi[k]) for k in range(n)])
    centred = steps - steps.mean(axis=0)
    cov = (n - 1) / n * centred.T @ centred
    return np.asarray(0.5 * (cov + cov.T))


def inflation_factors(
    model_cov: FloatArray, jackknife_cov: FloatArray, min_ratio: float = JACKKNIFE_MIN_RATIO
) -> tuple[float, float]:
    """Variance factors (rotation, translation) of the mount's 6x6 covariance (module docs)."""
    out: list[float] = []
    for block in (slice(0, 3), slice(3, 6)):
        model = float(np.trace(model_cov[block, block]))
        jack = float(np.trace(jackknife_cov[block, block]))
        ratio = jack / model if model > 0.0 else 1.0
        out.append(ratio if ratio > min_ratio and np.isfinite(ratio) else 1.0)
    return out[0], out[1]


def frame_jackknife(blocks: tuple[FloatArray, FloatArray] | None) -> FloatArray | None:
    """The mount block (6x6) of the frame jackknife covariance, or None where it does not run.

    None with fewer than `MIN_JACKKNIFE_FRAMES` frames, no blocks, or a singular system.
    """
    if blocks is None or blocks[0].shape[0] < MIN_JACKKNIFE_FRAMES:
        return None
    try:
        return jackknife_covariance(*blocks)[:6, :6]
    except SolverError:
        return None


def jackknife_ratios(model_cov: FloatArray, jackknife: FloatArray | None) -> tuple[float, float]:
    """Frame-jackknife over model variance (rotation, translation), before any threshold.

    `tr(C_jk) / tr(C_model)` per block of the mount (module docstring), `jackknife` from
    `frame_jackknife`; (NaN, NaN) when it did not run. A planner compares it with what the
    model predicts for the jackknife of a design.
    """
    if jackknife is None:
        return math.nan, math.nan
    out = inflation_factors(model_cov, jackknife, min_ratio=-math.inf)
    return float(out[0]), float(out[1])


def honest_covariance(
    model_cov: FloatArray,
    blocks: tuple[FloatArray, FloatArray] | None,
    positions: FloatArray | None = None,
    jackknife: FloatArray | None = None,
) -> tuple[FloatArray, tuple[float, float]]:
    """The mount covariance to report: the model's, scaled per block by the jackknife.

    Args:
        model_cov: Model-based 6x6 mount covariance (w, v).
        blocks: Per-frame reduced blocks `S_i` (n, ng, ng) and gradients `b_i` (n, ng) at the
            optimum (`frame_reduced_blocks`); None: no jackknife.
        positions: The frames' flange positions (n, 3) for the spatial-block jackknife
            (None: frames only; given when no kinematic calibration models the arm).
        jackknife: `frame_jackknife(blocks)` when the caller has it already (None: computed).

    Returns:
        (6x6 covariance, (rotation factor, translation factor) applied to the variances).
    """
    jk = jackknife if jackknife is not None else frame_jackknife(blocks)
    if blocks is None or jk is None:
        return model_cov, (1.0, 1.0)
    si, bi = blocks
    f_rot, f_trans = inflation_factors(model_cov, jk)
    n = si.shape[0]
    if positions is not None and n >= SPATIAL_BLOCKS * MIN_FRAMES_PER_BLOCK:
        try:
            block = block_jackknife_covariance(si, bi, spatial_groups(positions))[:6, :6]
        except SolverError:
            block = None
        if block is not None:
            b_rot, b_trans = inflation_factors(model_cov, block, min_ratio=1.0)
            f_rot, f_trans = max(f_rot, b_rot), max(f_trans, b_trans)
    d = np.sqrt(np.array([f_rot] * 3 + [f_trans] * 3))
    return model_cov * np.outer(d, d), (f_rot, f_trans)


__all__ = [
    "JACKKNIFE_MIN_RATIO",
    "MIN_JACKKNIFE_FRAMES",
    "SPATIAL_BLOCKS",
    "block_jackknife_covariance",
    "frame_jackknife",
    "honest_covariance",
    "inflation_factors",
    "jackknife_covariance",
    "jackknife_ratios",
    "spatial_groups",
]
