"""Robot errors that nearby poses share: a Gaussian-process prior on the per-frame corrections.

Without joints (or an arm model) the bundle models each frame's robot correction as an
independent draw. An arm's kinematic error is not: it is a smooth field over the flange poses,
and the part of it that looks exactly like a mount offset leaves no residual at all. An error bar
widened from residuals or held-out folds therefore stays too small. This module ties the unseen
long-range part to the short-range variation the data do show, through a stationary prior.

Model (linearised at the bundle's optimum): the whitened observations satisfy

    z = J_g dg + J_l e + eps,    eps ~ N(0, I),    e ~ N(0, K),

with `e` the stacked corrections (rotation, translation per frame) and

    K_ij = k(x_i, x_j) sum_parts s_part^2 M_i,part M_j,part^T + [i = j] diag(n^2),
    k = (1 + d^2)^(-1/2),    d^2 = |p_i - p_j|^2 / l_p^2 + angle(R_i, R_j)^2 / l_R^2.

`k` is a rational-quadratic kernel with alpha = 1/2 over the flange position `p` and orientation
`R`: heavy-tailed, so distant poses stay correlated, which is what carries the shared part. The
six correlated parts are a rotation and a translation error in each of three frames: stationary
in the flange frame (`M` the identity's columns: what a tool-side kinematic error does), as a
twist of the base frame (`M = flange_from_base`: a base-side error), and as a twist of the frame
that turns about the base z axis with the flange (`turning_frames`: an error of the links after
an arm's first joint, which turns with that joint). The turning parts' kernel is over the poses
turned back by their azimuth, so two poses one turn of the first joint apart are fully
correlated there. `n` are the independent (repeatability) levels. The ten hyperparameters come
from the data set's restricted (REML) likelihood. Where the data show no correlation, the
correlated model loses on Akaike's criterion, and its weight (`CorrelatedNoise.weight`) returns
the covariance to the independent model's.

Covariance: the bundle's estimate is linear in `z` (`dg = S^-1 T^T z`). Under the fitted prior
its covariance is the sandwich

    C = S^-1 + S^-1 B (K - K_0) B^T S^-1,    B_i = W_i V_i^-1 P_i,

`K_0` the independent prior the bundle used (precision `P_i` per frame), `W_i`, `V_i` the
normal equations' blocks. With `K = K_0` it is `S^-1` exactly. The estimate itself is not moved.

All operations use `(K^-1 + V_d)^-1 = K - K L (I + L^T K L)^-1 L^T K` with `V_d = L L^T` the
frames' data information, so `K` is never inverted (it is near-singular at long length scales).

For an arm (`fit_correlated(arm=True)`: poses that turn about general axes) the covariance
holds each part's rotation at no less than its translation over the lever, the flanges' median
distance from the base (`lever_coupled`): an arm's translation error comes from angle errors
times levers, and the pixels often resolve it in translation only.

Limit: the prior's shape is an assumption. On simulated arms with a DH error (issue 20's
scenes) it covers the truth in about 9 of 10 eye-in-hand scenes and 8 of 10 eye-to-hand ones;
the mount itself stays as far off as the independent model's (joints or a named arm bring it
to the Cramér-Rao bound).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import minimize

from handeye._types import FloatArray, IntArray
from handeye.errors import SolverError
from handeye.solvers.bundle._lm import NormalEquations, Weights

N_PARTS = 6
"""Correlated parts: rotation and translation, stationary in the flange frame, in the base frame
and in the frame that turns about the base z axis with the flange (`turning_frames`)."""

N_FRAMES = 3
"""The frames the correlated parts are stationary in: flange, base, turning."""

EXTRA_PARAMETERS = N_PARTS + 2
"""Hyperparameters the correlated model has beyond the independent one's two levels."""

MIN_FRAMES = 10
"""Fewest frames for the correlated model (fewer: the independent model is kept)."""

