"""Kinematic calibration of a DH arm: the parameters, their effect on the flange, what data fix.

The bundle adjustment (`handeye.solvers.bundle`) estimates corrections `delta` to the nominal
DH table from the joint positions of every frame; this module holds the arm-side mathematics.

Conventions:
    The full correction vector has `4 n` entries, ordered by kind then joint:
    `theta_offset_rad` (joint zeros), `d_m`, `a_m`, `alpha_rad`; entry `k * n + j` is kind `k`
    of joint `j` (named `"joint{j+1}.{kind}"`). The corrected model adds them to the nominal
    table. The controller reports `base_T_flange = M_i`, which is `FK_nom(q_i)` up to a
    constant tool transform `T_i = FK_nom(q_i)^-1 M_i`; the corrected pose is
    `FK(q_i; nominal + delta) T_i`.
    Parameter twists: each parameter moves the flange as a rotation about a base-frame axis
    `u` through a point `o`, or a translation along `u`; at a pose `(R, t)` its body twist
    (rotation, translation; the bundle's `(Exp(a) R, t + R b)` convention) is
    `a = R^T u, b = R^T (u x (t - o))` for a rotation and `a = 0, b = R^T u` for a translation.

What data can fix (the gauge): the first link's parameters that act before its joint turns
(standard DH: its joint zero and d; modified DH: alpha, a, joint zero and d of row 1) are one
constant transform `B` before the first joint, and the last link's that act after its joint
(standard: joint zero, d, a, alpha; modified: joint zero, d) one constant transform `E` after
it: `FK_true(q) = B FK_g(q) E`, where `FK_g` is the true model with those entries nominal. No
hand-eye data separate `B` and `E` from the mount and the target pose, so the mount the data
determine is the physical one with them folded in (`determined_split`). Parallel consecutive
axes add more exact trade-offs (UR joints 2-4: only `d2 + d3 + d4` acts); `identifiable`
finds every such dependence numerically.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from handeye._arrays import readonly
from handeye._types import FloatArray
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel, DHConvention

KINDS = ("theta_offset_rad", "d_m", "a_m", "alpha_rad")
"""The DH entries a correction can change, in the order of the correction vector."""

ROTATIONAL_KINDS = frozenset({"theta_offset_rad", "alpha_rad"})
"""Kinds in radians (the others are in metres)."""

PRIOR_STD_RAD = 0.01
"""Prior standard deviation of an angle correction (0.57 deg: weak; joint zeros of real arms
are off by hundredths of a degree to a few tenths)."""

PRIOR_STD_M = 0.005
"""Prior standard deviation of a length correction (5 mm: weak)."""

ARM_SCALE_STD = 5e-4
"""Prior standard deviation of the arm's common length scale (relative: 0.05 %, 0.2 mm over a
0.4 m link). The independent length priors (`PRIOR_STD_M`) leave the arm's overall size free
to about 1 %, but a manufactured arm's lengths are not all off by the same fraction: without
this the arm's lengths and the target's size share one open scale, and the mount's translation
is then known only to the target's print tolerance (`handeye.solvers.bundle._scale`)."""

IDENTIFIABLE_RTOL = 1e-6
"""A parameter whose flange effect, over the frames, lies within this fraction of its norm in
the span of the mount, the target pose and the parameters already taken is not identifiable."""

LEVER_M = 1.0
"""Length that weighs rotations against translations in the identifiability test."""


class KinematicSet(str, Enum):
    """Which kinematic corrections the bundle estimates."""

    NONE = "none"
    JOINT_OFFSETS = "joint-offsets"
    DH = "dh"


def parameter_names(n_joints: int) -> tuple[str, ...]:
    """Names of the full correction vector's entries (module docstring for the order)."""
    return tuple(f"joint{j + 1}.{kind}" for kind in KINDS for j in range(n_joints))


