"""Model-light consistency tests of a data set's robot and target poses (the doctor's math).

`fit_chain` solves the chain `Y = G_i X C_i` (`handeye.solvers` conventions) with one extra
unknown, a scale `s` of the camera-side translations, `t_Y = R_Gi (R_X s t_Ci + t_X) + t_Gi`:
rotations by a Kabsch fit of the relative-motion rotation vectors (`log R_A = R_X log R_B`),
then translations and `s` by linear least squares (a second pass leaves out frames far off
the first). Its residuals score how well an
interpretation of the data (as given, poses inverted, rotations transposed, ...) explains them,
and `s` measures the target's size (and unit mistakes) against the robot's metres.

`rotation_angle_mismatch` is the screw-congruence test: the angle of a robot motion equals the
angle of the camera motion it causes, whatever the mount (`theta(A_ij) = theta(B_ij)`). It is
invariant to the conventions above and tests only which image belongs to which pose.

Conventions:
    Arrays of 4x4 matrices, shape (n, 4, 4), metres. Angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handeye.geometry.rotations import rotvecs_from_matrices

Mats = NDArray[np.float64]

MAX_PAIRS = 3000
"""Relative motions used for the rotation fit (all pairs up to this many, else a fixed sample)."""

OUTLIER_FACTOR = 5.0
"""Frames whose rotation (then translation) residual exceeds this many times the median are left
out of the fit's second pass and of its score."""

MIN_KEPT = 5
"""The second pass runs only if it keeps at least this many frames."""

BRANCH_PASSES = 4
"""Rounds of choosing each frame's PnP branch and fitting again (it stops when no frame moves)."""