MAX_REML_FRAMES = 40
"""Most frames the hyperparameters are estimated from (spread over the poses); its cost grows
with the cube of this count. The covariance is over every frame."""

MIN_LEVER_M = 0.05
"""Shortest lever (m) between a rotation and a translation level (`_start`)."""

LOG_BOUND = math.log(1e3)
"""Each standard deviation stays within this factor (log) of its start."""

LENGTH_REACH = 10.0
"""A length scale stays below this multiple of the largest distance between two poses."""

SIMPLEX_STEP = 0.7
"""Initial simplex of the likelihood search: each hyperparameter x2 (log 0.7)."""

SEARCH_TOL = 0.05
"""The search stops when the hyperparameters (log) and -2 log likelihood move less than this."""

MAX_EVALUATIONS = 1000
"""Most likelihood evaluations of one search."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CorrelatedNoise:
    """The correlated robot-error model a data set's REML chose (module docstring).

    Attributes:
        flange_rad: Correlated rotation error per axis stationary in the flange frame, radians.
        flange_m: Correlated translation error per axis stationary in the flange frame, metres.
        base_rad: The same stationary as a twist of the base frame, radians.
        base_m: Its translation, metres.
        turning_rad: The same stationary in the frame that turns about the base z axis with
            the flange (`turning_frames`), radians.
        turning_m: Its translation, metres.
        independent_rad: Independent rotation error per axis, radians.
        independent_m: Independent translation error per axis, metres.
        length_m: Length scale over flange positions, metres.
        length_rad: Length scale over flange orientations, radians.
        reml_gain: -2 log restricted likelihood of the independent model minus this one's
            (>= 0; the evidence for correlation).
        frames_fitted: How many frames the hyperparameters were estimated from.
    """

    flange_rad: float
    flange_m: float
    base_rad: float
    base_m: float
    turning_rad: float
    turning_m: float
    independent_rad: float
    independent_m: float
    length_m: float
    length_rad: float
    reml_gain: float
    frames_fitted: int

    @property
    def weight(self) -> float:
        """Akaike weight of this model against the independent one (`EXTRA_PARAMETERS` more)."""
        aic_gain = self.reml_gain - 2.0 * EXTRA_PARAMETERS
        return float(1.0 / (1.0 + math.exp(min(-0.5 * aic_gain, 700.0))))

    def describe(self) -> str:
        """One line in mm and degrees."""
        return (
            f"{1e3 * self.flange_m:.3f} mm / {math.degrees(self.flange_rad):.4f} deg in the "
            f"flange frame, {1e3 * self.base_m:.3f} mm / {math.degrees(self.base_rad):.4f} deg "
            f"in the base frame, {1e3 * self.turning_m:.3f} mm / "
            f"{math.degrees(self.turning_rad):.4f} deg turning with the arm, over "
            f"{1e3 * self.length_m:.0f} mm / "
            f"{math.degrees(self.length_rad):.0f} deg; independent "
            f"{1e3 * self.independent_m:.3f} mm / {math.degrees(self.independent_rad):.4f} deg"
        )


def _correlation(
    dist: tuple[FloatArray, FloatArray], length_m: float, length_rad: float
) -> FloatArray:
    """The kernel `(1 + d^2)^(-1/2)` at pose distances `dist` (m, rad), (n, n)."""
    return _correlation_sq((dist[0] ** 2, dist[1] ** 2), length_m, length_rad)


def _correlation_sq(
    dist2: tuple[FloatArray, FloatArray], length_m: float, length_rad: float
) -> FloatArray:
    """`_correlation` from squared distances (the likelihood search keeps them squared)."""
    return np.asarray(1.0 / np.sqrt(1.0 + dist2[0] / length_m**2 + dist2[1] / length_rad**2))


def flange_from_base(meas_R: FloatArray, meas_t: FloatArray) -> FloatArray:
    """Per frame, the map of a base-frame twist to the frame's correction, (n, 6, 6).

    The correction `(w, v)` moves the flange to `R exp(w)`, `t + R v`; the same motion as a
    left twist `(omega, u)` of the whole pose (about the base origin) is `omega = R w`,
    `u = R v + t x (R w)`. This is its inverse.
    """
    n = meas_R.shape[0]
    rt = np.transpose(meas_R, (0, 2, 1))
    hat = np.zeros((n, 3, 3))
    hat[:, 0, 1], hat[:, 0, 2], hat[:, 1, 2] = -meas_t[:, 2], meas_t[:, 1], -meas_t[:, 0]
    hat = hat - np.transpose(hat, (0, 2, 1))
    out = np.zeros((n, 6, 6))
    out[:, :3, :3] = rt
    out[:, 3:, 3:] = rt
    out[:, 3:, :3] = -rt @ hat
    return out


@dataclass(frozen=True, slots=True)
class FrameTerms:
    """Each frame's linearised terms at the bundle's optimum (estimated components only).

    Attributes:
        U: Own part of the global block, without the global prior, (n, ng, ng).
        bg: Own part of the global gradient, (n, ng).
        ss: Whitened sum of squares of its observations, (n,).
        W: Global-local coupling, (n, ng, f).
        V: Local block with the independent prior, (n, f, f).
        bl: Local gradient, (n, f).
        delta: Its correction, (n, f).
        prior: The independent prior's information per component, (f,).
        free: Which of the six correction components are estimated, (6,).
        global_info: The global prior's information, (ng, ng).
        global_grad: Its gradient, (ng,).
    """

    U: FloatArray
    bg: FloatArray
    ss: FloatArray
    W: FloatArray
    V: FloatArray
    bl: FloatArray
    delta: FloatArray
    prior: FloatArray
    free: FloatArray
    global_info: FloatArray
    global_grad: FloatArray


def frame_terms(
    neq: NormalEquations,
    weights: Weights,
    delta: FloatArray,
    own: tuple[FloatArray, FloatArray, FloatArray],
) -> FrameTerms:
    """Collect `FrameTerms` from the normal equations and `frame_global_blocks` (`own`)."""
    free = np.asarray(neq.free, dtype=bool)
    return FrameTerms(
        U=own[0],
        bg=own[1],
        ss=own[2],
        W=neq.W[:, :, free],
        V=neq.V[:, free][:, :, free],
        bl=neq.bl[:, free],
        delta=np.asarray(delta)[:, free],
        prior=weights.prior_info[free],
        free=free,
        global_info=neq.prior_info,
        global_grad=neq.prior_grad,
    )


@dataclass(frozen=True, slots=True)
class _System:
    """The likelihood's pieces for a set of frames (module docstring)."""

    roots: FloatArray  # per frame a square root of its data information V_d, (n, f, f)
    W: FloatArray  # stacked couplings W_i^T, (nf, ng)
    a: FloatArray  # J_l^T z, (nf,)
    gz: FloatArray  # J_g^T z, (ng,)
    zz: float  # z^T z
    U: FloatArray  # global block of these frames with the global prior, (ng, ng)
    k0: FloatArray  # the independent prior variances, (nf,)


