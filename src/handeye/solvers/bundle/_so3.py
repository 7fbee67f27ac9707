"""Batched SO(3) / SE(3) helpers of the bundle model: skew matrices, Exp, Log, Jacobians.

Conventions:
    Rotation vectors are axis * angle in radians; twists are ordered (rotation, translation).
    `right_jacobian(phi)` satisfies `Exp(phi + d) ~ Exp(phi) Exp(J_r(phi) d)` for small `d`.
    Every function works on stacks: leading dimensions are kept.
"""

from __future__ import annotations

import numpy as np

from handeye._types import FloatArray
from handeye.geometry.rotations import rotvecs_from_matrices

SMALL_ANGLE_RAD = 1e-7
"""Below this angle the SO(3) series expansions are used."""

SMALL_ANGLE_INV_JACOBIAN_RAD = 1e-5
"""Below this angle the series of the inverse right Jacobian is used (its closed form loses
precision sooner)."""


def hat(v: FloatArray) -> FloatArray:
    """Skew matrices of vectors, (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def _angle_terms(
    rotvec: FloatArray, small_angle_rad: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Common terms of the closed forms: angle, skew matrix, small-angle mask, safe angle.

    Returns:
        (theta (..., 1, 1), hat(rotvec) (..., 3, 3), theta < small_angle_rad, theta with the
        small angles replaced by 1 (safe to divide by)).
    """
    v = np.asarray(rotvec, dtype=np.float64)
    theta = np.linalg.norm(v, axis=-1)[..., None, None]
    small = theta < small_angle_rad
    return theta, hat(v), small, np.where(small, 1.0, theta)


def so3_exp(rotvec: FloatArray) -> FloatArray:
    """Rotation matrices of rotation vectors (radians), (..., 3) -> (..., 3, 3)."""
    theta, k, small, safe = _angle_terms(rotvec, SMALL_ANGLE_RAD)
    k2 = k @ k
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.asarray(np.eye(3) + a * k + b * k2, dtype=np.float64)


def so3_log(rotation: FloatArray) -> FloatArray:
    """Rotation vectors of rotation matrices, (..., 3, 3) -> (..., 3)."""
    r = np.asarray(rotation, dtype=np.float64)
    flat = r.reshape(-1, 3, 3)
    out = rotvecs_from_matrices(flat)
    return np.asarray(out.reshape(*r.shape[:-2], 3), dtype=np.float64)


def right_jacobian(rotvec: FloatArray) -> FloatArray:
    """SO(3) right Jacobian `J_r(phi)`: `Exp(phi + d) ~ Exp(phi) Exp(J_r d)`, (..., 3, 3)."""
    theta, k, small, safe = _angle_terms(rotvec, SMALL_ANGLE_RAD)
    a = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    b = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    return np.asarray(np.eye(3) - a * k + b * (k @ k), dtype=np.float64)


def right_jacobian_inv(rotvec: FloatArray) -> FloatArray:
    """Inverse of the SO(3) right Jacobian, (..., 3) -> (..., 3, 3)."""
    theta, k, small, safe = _angle_terms(rotvec, SMALL_ANGLE_INV_JACOBIAN_RAD)
    c = np.where(
        small,
        1.0 / 12.0 + theta**2 / 720.0,
        1.0 / safe**2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe)),
    )
    return np.asarray(np.eye(3) + 0.5 * k + c * (k @ k), dtype=np.float64)


def adjoint(rotation: FloatArray, translation: FloatArray) -> FloatArray:
    """Adjoint `[[R, 0], [[t]x R, R]]` of poses, (..., 6, 6), twist order (rotation, translation)."""
    r = np.asarray(rotation, dtype=np.float64)
    out = np.zeros((*r.shape[:-2], 6, 6))
    out[..., :3, :3] = r
    out[..., 3:, 3:] = r
    out[..., 3:, :3] = hat(translation) @ r
    return out


__all__ = [
    "SMALL_ANGLE_INV_JACOBIAN_RAD",
    "SMALL_ANGLE_RAD",
    "adjoint",
    "hat",
    "right_jacobian",
    "right_jacobian_inv",
    "so3_exp",
    "so3_log",
]