def corrected_model(model: ArmModel, delta: Any) -> ArmModel:
    """The model with a full correction vector (4 n entries) added to its DH table.

    Raises:
        InvalidInputError: If `delta` has the wrong size or is not finite.
    """
    n = model.n_joints
    d = np.asarray(delta, dtype=np.float64).reshape(-1)
    if d.shape != (4 * n,) or not np.all(np.isfinite(d)):
        msg = f"kinematic correction: expected {4 * n} finite values, got {d.size}"
        raise InvalidInputError(msg)
    return dataclasses.replace(
        model,
        theta_offset_rad=model.theta_offset_rad + d[0:n],
        d_m=model.d_m + d[n : 2 * n],
        a_m=model.a_m + d[2 * n : 3 * n],
        alpha_rad=model.alpha_rad + d[3 * n : 4 * n],
    )


def parameter_axes(model: ArmModel, joints: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Every DH parameter's effect on the flange at `joints`, and the flange pose.

    Returns:
        (axes u (4n, 3), points o (4n, 3; unused for translations), base_T_flange 4x4), in
        the base frame; `ROTATIONAL_KINDS` say which entries are rotations.
    """
    axes, points, tips = parameter_axes_batch(model, np.asarray(model.checked_joints(joints))[None])
    return axes[0], points[0], tips[0]


def parameter_axes_batch(
    model: ArmModel, joints: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """`parameter_axes` for m configurations at once, `joints` (m, n).

    Returns:
        (axes (m, 4n, 3), points (m, 4n, 3), base_T_flange (m, 4, 4)).
    """
    q = np.asarray(joints, dtype=np.float64).reshape(-1, model.n_joints)
    m, n = q.shape
    links = model.link_matrices(q)
    starts = np.empty((m, n + 1, 4, 4))
    starts[:, 0] = np.eye(4)
    for i in range(n):
        starts[:, i + 1] = starts[:, i] @ links[:, i]
    tips = starts[:, -1] @ model.flange.as_matrix()
    if model.convention is DHConvention.STANDARD:
        turn = starts[:, :n]  # theta and d act in the frame before the link
        fixed = starts[:, 1:]  # a and alpha at its end
    else:
        # Modified DH: Rx(alpha) Tx(a) act in the link's start frame, then the joint turns.
        ca, sa = np.cos(model.alpha_rad), np.sin(model.alpha_rad)
        before_joint = np.zeros((n, 4, 4))
        before_joint[:, 0, 0] = before_joint[:, 3, 3] = 1.0
        before_joint[:, 0, 3] = model.a_m
        before_joint[:, 1, 1], before_joint[:, 1, 2] = ca, -sa
        before_joint[:, 2, 1], before_joint[:, 2, 2] = sa, ca
        turn = starts[:, :n] @ before_joint
        fixed = starts[:, :n]
    axes = np.zeros((m, 4, n, 3))
    points = np.zeros((m, 4, n, 3))
    axes[:, 0] = axes[:, 1] = turn[..., :3, 2]
    points[:, 0] = turn[..., :3, 3]
    axes[:, 2] = axes[:, 3] = fixed[..., :3, 0]
    points[:, 3] = fixed[..., :3, 3]
    return axes.reshape(m, -1, 3), points.reshape(m, -1, 3), tips


_ROTATIONAL = np.array([kind in ROTATIONAL_KINDS for kind in KINDS])


def rotational_mask(n_joints: int) -> FloatArray:
    """Boolean mask (4n,) of the angle entries of the correction vector."""
    return np.repeat(_ROTATIONAL, n_joints)


def body_twists(
    axes: FloatArray,
    points: FloatArray,
    rotational: FloatArray,
    pose_R: FloatArray,
    pose_t: FloatArray,
) -> FloatArray:
    """Body twists of k parameters at poses (module docstring), batched over leading axes.

    Args:
        axes: Base-frame axes u, (..., k, 3).
        points: Points o on the rotation axes, (..., k, 3).
        rotational: Which parameters are rotations, (k,).
        pose_R: Pose rotations, (..., 3, 3).
        pose_t: Pose translations, (..., 3).

    Returns:
        (..., 6, k): rotation rows then translation rows.
    """
    rot = np.asarray(rotational, dtype=bool)
    r_t = np.swapaxes(pose_R, -1, -2)
    moment = np.cross(axes, pose_t[..., None, :] - points)
    out = np.zeros((*axes.shape[:-2], 6, axes.shape[-2]))
    out[..., :3, rot] = r_t @ np.swapaxes(axes[..., rot, :], -1, -2)
    out[..., 3:, rot] = r_t @ np.swapaxes(moment[..., rot, :], -1, -2)
    out[..., 3:, ~rot] = r_t @ np.swapaxes(axes[..., ~rot, :], -1, -2)
    return out


def prior_std(n_joints: int) -> FloatArray:
    """Prior standard deviation of every entry of the correction vector, (4n,)."""
    return np.where(rotational_mask(n_joints), PRIOR_STD_RAD, PRIOR_STD_M)


def scale_direction(model: ArmModel, free: Sequence[int]) -> FloatArray:
    """The arm's common length scale as a linear function of the free entries, (len(free),).

    `s = w . delta` is the least-squares fraction by which the free length corrections scale
    their nominal lengths (`delta_j = s L_j`); zero where no free length has a nominal length.
    """
    n = model.n_joints
    nominal = np.concatenate(
        [np.zeros(n), np.asarray(model.d_m), np.asarray(model.a_m), np.zeros(n)]
    )[list(free)]
    total = float(np.sum(nominal**2))
    return nominal / total if total > 0.0 else np.zeros(len(nominal))


def prior_matrix(model: ArmModel, free: Sequence[int]) -> FloatArray:
    """Prior information of the free entries, (len(free), len(free)).

    Independent per entry (`prior_std`), plus the arm's common length scale (`ARM_SCALE_STD`
    on `scale_direction`).
    """
    idx = list(free)
    w = scale_direction(model, idx)
    info = np.diag(1.0 / prior_std(model.n_joints)[idx] ** 2)
    return np.asarray(info + np.outer(w, w) / ARM_SCALE_STD**2)


def candidate_parameters(kind: KinematicSet, n_joints: int) -> tuple[int, ...]:
    """Entries a set frees before the identifiability test, in priority order."""
    if kind is KinematicSet.NONE:
        return ()
    offsets = tuple(range(n_joints))
    if kind is KinematicSet.JOINT_OFFSETS:
        return offsets
    return offsets + tuple(range(n_joints, 4 * n_joints))


def identifiable(
    model: ArmModel, joints: Sequence[Any], candidates: Sequence[int]
) -> tuple[int, ...]:
    """The candidates (in their order) whose effect the frames can tell apart, ascending.

    A candidate is kept when its body twists over all frames are not, to `IDENTIFIABLE_RTOL`,
    a combination of a constant base transform, a constant tool transform (the mount and the
    target pose absorb both) and the candidates kept before it.
    """
    if len(joints) == 0:
        return ()
    axes, points, tips = parameter_axes_batch(model, np.asarray(joints, dtype=np.float64))
    r, t = tips[:, :3, :3], tips[:, :3, 3]
    weight = np.array([LEVER_M] * 3 + [1.0] * 3)[:, None]
    m = len(tips)
    params = (body_twists(axes, points, rotational_mask(model.n_joints), r, t) * weight).reshape(
        6 * m, -1
    )
    # A constant base transform: rotations about and translations along the base axes; a
    # constant tool transform: every body twist.
    unit = np.broadcast_to(np.vstack([np.eye(3), np.eye(3)]), (m, 6, 3))
    base = body_twists(unit, np.zeros((m, 6, 3)), np.array([True] * 3 + [False] * 3), r, t)
    gauge = np.concatenate(
        [(base * weight).reshape(6 * m, 6), np.tile(np.diag(weight[:, 0]), (m, 1))], axis=1
    )
    basis, _ = np.linalg.qr(gauge)
    keep: list[int] = []
    for k in candidates:
        col = params[:, k]
        norm = float(np.linalg.norm(col))
        if norm == 0.0:
            continue
        residual = col - basis @ (basis.T @ col)
        if float(np.linalg.norm(residual)) > IDENTIFIABLE_RTOL * norm:
            keep.append(k)
            basis = np.concatenate([basis, (residual / np.linalg.norm(residual))[:, None]], axis=1)
    return tuple(sorted(keep))


def _gauge_entries(model: ArmModel) -> tuple[tuple[str, int], ...]:
    """(kind, joint) of the entries acting before the first joint or after the last."""
    last = model.n_joints - 1
    if model.convention is DHConvention.STANDARD:
        return (
            ("theta_offset_rad", 0),
            ("d_m", 0),
            ("theta_offset_rad", last),
            ("d_m", last),
            ("a_m", last),
            ("alpha_rad", last),
        )
    return (
        ("alpha_rad", 0),
        ("a_m", 0),
        ("theta_offset_rad", 0),
        ("d_m", 0),
        ("theta_offset_rad", last),
        ("d_m", last),
    )


def determined_split(nominal: ArmModel, true: ArmModel) -> tuple[Pose, Pose, ArmModel]:
    """Split a true arm into what hand-eye data see and the constant parts they cannot.

    Returns:
        (B, E, FK_g): `true.flange_pose(q) == B @ FK_g.flange_pose(q) @ E` for every q, where
        `FK_g` is `true` with the first link's pre-joint and the last link's post-joint
        entries (module docstring) set to `nominal`'s.

    Raises:
        InvalidInputError: If the two models differ in joints or convention.
    """
    if nominal.n_joints != true.n_joints or nominal.convention is not true.convention:
        msg = (
            f"determined_split: expected models with the same joints and convention, got "
            f"{nominal.name} and {true.name}"
        )
        raise InvalidInputError(msg)
    n = true.n_joints
    delta = np.concatenate([getattr(true, kind) - getattr(nominal, kind) for kind in KINDS])
    for kind, joint in _gauge_entries(true):
        delta[KINDS.index(kind) * n + joint] = 0.0
    seen = dataclasses.replace(corrected_model(nominal, delta), flange=true.flange)
    zero = np.zeros(n)
    true_links, seen_links = true.link_matrices(zero)[0], seen.link_matrices(zero)[0]
    flange = true.flange.as_matrix()
    before = true_links[0] @ np.linalg.inv(seen_links[0])
    after = np.linalg.inv(seen_links[-1] @ flange) @ (true_links[-1] @ flange)
    return Pose.from_matrix(before), Pose.from_matrix(after), seen


def _finite(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotCalibration:
    """The kinematic corrections a bundle adjustment estimated.

    Attributes:
        model: The nominal arm (what the controller computes `base_T_flange` with).
        kind: Which set of corrections was chosen.
        parameters: Indices of the estimated entries of the full correction vector.
        values: Their estimates (rad or m), (k,).
        covariance: Their covariance, (k, k).
        reason: Why this set was chosen (one line).
        joints_source: Where the joints came from: "recorded" or "inverse_kinematics" (of
            the reported poses on the nominal model, `handeye.kinematics.branches`).
        branch_heldout_rmse_px: With inverse kinematics, each configuration branch's held-out
            corner RMS after calibrating the arm on it in full (NaN: left out by the screen).
        branch_fit_rmse_px: Each branch's corner RMS after a plain least-squares calibration
            of the DH table (the screen; empty when every branch was calibrated in full).
        branch: The branch chosen (the smallest held-out RMS), None with recorded joints.
    """

    model: ArmModel
    kind: KinematicSet
    parameters: tuple[int, ...]
    values: FloatArray
    covariance: FloatArray
    reason: str = ""
    joints_source: str = "recorded"
    branch_heldout_rmse_px: tuple[float, ...] = ()
    branch_fit_rmse_px: tuple[float, ...] = ()
    branch: int | None = None

    def __post_init__(self) -> None:
        k = len(self.parameters)
        object.__setattr__(self, "values", readonly(np.asarray(self.values).reshape(k)))
        object.__setattr__(self, "covariance", readonly(np.asarray(self.covariance).reshape(k, k)))

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the estimated entries."""
        every = parameter_names(self.model.n_joints)
        return tuple(every[k] for k in self.parameters)

    @property
    def std(self) -> FloatArray:
        """Standard deviations of the estimated entries, (k,)."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    def full_correction(self) -> FloatArray:
        """The full correction vector (4n,), zero where not estimated."""
        out = np.zeros(4 * self.model.n_joints)
        out[list(self.parameters)] = self.values
        return out

    def corrected_model(self) -> ArmModel:
        """The nominal model with the corrections applied."""
        return corrected_model(self.model, self.full_correction())

    def corrected_flange(self, base_T_flange: Pose, joints_rad: Any) -> Pose:
        """A reported flange pose moved to where the corrected model puts it."""
        nominal = self.model.flange_pose(joints_rad)
        tool = nominal.inverse() @ base_T_flange
        return self.corrected_model().flange_pose(joints_rad) @ tool

    def per_joint(self, kind: str) -> tuple[list[float], list[float | None]]:
        """Values (0 where not estimated) and std (None there) of one kind, per joint."""
        n = self.model.n_joints
        k = KINDS.index(kind)
        values: list[float] = [0.0] * n
        std: list[float | None] = [None] * n
        sd = self.std
        for pos, entry in enumerate(self.parameters):
            if entry // n == k:
                values[entry % n] = float(self.values[pos])
                std[entry % n] = float(sd[pos])
        return values, std

    def as_dict(self) -> dict[str, Any]:
        """The result JSON's `robot_calibration` object (radians and metres).

        `dh` is the corrected table, rows `[a_m, alpha_rad, d_m, theta_offset_rad]` as in the
        data set's `robot` (with `convention` and `flange`).
        """
        offsets, offsets_std = self.per_joint("theta_offset_rad")
        sd = self.std
        corrected = self.corrected_model()
        return {
            "model": self.model.name,
            "kinematics": self.kind.value,
            "joint_offsets_rad": offsets,
            "std_rad": offsets_std,
            "parameters": [
                {"name": name, "value": float(v), "std": float(s)}
                for name, v, s in zip(self.names, self.values, sd, strict=True)
            ],
            "reason": self.reason,
            "joints_source": self.joints_source,
            **(
                {
                    "joints_branches": [
                        {
                            "heldout_rmse_px": _finite(v),
                            "fit_rmse_px": _finite(
                                self.branch_fit_rmse_px[k] if self.branch_fit_rmse_px else None
                            ),
                            "chosen": k == self.branch,
                        }
                        for k, v in enumerate(self.branch_heldout_rmse_px)
                    ]
                }
                if self.branch_heldout_rmse_px
                else {}
            ),
            "dh": [
                [float(r) for r in row]
                for row in zip(
                    corrected.a_m,
                    corrected.alpha_rad,
                    corrected.d_m,
                    corrected.theta_offset_rad,
                    strict=True,
                )
            ],
            "convention": corrected.convention.value,
            "flange": corrected.flange.as_matrix().tolist(),
        }


__all__ = [
    "ARM_SCALE_STD",
    "IDENTIFIABLE_RTOL",
    "KINDS",
    "PRIOR_STD_M",
    "PRIOR_STD_RAD",
    "KinematicSet",
    "RobotCalibration",
    "body_twists",
    "candidate_parameters",
    "corrected_model",
    "determined_split",
    "identifiable",
    "parameter_axes",
    "parameter_axes_batch",
    "parameter_names",
    "prior_matrix",
    "prior_std",
    "rotational_mask",
    "scale_direction",
]