def _system(t: FrameTerms, frames: IntArray) -> _System:
    n, f = frames.size, t.prior.size
    V, W, bl, d = t.V[frames], t.W[frames], t.bl[frames], t.delta[frames]
    vd = V - np.eye(f)[None] * t.prior[None, :, None]
    lam, vec = np.linalg.eigh(0.5 * (vd + np.transpose(vd, (0, 2, 1))))
    roots = vec * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]
    bl_raw = bl - d * t.prior
    zz = np.einsum("ni,nij,nj->", d, vd, d) - 2.0 * np.sum(d * bl_raw) + t.ss[frames].sum()
    bg = t.bg[frames].sum(axis=0) + t.global_grad
    return _System(
        roots=roots,
        W=np.transpose(W, (0, 2, 1)).reshape(n * f, -1),
        a=(np.einsum("nij,nj->ni", V, d) - bl).reshape(-1),
        gz=np.einsum("ngk,nk->g", W, d) - bg,
        zz=float(zz),
        U=t.U[frames].sum(axis=0) + t.global_info,
        k0=np.tile(1.0 / t.prior, n),
    )


def _times_roots(x: FloatArray, roots: FloatArray) -> FloatArray:
    """`X L` for the block-diagonal `L` of `roots` (n, f, f); `x` (m, n f)."""
    n, f, _ = roots.shape
    blocks = np.matmul(x.reshape(-1, n, f).transpose(1, 0, 2), roots)
    return np.asarray(blocks.transpose(1, 0, 2).reshape(x.shape[0], n * f))