NULL_SPACE_RTOL = 1e-9
"""Singular values of the translation design matrix below this (relative) span its null space."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ChainFit:
    """The chain fitted with a free camera-side scale.

    Attributes:
        rotation_x: R_X, shape (3, 3).
        rotation_y: R_Y, shape (3, 3).
        t_x_m: t_X, metres, shape (3,).
        t_y_m: t_Y, metres, shape (3,).
        scale: s, the factor the camera-side translations need (1: consistent).
        scale_std: Its standard deviation from the residual scatter.
        rot_res_rad: Rotation residual of each frame the fit kept, shape (n_kept,).
        trans_res_m: Translation residual of each frame the fit kept, shape (n_kept,).
        score_m: RMS translation residual plus the lever times the RMS rotation residual,
            over the frames kept.
        unit_scale_trans_rms_m: RMS translation residual of the same frames with the scale
            held at 1 (the data as given): how much of the misfit the free scale explains.
        lever_m: The length the rotation residuals were weighed with.
        n_frames: Frames fitted (those kept and those left out as far off).
        rot_spread_rad: RMS angle of the chain poses' rotations about their mean.
    """

    rotation_x: Mats
    rotation_y: Mats
    t_x_m: Mats
    t_y_m: Mats
    scale: float
    scale_std: float
    rot_res_rad: Mats
    trans_res_m: Mats
    score_m: float
    unit_scale_trans_rms_m: float = float("nan")
    lever_m: float = float("nan")
    n_frames: int = 0
    rot_spread_rad: float = 0.0

    def scale_explains(self) -> bool:
        """Whether a wrong scale is what the data show: a misfit of the translations alone.

        A scale acts on the camera-side translations only. It is the cause when freeing it
        removes most of the translation misfit (the sum of squares halved or more) and the
        rotations, which no scale touches, fit: their misfit at the lever is under half the
        translations' at scale 1, or under a quarter of what the same rotations would misfit
        paired at random (sqrt 2 times their spread about their mean: `rot_spread_rad`).
        Poses paired at random, say, misfit both, and a scale that shrinks the camera's
        translations away would only seem to help.
        """
        n = len(self.trans_res_m)
        held = self.unit_scale_trans_rms_m
        if n == 0 or not math.isfinite(held) or not math.isfinite(self.lever_m):
            return False
        free = float(np.sum(self.trans_res_m**2))
        rot_rms = math.sqrt(float(np.mean(self.rot_res_rad**2)))
        unpaired = math.sqrt(2.0) * self.rot_spread_rad
        rotations_fit = 2.0 * self.lever_m * rot_rms <= held or 4.0 * rot_rms <= unpaired
        return 2.0 * free <= n * held**2 and rotations_fit


def _pairs(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    i, j = np.triu_indices(n, k=1)
    if len(i) > MAX_PAIRS:
        pick = np.random.default_rng(0).choice(len(i), size=MAX_PAIRS, replace=False)
        pick.sort()
        i, j = i[pick], j[pick]
    return i.astype(np.int64), j.astype(np.int64)


def _project(m: Mats) -> Mats:
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    return np.asarray(u @ np.diag([1.0, 1.0, d]) @ vt)


def _scale_and_std(a: Mats, residual: Mats, scale: float) -> tuple[float, float]:
    """The scale and its standard deviation; NaN and inf when the motions do not determine it.

    Rotations about one axis leave the mount's translation along it free; when that freedom
    reaches the scale (a null vector of the design matrix with a scale component), the scale
    is not measured.
    """
    _, sv, vt = np.linalg.svd(a, full_matrices=False)
    if sv[0] <= 0.0:
        return math.nan, math.inf
    null = sv < NULL_SPACE_RTOL * sv[0]
    if np.any(np.abs(vt[null, 6]) > 1e-3):
        return math.nan, math.inf
    dof = max(len(a) - 7, 1)
    sigma2 = float(np.sum(residual**2)) / dof
    var = sigma2 * float(np.sum(vt[~null, 6] ** 2 / sv[~null] ** 2))
    return scale, math.sqrt(max(var, 0.0))


_RZ_PI = np.diag([-1.0, -1.0, 1.0])
"""A half turn about the target's z axis: how a symmetric board's other numbering rotates it."""


def _relative_rotvecs(
    rg: Mats, rc: Mats, i: NDArray[np.int64], j: NDArray[np.int64], *, symmetric: bool
) -> tuple[Mats, Mats]:
    """Rotation vectors of the robot and camera motions of frame pairs.

    For a symmetric board a frame may be numbered from the opposite corner (its target frame
    turned by a half turn about z); of the two camera motions a pair can then have, the one
    whose angle matches the robot motion's angle is taken (screw congruence).
    """
    a_mats = np.einsum("kba,kbc->kac", rg[i], rg[j])
    b_mats = np.einsum("kab,kcb->kac", rc[i], rc[j])
    if symmetric:
        other = np.einsum("kab,bc,kdc->kad", rc[i], _RZ_PI, rc[j])
        theta_a = np.arccos(np.clip((np.einsum("kaa->k", a_mats) - 1.0) / 2.0, -1.0, 1.0))
        theta_b = np.arccos(np.clip((np.einsum("kaa->k", b_mats) - 1.0) / 2.0, -1.0, 1.0))
        theta_o = np.arccos(np.clip((np.einsum("kaa->k", other) - 1.0) / 2.0, -1.0, 1.0))
        swap = np.abs(theta_o - theta_a) < np.abs(theta_b - theta_a)
        b_mats = np.where(swap[:, None, None], other, b_mats)
    return (
        rotvecs_from_matrices(a_mats),
        rotvecs_from_matrices(b_mats),
    )


def _flipped(c: Mats, rg: Mats, r_x: Mats, r_y: Mats, flip: Mats) -> Mats:
    """Each frame's camera-side pose with the board numbering that fits the rotations best."""
    chain = np.einsum("ab,kbc,cd,kde->kae", r_y.T, rg, r_x, c[:, :3, :3])
    turned = np.einsum("kab,bc->kac", chain, flip[:3, :3])
    angle = np.linalg.norm(rotvecs_from_matrices(chain), axis=1)
    angle_turned = np.linalg.norm(rotvecs_from_matrices(turned), axis=1)
    use = angle_turned < angle
    out = c.copy()
    out[use] = np.einsum("kab,bc->kac", c[use], flip)
    return out


