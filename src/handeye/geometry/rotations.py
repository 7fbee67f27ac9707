"""Rotation conversions: quaternions, rotation vectors, Viam orientation vectors, URDF rpy, means.

numpy only: `scipy.spatial` costs 0.3 s to import (it loads its k-d tree, hull and sparse
modules), which every command that touches a pose would pay, `handeye export` included. The
formulas are the textbook ones (Markley's largest-component quaternion; the small-angle series
of the rotation vector); tests check them against `scipy.spatial.transform.Rotation`.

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

from handeye._types import FloatArray, Mat3, Vec3
from handeye.errors import InvalidInputError

OV_POLE_TOL = 1e-4
"""Viam treats an orientation vector with 1 - |o_z| <= this as pointing at a pole."""

SMALL_ROTATION_RAD = 1e-3
"""Below this angle the rotation-vector conversions use their Taylor series (no 0/0)."""

GIMBAL_LOCK_TOL = 1e-9
"""`cos(pitch)` below this is gimbal lock for `rpy_from_matrix` (yaw is then set to 0)."""


def quats_xyzw_from_matrices(rotations: FloatArray) -> FloatArray:
    """Unit quaternions (x, y, z, w), w >= 0, of rotation matrices, (..., 3, 3) -> (..., 4).

    Markley's method: per matrix, the component of largest magnitude comes from the diagonal
    and the others from the off-diagonal sums and differences, so no branch divides by a small
    number (a slightly non-orthonormal input gives the quaternion of a nearby rotation).
    """
    r = np.asarray(rotations, dtype=np.float64)
    shape = r.shape[:-2]
    r = r.reshape(-1, 3, 3)
    n = len(r)
    diag = np.stack([r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1)
    trace = diag.sum(axis=1)
    k = np.argmax(np.column_stack([diag, trace]), axis=1)
    q = np.empty((n, 4))
    w_big = k == 3
    q[w_big, 0] = r[w_big, 2, 1] - r[w_big, 1, 2]
    q[w_big, 1] = r[w_big, 0, 2] - r[w_big, 2, 0]
    q[w_big, 2] = r[w_big, 1, 0] - r[w_big, 0, 1]
    q[w_big, 3] = 1.0 + trace[w_big]
    rows = np.flatnonzero(~w_big)
    i = k[rows]
    j, m = (i + 1) % 3, (i + 2) % 3
    q[rows, i] = 1.0 - trace[rows] + 2.0 * r[rows, i, i]
    q[rows, j] = r[rows, j, i] + r[rows, i, j]
    q[rows, m] = r[rows, m, i] + r[rows, i, m]
    q[rows, 3] = r[rows, m, j] - r[rows, j, m]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(*shape, 4)


def matrices_from_quats_xyzw(quats_xyzw: FloatArray) -> FloatArray:
    """Rotation matrices of quaternions (x, y, z, w) (normalised here), (..., 4) -> (..., 3, 3)."""
    q = np.asarray(quats_xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[..., 0, 1] = 2.0 * (x * y - z * w)
    out[..., 0, 2] = 2.0 * (x * z + y * w)
    out[..., 1, 0] = 2.0 * (x * y + z * w)
    out[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[..., 1, 2] = 2.0 * (y * z - x * w)
    out[..., 2, 0] = 2.0 * (x * z - y * w)
    out[..., 2, 1] = 2.0 * (y * z + x * w)
    out[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return out


def rotvecs_from_matrices(rotations: FloatArray) -> FloatArray:
    """Rotation vectors (axis times angle, radians, angle <= pi), (..., 3, 3) -> (..., 3)."""
    q = quats_xyzw_from_matrices(rotations)
    half_sin = np.linalg.norm(q[..., :3], axis=-1)
    angle = 2.0 * np.arctan2(half_sin, q[..., 3])
    small = angle <= SMALL_ROTATION_RAD
    series = 2.0 + angle**2 / 12.0 + 7.0 * angle**4 / 2880.0
    scale = np.where(small, series, angle / np.where(small, 1.0, half_sin))
    return np.asarray(scale[..., None] * q[..., :3], dtype=np.float64)


def quat_xyzw_from_matrix(rotation: Mat3) -> FloatArray:
    """Unit quaternion (x, y, z, w), w >= 0, of one rotation matrix (`quats_xyzw_from_matrices`)."""
    return np.asarray(quats_xyzw_from_matrices(np.asarray(rotation)[None])[0], dtype=np.float64)


def matrix_from_quat_xyzw(quat_xyzw: Sequence[float] | FloatArray) -> Mat3:
    """Rotation matrix of a quaternion (x, y, z, w) (normalised here; must be non-zero)."""
    return matrices_from_quats_xyzw(np.asarray(quat_xyzw, dtype=np.float64))


def rotvec_from_matrix(rotation: Mat3) -> Vec3:
    """Rotation vector (axis times angle, radians, |angle| <= pi) of a rotation matrix."""
    return np.asarray(rotvecs_from_matrices(np.asarray(rotation)[None])[0], dtype=np.float64)


def matrix_from_rotvec(rotvec: Sequence[float] | FloatArray) -> Mat3:
    """Rotation matrix of a rotation vector (axis times angle, radians)."""
    v = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(v))
    if angle <= SMALL_ROTATION_RAD:
        scale = 0.5 - angle**2 / 48.0 + angle**4 / 3840.0
    else:
        scale = float(np.sin(angle / 2.0)) / angle
    return matrix_from_quat_xyzw([*(scale * v), float(np.cos(angle / 2.0))])


def _rx(angle_rad: float) -> Mat3:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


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
    return np.asarray(_rz(v[2]) @ _ry(v[1]) @ _rx(v[0]), dtype=np.float64)


def rpy_from_matrix(rotation: Mat3) -> Vec3:
    """Convert a rotation matrix to URDF roll, pitch, yaw (fixed axes X, Y, Z; radians).

    Pitch is in [-pi/2, pi/2]; at gimbal lock (pitch +-pi/2) yaw is set to 0 and roll carries
    the whole remaining rotation.
    """
    r = np.asarray(rotation, dtype=np.float64)
    cos_pitch = float(np.hypot(r[0, 0], r[1, 0]))
    pitch = float(np.arctan2(-r[2, 0], cos_pitch))
    if cos_pitch < GIMBAL_LOCK_TOL:
        return np.array([float(np.arctan2(-r[1, 2], r[1, 1])), pitch, 0.0])
    roll = float(np.arctan2(r[2, 1], r[2, 2]))
    yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    return np.array([roll, pitch, yaw])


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
    "GIMBAL_LOCK_TOL",
    "OV_POLE_TOL",
    "SMALL_ROTATION_RAD",
    "chordal_mean",
    "matrices_from_quats_xyzw",
    "matrix_from_orientation_vector",
    "matrix_from_quat_xyzw",
    "matrix_from_rotvec",
    "matrix_from_rpy",
    "orientation_vector_from_matrix",
    "project_to_rotation",
    "quat_xyzw_from_matrix",
    "quats_xyzw_from_matrices",
    "rotvec_from_matrix",
    "rotvecs_from_matrices",
    "rpy_from_matrix",
]