def _reml(K: FloatArray, sys: _System) -> float:
    """-2 log restricted likelihood (up to a constant) under the prior covariance `K`."""
    kl = _times_roots(K, sys.roots)
    m = np.eye(K.shape[0]) + _times_roots(kl.T, sys.roots)
    cm = cho_factor(m)
    x = np.column_stack([sys.W, sys.a])
    g = K @ x - kl @ cho_solve(cm, kl.T @ x)
    fixed = sys.U - sys.W.T @ g[:, :-1]
    grad = sys.gz - sys.W.T @ g[:, -1]
    cf = cho_factor(0.5 * (fixed + fixed.T))
    quad = sys.zz - float(sys.a @ g[:, -1]) - float(grad @ cho_solve(cf, grad))
    logdet = 2.0 * (np.log(np.diag(cm[0])).sum() + np.log(np.diag(cf[0])).sum())
    return float(logdet + quad)


def _scales(free: FloatArray, rot: float, trans: float) -> FloatArray:
    return np.asarray(np.where(np.arange(6) < 3, rot, trans)[free], dtype=np.float64)


def _columns(maps: FloatArray, free: FloatArray) -> list[FloatArray]:
    """Per part (rotation, translation), the maps' columns on the free components, (n, f, 3)."""
    return [maps[:, free][:, :, part] for part in (slice(0, 3), slice(3, 6))]


@dataclass(frozen=True, slots=True)
class PoseGeometry:
    """What the prior needs of a set of flange poses.

    Attributes:
        maps: Per frame kind (flange, base, turning) and pose, the map of a twist stationary in
            that frame to the pose's correction, (N_FRAMES, n, 6, 6).
        dist: The poses' distances (metres, radians; `_pose_distances`).
        turned: The same distances after each pose is turned back about the base z axis by its
            azimuth: two poses that differ by a turn about that axis are at distance 0.
    """

    maps: FloatArray
    dist: tuple[FloatArray, FloatArray]
    turned: tuple[FloatArray, FloatArray]

    def subset(self, frames: IntArray) -> PoseGeometry:
        """The geometry of `frames` only."""
        pair = np.ix_(frames, frames)
        return PoseGeometry(
            maps=self.maps[:, frames],
            dist=(self.dist[0][pair], self.dist[1][pair]),
            turned=(self.turned[0][pair], self.turned[1][pair]),
        )

    def correlations(self, length_m: float, length_rad: float) -> tuple[FloatArray, FloatArray]:
        """The kernel over `dist` (flange and base parts) and over `turned` (turning parts)."""
        return (
            _correlation(self.dist, length_m, length_rad),
            _correlation(self.turned, length_m, length_rad),
        )

    def parts(self, free: FloatArray) -> list[FloatArray]:
        """The correlated parts' columns on the free components, each (n, f, 3).

        In order: flange rotation, flange translation, base rotation, base translation,
        turning rotation, turning translation.
        """
        return [c for maps in self.maps for c in _columns(maps, free)]