def _closer(c: Mats, other: Mats, rg: Mats, r_x: Mats, r_y: Mats) -> Mats:
    """Each frame's camera-side pose or its other PnP branch, whichever the rotations fit."""

    def angles(m: Mats) -> Mats:
        return _rotation_residuals(rg, m[:, :3, :3], r_x, r_y)

    use = angles(other) < angles(c)
    out = c.copy()
    out[use] = other[use]
    return out


def _rotations(
    rg: Mats, c: Mats, keep: NDArray[np.bool_], flip: Mats | None, other: Mats | None = None
) -> tuple[Mats, Mats, Mats]:
    """R_X, R_Y and the camera-side poses (a symmetric board's numbering chosen).

    From the frames in `keep`: a Kabsch fit of their relative motions, then R_Y as their
    consensus. With `other` (each frame's other planar PnP branch), each frame then takes the
    branch the rotations fit, and the fit is made again, until no frame changes branch.
    """
    i, j = _pairs(len(rg))
    both = keep[i] & keep[j]
    i, j = i[both], j[both]

    def kabsch(m: Mats) -> tuple[Mats, Mats]:
        alpha, beta = _relative_rotvecs(rg, m[:, :3, :3], i, j, symmetric=flip is not None)
        r_x = _project(np.einsum("ka,kb->ab", alpha, beta))  # alpha = R_X beta
        return r_x, _project(np.einsum("kab,bc,kcd->ad", rg[keep], r_x, m[keep, :3, :3]))

    r_x, r_y = kabsch(c)
    given = c
    for _ in range(BRANCH_PASSES if other is not None else 0):
        chosen = _closer(given, other, rg, r_x, r_y)  # type: ignore[arg-type]
        if np.array_equal(chosen, c):
            break
        c = chosen
        r_x, r_y = kabsch(c)
    if flip is not None:
        c = _flipped(c, rg, r_x, r_y, flip)
        r_y = _project(np.einsum("kab,bc,kcd->ad", rg[keep], r_x, c[keep, :3, :3]))
    return r_x, r_y, c


def _spread(rotations: Mats) -> float:
    """RMS angle of rotations about their chordal mean."""
    mean = _project(np.sum(rotations, axis=0))
    deviations = np.einsum("ba,kbc->kac", mean, rotations)
    angles = np.linalg.norm(rotvecs_from_matrices(deviations), axis=1)
    return math.sqrt(float(np.mean(angles**2)))


def _rotation_residuals(rg: Mats, rc: Mats, r_x: Mats, r_y: Mats) -> Mats:
    chain_r = np.einsum("ab,kbc,cd,kde->kae", r_y.T, rg, r_x, rc)
    return np.asarray(np.linalg.norm(rotvecs_from_matrices(chain_r), axis=1), dtype=np.float64)


