"""The robot's motion class, and a start for the classes the closed forms cannot solve.

A 6-axis arm rotates the flange about many axes; a SCARA or 4-axis arm only about one fixed
axis (base z), a Cartesian gantry not at all. With rotations about one axis the mount is
determined except for one translation along that axis (Ulrich and Steger showed this for SCARA
hand-eye calibration); with translations only, the mount rotation is determined and its
translation is not. The closed forms (OpenCV's and Shah/Li) need two rotation axes; for the
other classes `class_start` gives the bundle adjustment a start, and the bundle names what the
data leave open (`handeye.solvers.bundle._gauge`).

Conventions:
    The chain is `handeye.solvers.chain`'s `Y = G_i X C_i`; relative motions
    `A_ij = inv(G_i) G_j` (frame of `A`: flange for eye-in-hand, base for eye-to-hand) and
    `B_ij = C_i inv(C_j)`, so that `A_ij X = X B_ij`.

One-axis start (planar hand-eye): with every `A_ij` a rotation by `theta_ij` about the axis
`a` and every `B_ij` one about `b`, `R_X b = a`, so `R_X = Rot(a, phi) R_0` with `R_0` the
shortest rotation taking `b` to `a`. Perpendicular to `a`, with the plane as the complex
numbers (basis `e1, e2`, `e1 x e2 = a`), the translation equation
`(R_A - I) t_X = R_X t_B - t_A` reads `(exp(i theta) - 1) t - u z = -t_A` with
`u = R_0 t_B` and `z = exp(i phi)`: linear in `(t, z)`, solved by least squares over all
pairs, `z` then normalised. The component of `t_X` along `a` stays open; it is set from a prior
on it or on its partner in `Y`, or else to 0 (the camera origin in the plane through the flange
origin perpendicular to the axis).

Translation-only start: `R_G^T (t_Y - t_Gi) = R_X t_Ci + t_X` with one rotation `R_G`, so the
centred camera translations map onto the centred robot translations by `R_X` (Kabsch); `t_X`
is set from priors, else 0.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from handeye._types import FloatArray, Vec3
from handeye.choices import Method, Setup
from handeye.data.priors import ParameterPrior, parameter_index
from handeye.errors import DegenerateMotionError
from handeye.geometry import Pose
from handeye.geometry.rotations import rotvecs_from_matrices
from handeye.solvers._common import (
    MIN_AXIS_SPREAD_RAD,
    MIN_ROTATION_ANGLE_RAD,
    TRIVIAL_ROTATION_RAD,
    MotionStats,
    axis_text,
    motion_stats,
)
from handeye.solvers.chain import chain_poses, consensus_pose, spread_indices, target_poses
from handeye.solvers.classic import MethodComparison, MethodOutcome

logger = logging.getLogger(__name__)

MIN_TRANSLATION_SPREAD_M = 1e-3
"""Translation-only start: the robot's centred translations must span more than this (metres)
in two directions for the mount rotation to be determined."""


class MotionClass(str, Enum):
    """What the robot's relative rotations can determine (module docstring)."""

    SIX_DOF = "6-dof"
    ONE_AXIS = "one-axis"
    TRANSLATION = "translation-only"

    @property
    def degenerate(self) -> bool:
        """Whether the closed forms cannot solve this class."""
        return self is not MotionClass.SIX_DOF


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionClassification:
    """The motion class of a pose set and the statistics it was read from.

    Attributes:
        motion_class: 6-DOF, one fixed rotation axis, or translation only.
        stats: The relative-motion statistics (`handeye.solvers._common.motion_stats`).
        axis: The rotation axis (unit) in the frame of `A_ij` (flange for eye-in-hand, base for
            eye-to-hand); meaningful for ONE_AXIS.
        reason: Why, in plain words (the tolerances included).
    """

    motion_class: MotionClass
    stats: MotionStats
    axis: Vec3
    reason: str


