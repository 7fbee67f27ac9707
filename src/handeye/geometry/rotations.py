"""Rotation conversions used at the edges: Viam orientation vectors, URDF rpy, means.

Conventions:
    All matrices are active rotations mapping child (body) coordinates to parent coordinates
    (their columns are the body axes in the parent frame).

    Viam orientation vector (rdk spatialmath): unit axis (o_x, o_y, o_z) = the body +Z axis in
    the parent, and theta = twist about it. With lambda = acos(o_z), phi = atan2(o_y, o_x)
    (phi := 0 within OV_POLE_TOL of a pole): R = Rz(phi) @ Ry(lambda) @ Rz(theta).

    URDF rpy: fixed-axis X, then Y, then Z: R = Rz(yaw) @ Ry(pitch) @ Rx(roll).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from handeye._types import Mat3, Vec3
from handeye.errors import InvalidInputError

OV_POLE_TOL = 1e-4
"""Viam treats an orientation vector with 1 - |o_z| <= this as pointing at a pole."""


def _rz(angle_rad: float) -> Mat3:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(angle_rad: float) -> Mat3:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def matrix_from_orientation_vector(axis: Sequence[float], theta_rad: float) -> Mat3:
    """Convert a Viam orientation vector to a rotation matrix.

    Args:
        axis: (o_x, o_y, o_z), any non-zero length (normalised here).
        theta_rad: Twist about the axis, radians.

    Returns:
        Rotation matrix, shape (3, 3).

    Raises:
        InvalidInputError: If the axis is zero or not finite.
    """
    o = np.asarray(axis, dtype=np.float64).reshape(-1)
    if o.shape != (3,) or not np.all(np.isfinite(o)) or not np.isfinite(theta_rad):
        msg = f"orientation vector: expected 3 finite values and a finite theta, got {axis}, {theta_rad}"
        raise InvalidInputError(msg)
    norm = float(np.linalg.norm(o))
    if norm < 1e-12:
        msg = "orientation vector: expected a non-zero (o_x, o_y, o_z), got (0, 0, 0)"
        raise InvalidInputError(msg)
    ox, oy, oz = o / norm
    lat = float(np.arctan2(np.hypot(ox, oy), oz))  # precise near the poles, unlike arccos
    lon = 0.0 if 1.0 - abs(oz) <= OV_POLE_TOL else float(np.arctan2(oy, ox))
    return _rz(lon) @ _ry(lat) @ _rz(theta_rad)


def orientation_vector_from_matrix(rotation: Mat3) -> tuple[Vec3, float]:
    """Convert a rotation matrix to a Viam orientation vector.

    Returns:
        ((o_x, o_y, o_z) unit axis, theta in radians), with -0 normalised to +0.
    """
    r = np.asarray(rotation, dtype=np.float64)
    axis = r[:, 2].copy()
    axis /= np.linalg.norm(axis)
    if 1.0 - abs(r[2, 2]) > OV_POLE_TOL:
        theta = float(np.arctan2(r[2, 1], -r[2, 0]))
    elif r[2, 2] > 0:
        theta = float(np.arctan2(r[1, 0], r[0, 0]))
    else:
        theta = float(-np.arctan2(-r[1, 0], -r[0, 0]))
    axis = axis + 0.0  # -0 -> +0
    return axis, theta + 0.0


def matrix_from_rpy(rpy_rad: Sequence[float]) -> Mat3:
    """Convert URDF roll, pitch, yaw (fixed axes X, Y, Z; radians) to a rotation matrix."""
    v = np.asarray(rpy_rad, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        msg = f"rpy: expected 3 finite angles in radians, got {list(rpy_rad)}"
        raise InvalidInputError(msg)
    return np.asarray(Rotation.from_euler("xyz", np.array(v)).as_matrix(), dtype=np.float64)


def rpy_from_matrix(rotation: Mat3) -> Vec3:
    """Convert a rotation matrix to URDF roll, pitch, yaw (fixed axes X, Y, Z; radians)."""
    return np.asarray(
        Rotation.from_matrix(np.array(rotation, dtype=np.float64)).as_euler("xyz"), dtype=np.float64
    )


def project_to_rotation(matrix: Mat3) -> Mat3:
    """Nearest rotation matrix in the Frobenius norm (SVD projection, det forced to +1)."""
    u, _, vt = np.linalg.svd(np.asarray(matrix, dtype=np.float64))
    d = np.sign(np.linalg.det(u @ vt))
    return np.asarray(u @ np.diag([1.0, 1.0, d]) @ vt, dtype=np.float64)


def chordal_mean(rotations: Sequence[Mat3], weights: Sequence[float] | None = None) -> Mat3:
    """Chordal L2 mean of rotations: the projection of their (weighted) mean matrix.

    Raises:
        InvalidInputError: If no rotation is given or weights do not match.
    """
    if len(rotations) == 0:
        msg = "chordal mean: expected at least one rotation, got none"
        raise InvalidInputError(msg)
    stack = np.asarray(rotations, dtype=np.float64)
    if weights is None:
        w = np.ones(len(stack))
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (len(stack),) or np.any(w < 0) or w.sum() <= 0:
            msg = f"chordal mean: expected {len(stack)} non-negative weights, got {list(weights)}"
            raise InvalidInputError(msg)
    return project_to_rotation(np.einsum("i,ijk->jk", w, stack) / w.sum())


__all__ = [
    "OV_POLE_TOL",
    "chordal_mean",
    "matrix_from_orientation_vector",
    "matrix_from_rpy",
    "orientation_vector_from_matrix",
    "project_to_rotation",
    "rpy_from_matrix",
]