def _inliers(residuals: Mats, keep: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """`keep` less the frames over OUTLIER_FACTOR times the kept frames' median residual.

    Unchanged when that would leave fewer than MIN_KEPT frames.
    """
    cut = OUTLIER_FACTOR * float(np.median(residuals[keep]))
    out = keep & (residuals <= cut)
    return out if cut > 0.0 and out.sum() >= MIN_KEPT else keep


def fit_chain(
    g: Mats, c: Mats, *, lever_m: float, flip: Mats | None = None, other: Mats | None = None
) -> ChainFit:
    """Fit `Y = G_i X C_i` with a free camera-side translation scale (module docstring).

    Rotations and translations are each fitted twice, the second time without the frames far
    off the first fit (a wrong PnP branch, a frame paired with another pose): the score of an
    interpretation is the misfit of the frames it explains, so a few bad frames do not hide
    which interpretation the rest of the data follow.

    Args:
        g: Chain poses `G_i`, shape (n, 4, 4), n >= 3.
        c: Camera-side poses `C_i`, shape (n, 4, 4).
        lever_m: Length that weighs rotation residuals against translation residuals.
        flip: For a symmetric board, the 4x4 transform from its other numbering's target frame
            to the given one (a half turn about z plus the board's extent); each frame then
            takes the numbering that fits.
        other: Each frame's other planar PnP branch, shape (n, 4, 4) (its own pose where it
            has none): each frame takes the branch the rotations fit. The branch a solve chose
            through the robot poses as given is wrong where their convention is.
    """
    n = len(g)
    rg, tg = g[:, :3, :3], g[:, :3, 3]
    keep = np.ones(n, dtype=bool)
    r_x, r_y, c_used = _rotations(rg, c, keep, flip, other)
    rot_res = _rotation_residuals(rg, c_used[:, :3, :3], r_x, r_y)
    keep = _inliers(rot_res, keep)
    if not keep.all():
        r_x, r_y, c_used = _rotations(rg, c, keep, flip, other)
        rot_res = _rotation_residuals(rg, c_used[:, :3, :3], r_x, r_y)
    tc = c_used[:, :3, 3]
    a = np.zeros((3 * n, 7))
    a[:, :3] = rg.reshape(3 * n, 3)
    a[:, 3:6] = -np.tile(np.eye(3), (n, 1))
    a[:, 6] = np.einsum("kab,bc,kc->ka", rg, r_x, tc).reshape(3 * n)
    b = -tg.reshape(3 * n)
    for second in (False, True):  # the second pass without the frames far off the first fit
        rows = np.repeat(keep, 3)
        sol = np.asarray(np.linalg.lstsq(a[rows], b[rows], rcond=None)[0], dtype=np.float64)
        res = (a @ sol - b).reshape(n, 3)
        trans_res = np.linalg.norm(res, axis=1)
        if not second:
            keep = _inliers(trans_res, keep)
    kept = np.repeat(keep, 3)
    scale, scale_std = _scale_and_std(a[kept], (a @ sol - b)[kept], float(sol[6]))
    unit = b - a[:, 6]  # the scale held at 1: the six translations alone
    held = np.asarray(np.linalg.lstsq(a[kept, :6], unit[kept], rcond=None)[0], dtype=np.float64)
    held_res = np.sum(((a[:, :6] @ held - unit).reshape(n, 3)) ** 2, axis=1)
    score = math.sqrt(
        float(np.mean(trans_res[keep] ** 2)) + lever_m**2 * float(np.mean(rot_res[keep] ** 2))
    )
    return ChainFit(
        rotation_x=r_x,
        rotation_y=r_y,
        t_x_m=sol[:3],
        t_y_m=sol[3:6],
        scale=scale,
        scale_std=scale_std,
        rot_res_rad=rot_res[keep],
        trans_res_m=trans_res[keep],
        score_m=score,
        unit_scale_trans_rms_m=math.sqrt(float(np.mean(held_res[keep]))),
        lever_m=lever_m,
        n_frames=n,
        rot_spread_rad=_spread(rg),
    )


def relative_angles(rotations: Mats) -> Mats:
    """Angles of every relative rotation `R_i^T R_j`, shape (n, n), radians."""
    traces = np.einsum("iab,jab->ij", rotations, rotations)
    return np.asarray(np.arccos(np.clip((traces - 1.0) / 2.0, -1.0, 1.0)))


def rotation_angle_mismatch(
    robot_angles: Mats, camera_angles: Mats, pairing: NDArray[np.int64]
) -> Mats:
    """|theta(A_ij) - theta(B_ij)| with robot frame i paired with camera frame `pairing[i]`.

    Args:
        robot_angles: `relative_angles` of the robot rotations, shape (n, n).
        camera_angles: `relative_angles` of the camera-side rotations, shape (m, m).
        pairing: Camera frame of each robot frame, shape (k,), or -1 where unpaired.

    Returns:
        Shape (k, k); NaN where a frame is unpaired and on the diagonal.
    """
    k = len(pairing)
    ok = pairing >= 0
    out = np.full((k, k), np.nan)
    idx = np.flatnonzero(ok)
    p = pairing[idx]
    out[np.ix_(idx, idx)] = np.abs(robot_angles[np.ix_(idx, idx)] - camera_angles[np.ix_(p, p)])
    np.fill_diagonal(out, np.nan)
    return out


__all__ = ["ChainFit", "fit_chain", "relative_angles", "rotation_angle_mismatch"]