def classify_motion(setup: Setup, base_T_flange: Sequence[Pose]) -> MotionClassification:
    """Classify the robot's motions: 6-DOF, rotation about one fixed axis, translation only.

    Translation only when no relative rotation reaches `MIN_ROTATION_ANGLE_RAD`; one axis when
    the effective spread of the relative rotation axes stays below `MIN_AXIS_SPREAD_RAD` (both
    2 degrees: robot noise of 0.01 degree tilts the axes of 2-degree motions by ~0.3 degree).

    Args:
        setup: Eye-in-hand or eye-to-hand (names the frame of the axis).
        base_T_flange: The measured flange poses (at least 2).
    """
    stats = motion_stats(chain_poses(setup, base_T_flange))
    frame = "flange" if setup is Setup.EYE_IN_HAND else "base"
    axis = np.asarray(stats.principal_axis, dtype=np.float64)
    if stats.max_angle_rad < MIN_ROTATION_ANGLE_RAD:
        motion_class = MotionClass.TRANSLATION
        reason = (
            f"translation only: the largest relative rotation is "
            f"{np.degrees(stats.max_angle_rad):.3g} deg (< "
            f"{np.degrees(MIN_ROTATION_ANGLE_RAD):.1f} deg) over {stats.n_pairs} pairs"
        )
    elif stats.axis_spread_rad < MIN_AXIS_SPREAD_RAD:
        motion_class = MotionClass.ONE_AXIS
        reason = (
            f"rotation about one fixed axis ([{axis_text(axis)}] in the {frame} frame): the "
            f"rotation axes spread {np.degrees(stats.axis_spread_rad):.3g} deg (< "
            f"{np.degrees(MIN_AXIS_SPREAD_RAD):.1f} deg) over {stats.n_pairs} pairs"
        )
    else:
        motion_class = MotionClass.SIX_DOF
        reason = (
            f"6-DOF: rotations up to {np.degrees(stats.max_angle_rad):.1f} deg about axes "
            f"spread {np.degrees(stats.axis_spread_rad):.1f} deg"
        )
    return MotionClassification(motion_class=motion_class, stats=stats, axis=axis, reason=reason)


@dataclass(frozen=True, slots=True, kw_only=True)
class ClassStart:
    """A start for the bundle adjustment on a degenerate motion class.

    Attributes:
        mount: `flange_T_camera` / `base_T_camera`.
        target_pose: `base_T_target` / `flange_T_target`.
        open_directions: The directions the data leave open, as columns of a (12, k) matrix
            over the bundle's perturbation vector (mount `(w, v)`, target `(w, v)`).
        note: How the open part was set (a prior or the default).
    """

    mount: Pose
    target_pose: Pose
    open_directions: FloatArray
    note: str
    motion_class: MotionClass = MotionClass.ONE_AXIS

    @property
    def warnings(self) -> tuple[str, ...]:
        """What a user should know about this start."""
        return (
            f"closed-form methods skipped ({self.motion_class.value} motion: they need "
            f"rotations about two axes); the bundle starts from the {self.motion_class.value} "
            f"solution ({self.note})",
        )