def turning_frames(meas_t: FloatArray) -> FloatArray:
    """Per pose the rotation about the base z axis by the flange's azimuth, (n, 3, 3).

    An arm's first joint turns about its base's z axis (the DH convention and every common
    arm), so an error of the links after it is stationary in this frame, not in the base's.
    """
    phi = np.arctan2(meas_t[:, 1], meas_t[:, 0])
    c, s = np.cos(phi), np.sin(phi)
    out = np.zeros((meas_t.shape[0], 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 2, 2] = 1.0
    return out


def pose_geometry(meas_R: FloatArray, meas_t: FloatArray) -> PoseGeometry:
    """`PoseGeometry` of the measured flange poses."""
    n = meas_R.shape[0]
    base = flange_from_base(meas_R, meas_t)
    turn = turning_frames(meas_t)
    spin = np.zeros((n, 6, 6))
    spin[:, :3, :3] = turn
    spin[:, 3:, 3:] = turn
    back = np.transpose(turn, (0, 2, 1))
    flange = np.broadcast_to(np.eye(6), (n, 6, 6))
    return PoseGeometry(
        maps=np.stack([flange, base, base @ spin]),
        dist=_pose_distances(meas_R, meas_t),
        turned=_pose_distances(back @ meas_R, np.einsum("nij,nj->ni", back, meas_t)),
    )


class _Prior:
    """The prior covariance `K` of a set of frames for hyperparameters `p`.

    `p`: per part (`PoseGeometry.parts`) the signal's standard deviation, then the independent
    rotation and translation ones, then the length scales (m, rad).
    """

    def __init__(self, geometry: PoseGeometry, free: FloatArray) -> None:
        n = geometry.dist[0].shape[0]
        self.dist2 = tuple((d[0] ** 2, d[1] ** 2) for d in (geometry.dist, geometry.turned))
        self.free, self.n, self.f = free, n, int(free.sum())
        self.gram = np.array(
            [np.einsum("iak,jbk->iajb", c, c) for c in geometry.parts(free)]
        )  # (parts, n, f, n, f)
        self.diag = np.arange(n * self.f)

    def __call__(self, p: FloatArray) -> FloatArray:
        sd2 = np.asarray(p[:N_PARTS]) ** 2
        blocks = np.zeros((self.n, self.f, self.n, self.f))
        for parts, dist2 in ((slice(0, 4), self.dist2[0]), (slice(4, 6), self.dist2[1])):
            corr = _correlation_sq(dist2, p[-2], p[-1])
            blocks += np.tensordot(sd2[parts], self.gram[parts], axes=1) * corr[:, None, :, None]
        k = blocks.reshape(self.n * self.f, self.n * self.f)
        k[self.diag, self.diag] += np.tile(
            _scales(self.free, p[N_PARTS], p[N_PARTS + 1]) ** 2, self.n
        )
        return np.asarray(k)


def _pose_distances(meas_R: FloatArray, meas_t: FloatArray) -> tuple[FloatArray, FloatArray]:
    dp = np.linalg.norm(meas_t[:, None] - meas_t[None], axis=2)
    rel = np.einsum("iab,jac->ijbc", meas_R, meas_R)
    ang = np.arccos(np.clip((np.einsum("ijbb->ij", rel) - 1.0) / 2.0, -1.0, 1.0))
    return dp, ang


def _start(
    sigma: FloatArray, dist: tuple[FloatArray, FloatArray], lever: float
) -> tuple[FloatArray, list[tuple[float, float]]]:
    """Start (log) and bounds of the hyperparameters.

    The standard deviations start at the independent model's levels and stay within
    `LOG_BOUND` of them; an axis the model held exact starts at the other's level over (or
    times) `lever`, the flanges' median distance from the base. Each length scale starts at the median distance between the frames'
    poses and stays between half the smallest nearest-neighbour distance and `LENGTH_REACH`
    times the largest distance.
    """
    n = dist[0].shape[0]
    rot0, trans0 = float(sigma[:3].max()), float(sigma[3:].max())
    if rot0 <= 0.0:
        rot0 = trans0 / lever
    if trans0 <= 0.0:
        trans0 = rot0 * lever
    iu = np.triu_indices(n, 1)
    lengths = []
    for d, fallback in zip(dist, (0.1, 0.3), strict=True):
        off = d + np.diag(np.full(n, np.inf))
        low = 0.5 * float(np.min(off, axis=1).min())
        high = LENGTH_REACH * float(d[iu].max())
        mid = float(np.median(d[iu]))
        if not 0.0 < low < mid < high:
            low, mid, high = fallback / 10.0, fallback, fallback * 10.0
        lengths.append((low, mid, high))
    start = np.log([rot0, trans0] * (N_FRAMES + 1) + [lengths[0][1], lengths[1][1]])
    bounds = [(float(x) - LOG_BOUND, float(x) + LOG_BOUND) for x in start[:-2]]
    bounds += [(math.log(low), math.log(high)) for low, _, high in lengths]
    return start, bounds


def spread_frames(
    dist: tuple[FloatArray, FloatArray], scales: tuple[float, float], k: int
) -> IntArray:
    """`k` frames spread over the poses (farthest-point order from frame 0), sorted."""
    d = np.sqrt((dist[0] / scales[0]) ** 2 + (dist[1] / scales[1]) ** 2)
    n = d.shape[0]
    if n <= k:
        return np.arange(n)
    chosen = [0]
    nearest = d[0].copy()
    while len(chosen) < k:
        nxt = int(np.argmax(nearest))
        chosen.append(nxt)
        nearest = np.minimum(nearest, d[nxt])
    return np.sort(np.asarray(chosen, dtype=np.int64))


def _search(
    objective: Callable[[FloatArray], float], start: FloatArray, bounds: list[tuple[float, float]]
) -> tuple[float, FloatArray]:
    simplex = start[None, :] + np.vstack([np.zeros(start.size), SIMPLEX_STEP * np.eye(start.size)])
    best = minimize(
        objective,
        start,
        method="Nelder-Mead",
        bounds=bounds,
        options={
            "initial_simplex": simplex,
            "xatol": SEARCH_TOL,
            "fatol": SEARCH_TOL,
            "maxfev": MAX_EVALUATIONS,
        },
    )
    return float(best.fun), np.asarray(best.x)


def _sandwich(
    t: FrameTerms,
    s_inv: FloatArray,
    p: FloatArray,
    corr: tuple[FloatArray, FloatArray],
    geometry: PoseGeometry,
) -> FloatArray:
    """`S^-1 + S^-1 B (K - K_0) B^T S^-1` over every frame, without forming `K`.

    `corr`: `PoseGeometry.correlations` at the length scales of `p`.
    """
    b = np.einsum("ngk,nkl->ngl", t.W, np.linalg.inv(t.V)) * t.prior[None, None, :]
    extra = np.zeros((s_inv.shape[0],) * 2)
    for part, (sd, cols) in enumerate(zip(p[:N_PARTS], geometry.parts(t.free), strict=True)):
        c = corr[0] if part < 4 else corr[1]
        proj = np.einsum("ngk,nkc->cng", b, cols)
        extra += sd**2 * sum(pc.T @ (c @ pc) for pc in proj)
    nugget = _scales(t.free, p[N_PARTS], p[N_PARTS + 1]) ** 2 - 1.0 / t.prior
    extra += np.einsum("ngk,k,nhk->gh", b, nugget, b)
    cov = s_inv + s_inv @ extra @ s_inv
    return np.asarray(0.5 * (cov + cov.T))


def lever_coupled(p: FloatArray, lever: float) -> FloatArray:
    """The hyperparameters with each part's rotation at least its translation over `lever`.

    An arm's translation error at the flange comes mostly from its joints' angle errors times
    their levers, and an angle error turns the flange as much as it turns the lever. A field the
    data show in translation only (its rotation below the pixels' resolution) still turns the
    mount by about translation / lever: the covariance holds that much rotation, the
    likelihood's levels are kept as fitted (`CorrelatedNoise`).
    """
    q = np.array(p, dtype=np.float64)
    for k in range(0, N_PARTS, 2):
        q[k] = max(q[k], q[k + 1] / lever)
    return q


def fit_correlated(
    terms: FrameTerms,
    robot_sigma: FloatArray,
    meas_R: FloatArray,
    meas_t: FloatArray,
    s_inv: FloatArray,
    *,
    arm: bool = True,
) -> tuple[CorrelatedNoise, FloatArray]:
    """REML fit of the correlated model and the sandwich covariance of the global parameters.

    The hyperparameters come from at most `MAX_REML_FRAMES` frames spread over the poses
    (`spread_frames`); the covariance is over every frame. With `arm` (a robot that turns
    about general axes) each part's rotation in the covariance is at least its translation over
    the lever (`lever_coupled`).

    Args:
        terms: The bundle's per-frame terms at its optimum (`frame_terms`).
        robot_sigma: Its independent robot noise levels (rad x3, m x3; 0: held exact).
        meas_R: Measured flange rotations, (n, 3, 3).
        meas_t: Measured flange translations, metres, (n, 3).
        s_inv: Inverse of its reduced information matrix, (ng, ng).
        arm: Whether the robot's translation errors come with rotation errors (an arm; not a
            gantry or a one-axis robot).

    Returns:
        (the model, the (ng, ng) covariance of the global parameters: the two models'
        covariances averaged with the model's Akaike weight, `CorrelatedNoise.weight`).

    Raises:
        SolverError: If no correction is estimated, there are fewer than `MIN_FRAMES` frames,
            or the likelihood cannot be evaluated.
    """
    n = terms.V.shape[0]
    if not terms.free.any() or n < MIN_FRAMES:
        msg = "correlated robot errors: not fitted (no estimated correction, or too few frames)"
        raise SolverError(msg)
    geometry = pose_geometry(meas_R, meas_t)
    dist = geometry.dist
    lever = max(float(np.median(np.linalg.norm(meas_t, axis=1))), MIN_LEVER_M)
    start, bounds = _start(np.asarray(robot_sigma, dtype=np.float64), dist, lever)
    sub = spread_frames(dist, (math.exp(start[-2]), math.exp(start[-1])), MAX_REML_FRAMES)
    sys = _system(terms, sub)
    try:
        independent = _reml(np.diag(sys.k0), sys)
    except np.linalg.LinAlgError:
        msg = "correlated robot errors: the likelihood of the independent model is singular"
        raise SolverError(msg) from None
    prior = _Prior(geometry.subset(sub), terms.free)

    def objective(x: FloatArray) -> float:
        try:
            return _reml(prior(np.exp(x)), sys)
        except np.linalg.LinAlgError:
            return math.inf

    fun, x = _search(objective, start, bounds)
    p = np.exp(x)
    model = CorrelatedNoise(
        flange_rad=float(p[0]),
        flange_m=float(p[1]),
        base_rad=float(p[2]),
        base_m=float(p[3]),
        turning_rad=float(p[4]),
        turning_m=float(p[5]),
        independent_rad=float(p[6]),
        independent_m=float(p[7]),
        length_m=float(p[8]),
        length_rad=float(p[9]),
        reml_gain=max(0.0, independent - fun),
        frames_fitted=int(sub.size),
    )
    corr = geometry.correlations(p[-2], p[-1])
    weight = model.weight
    q = lever_coupled(p, lever) if arm else p
    cov = weight * _sandwich(terms, s_inv, q, corr, geometry) + (1.0 - weight) * s_inv
    return model, cov


__all__ = [
    "MAX_REML_FRAMES",
    "MIN_FRAMES",
    "CorrelatedNoise",
    "FrameTerms",
    "fit_correlated",
    "flange_from_base",
    "frame_terms",
    "lever_coupled",
    "spread_frames",
]