def _rotation_between(b: Vec3, a: Vec3) -> FloatArray:
    """The shortest rotation taking unit vector `b` to unit vector `a`."""
    v = np.cross(b, a)
    s = float(np.linalg.norm(v))
    c = float(b @ a)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(b, [1.0, 0.0, 0.0] if abs(b[0]) < 0.9 else [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return np.asarray(2.0 * np.outer(perp, perp) - np.eye(3))
    k = v / s
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.asarray(np.eye(3) + s * kx + (1.0 - c) * kx @ kx)


def _one_axis_mount(
    chain: Sequence[Pose], camera_T_target: Sequence[Pose], axis: Vec3
) -> tuple[FloatArray, FloatArray]:
    """Rotation and in-plane translation of X for rotations about one axis (module docstring)."""
    g_r = np.array([g.rotation for g in chain])
    g_t = np.array([g.translation for g in chain])
    c_r = np.array([c.rotation for c in camera_T_target])
    c_t = np.array([c.translation for c in camera_T_target])
    i, j = np.triu_indices(len(chain), k=1)
    a_r = np.einsum("pji,pjk->pik", g_r[i], g_r[j])
    a_t = np.einsum("pji,pj->pi", g_r[i], g_t[j] - g_t[i])
    b_r = np.einsum("pij,pkj->pik", c_r[i], c_r[j])
    b_t = c_t[i] - np.einsum("pij,pj->pi", b_r, c_t[j])
    a_vec = rotvecs_from_matrices(a_r)
    b_vec = rotvecs_from_matrices(b_r)
    a = axis / np.linalg.norm(axis)
    theta = a_vec @ a
    moving = np.abs(theta) > TRIVIAL_ROTATION_RAD
    scatter = np.einsum("pi,pj->ij", b_vec[moving], b_vec[moving])
    b = np.linalg.eigh(scatter)[1][:, 2]
    if float(np.sum((b_vec[moving] @ b) * theta[moving])) < 0.0:
        b = -b
    r0 = _rotation_between(b, a)
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    u = b_t @ r0.T
    tc = (a_t @ e1) + 1j * (a_t @ e2)
    uc = (u @ e1) + 1j * (u @ e2)
    rows = np.column_stack([np.exp(1j * theta) - 1.0, -uc])
    solution = np.linalg.lstsq(rows, -tc, rcond=None)[0]
    t_plane, z = solution[0], solution[1]
    phi = float(np.angle(z))
    rotation = np.asarray(Pose.from_rotvec(a * phi, np.zeros(3)).rotation @ r0)
    translation = float(t_plane.real) * e1 + float(t_plane.imag) * e2
    return rotation, translation


def _translation_mount(
    chain: Sequence[Pose], camera_T_target: Sequence[Pose]
) -> tuple[FloatArray, FloatArray]:
    """Rotation of X for pure translations (Kabsch; module docstring), translation 0.

    Raises:
        DegenerateMotionError: If the robot translations span fewer than two directions.
    """
    g_r = np.array([g.rotation for g in chain])
    g_t = np.array([g.translation for g in chain])
    c_t = np.array([c.translation for c in camera_T_target])
    d = -np.einsum("pji,pj->pi", g_r, g_t - g_t.mean(axis=0))
    c = c_t - c_t.mean(axis=0)
    spread = np.linalg.svd(d, compute_uv=False)
    if len(spread) < 2 or spread[1] / np.sqrt(len(d)) < MIN_TRANSLATION_SPREAD_M:
        msg = (
            f"translation-only motions: expected robot translations spanning two directions "
            f"(> {MIN_TRANSLATION_SPREAD_M * 1e3:.1f} mm RMS each), got "
            f"{(spread[1] if len(spread) > 1 else 0.0) / np.sqrt(len(d)) * 1e3:.2f} mm in the "
            "second; move the robot along two directions"
        )
        raise DegenerateMotionError(
            msg, rotation_spread_rad=0.0, n_pairs=len(d) * (len(d) - 1) // 2
        )
    u, _, vt = np.linalg.svd(d.T @ c)
    sign = np.sign(np.linalg.det(u @ vt))
    rotation = u @ np.diag([1.0, 1.0, sign]) @ vt
    return np.asarray(rotation), np.zeros(3)


def _apply_priors(
    setup: Setup,
    mount: Pose,
    target: Pose,
    open_directions: FloatArray,
    priors: Sequence[ParameterPrior],
) -> tuple[Pose, Pose, str]:
    """Move the start along the open directions to where translation priors put it."""
    rows: list[FloatArray] = []
    rhs: list[float] = []
    names: list[str] = []
    current = np.concatenate([np.zeros(3), mount.translation, np.zeros(3), target.translation])
    for prior in priors:
        if prior.is_rotation:
            continue
        index = parameter_index(setup, prior.parameter, where="priors")
        row = open_directions[index]
        if float(np.linalg.norm(row)) < 0.5:
            continue
        rows.append(row)
        rhs.append(prior.value - float(current[index]))
        names.append(prior.parameter)
    if not rows:
        return mount, target, ""
    step = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    move = open_directions @ step
    mount = Pose(mount.rotation, mount.translation + move[3:6])
    target = Pose(target.rotation, target.translation + move[9:12])
    return mount, target, f"set from the prior on {', '.join(names)}"


def class_start(
    setup: Setup,
    base_T_flange: Sequence[Pose],
    camera_T_target: Sequence[Pose],
    classification: MotionClassification,
    priors: Sequence[ParameterPrior] = (),
) -> ClassStart:
    """A start for a one-axis or translation-only pose set (module docstring).

    Runs on at most `START_MAX_FRAMES` frames, evenly spread (a start; the bundle uses all).

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Measured flange poses, one per frame.
        camera_T_target: Target poses in the camera (PnP), one per frame.
        classification: The pose set's motion class (not 6-DOF).
        priors: Priors that set the open translation (others are left to the bundle).

    Raises:
        DegenerateMotionError: For a 6-DOF set (use the closed forms), or translations that do
            not span two directions.
    """
    keep = spread_indices(len(base_T_flange))
    flanges = [base_T_flange[k] for k in keep]
    cameras = [camera_T_target[k] for k in keep]
    chain = chain_poses(setup, flanges)
    g_rotations = np.array([g.rotation for g in chain])
    if classification.motion_class is MotionClass.ONE_AXIS:
        axis = classification.axis / np.linalg.norm(classification.axis)
        rotation, translation = _one_axis_mount(chain, cameras, axis)
        partner = np.mean(g_rotations @ axis, axis=0)
        partner /= np.linalg.norm(partner)
        open_directions = np.zeros((12, 1))
        open_directions[3:6, 0] = axis
        open_directions[9:12, 0] = partner
        default = "the mount's translation along the rotation axis set to 0"
    elif classification.motion_class is MotionClass.TRANSLATION:
        rotation, translation = _translation_mount(chain, cameras)
        mean_rotation = consensus_pose([Pose(r, np.zeros(3)) for r in g_rotations]).rotation
        open_directions = np.zeros((12, 3))
        open_directions[3:6] = np.eye(3)
        open_directions[9:12] = mean_rotation
        default = "the mount's translation set to 0"
    else:
        msg = (
            "class start: expected a one-axis or translation-only pose set, got 6-DOF motions "
            "(the closed forms solve those)"
        )
        raise DegenerateMotionError(
            msg,
            rotation_spread_rad=classification.stats.axis_spread_rad,
            n_pairs=classification.stats.n_pairs,
        )
    mount = Pose(rotation, translation)
    target = consensus_pose(target_poses(setup, flanges, cameras, mount))
    mount, target, note = _apply_priors(setup, mount, target, open_directions, priors)
    logger.info("%s start: %s", classification.motion_class.value, note or default)
    return ClassStart(
        mount=mount,
        target_pose=target,
        open_directions=open_directions,
        note=note or default,
        motion_class=classification.motion_class,
    )


def skipped_comparison(
    setup: Setup, n_frames: int, classification: MotionClassification
) -> MethodComparison:
    """Every closed-form method as skipped for a degenerate motion class, with the reason."""
    reason = (
        f"skipped: {classification.motion_class.value} motion (closed forms need rotations "
        "about two axes)"
    )
    return MethodComparison(
        setup=setup,
        n_frames=n_frames,
        outcomes=tuple(
            MethodOutcome(method=m, result=None, failed=True, reason=reason) for m in Method
        ),
    )


__all__ = [
    "MIN_TRANSLATION_SPREAD_M",
    "ClassStart",
    "MotionClass",
    "MotionClassification",
    "class_start",
    "classify_motion",
    "skipped_comparison",
]
