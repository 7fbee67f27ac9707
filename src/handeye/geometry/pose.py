"""The one rigid-transform type, `Pose` (STYLE §4), and `FramedPose`.

Conventions:
    `a_T_b` is the pose of frame b in frame a; it maps b-coordinates to a-coordinates.
    Rotations are active, right-handed, column vectors, pre-multiplied. Translations in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handeye._arrays import readonly
from handeye._types import Mat3, Mat4, Points3, Vec3
from handeye.errors import FrameMismatchError, InvalidInputError
from handeye.geometry.rotations import (
    matrix_from_quat_xyzw,
    matrix_from_rotvec,
    quat_xyzw_from_matrix,
    rotvec_from_matrix,
)

ORTHONORMAL_TOL = 1e-4
"""Largest accepted deviation |R^T R - I| (max element): rotations printed with 4+ decimals pass
(and are re-orthonormalised); scaled or sheared matrices fail."""

COMPOSED_DRIFT_TOL = 1e-12
"""A product of poses is re-orthonormalised once its |R^T R - I| exceeds this (round-off drift
of chained products; below it the product is kept as computed)."""

_EYE3 = readonly(np.eye(3))

HOMOGENEOUS_ROW_TOL = 1e-9
"""Largest accepted deviation of a 4x4 matrix's last row from (0, 0, 0, 1)."""


def _checked_matrix(value: Any, size: int, *, where: str = "") -> NDArray[np.float64]:
    """`value` as a float64 `size` x `size` matrix of finite numbers (`where`: message prefix)."""
    matrix = np.asarray(value, dtype=np.float64)
    if matrix.shape != (size, size):
        msg = f"{where}expected a {size}x{size} matrix, got shape {matrix.shape}"
        raise InvalidInputError(msg)
    if not np.all(np.isfinite(matrix)):
        msg = f"{where}expected a {size}x{size} matrix of finite values, got NaN or inf"
        raise InvalidInputError(msg)
    return matrix


def _checked_rotation(value: Any) -> Mat3:
    rotation = _checked_matrix(value, 3, where="rotation: ")
    deviation = float(np.max(np.abs(rotation.T @ rotation - np.eye(3))))
    if deviation > ORTHONORMAL_TOL:
        msg = (
            f"rotation: expected an orthonormal matrix (|R^T R - I| <= {ORTHONORMAL_TOL:g}), "
            f"got deviation {deviation:.3g}; not a rigid transform"
        )
        raise InvalidInputError(msg)
    det = float(np.linalg.det(rotation))
    if det <= 0.0:
        msg = f"rotation: expected det = +1 (proper rotation), got det = {det:.3f} (a reflection)"
        raise InvalidInputError(msg)
    # Re-orthonormalise the tiny residual so that compositions stay exact.
    u, _, vt = np.linalg.svd(rotation)
    return readonly(u @ vt)


def _checked_vector(value: Any, size: int, name: str) -> Vec3:
    vector = np.asarray(value, dtype=np.float64).reshape(-1)
    if vector.shape != (size,):
        msg = f"{name}: expected {size} values, got shape {np.shape(value)}"
        raise InvalidInputError(msg)
    if not np.all(np.isfinite(vector)):
        msg = f"{name}: expected finite values, got {vector.tolist()}"
        raise InvalidInputError(msg)
    return readonly(vector)


@dataclass(frozen=True, slots=True, eq=False)
class Pose:
    """Rigid transform a_T_b (STYLE §2): proper rotation, translation in metres."""

    rotation: Mat3
    translation: Vec3

    __array_ufunc__ = None  # `Pose @ ndarray` raises TypeError instead of numpy's broadcasting

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", _checked_rotation(self.rotation))
        object.__setattr__(self, "translation", _checked_vector(self.translation, 3, "translation"))

    # ---- constructors -------------------------------------------------------------------
    @classmethod
    def identity(cls) -> Pose:
        """Return the identity transform."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_matrix(cls, matrix: Any) -> Pose:
        """Build from a homogeneous 4x4 matrix.

        Raises:
            InvalidInputError: If the shape is not (4, 4), the last row is not (0, 0, 0, 1),
                or the rotation block is not a proper rotation.
        """
        m = _checked_matrix(matrix, 4)
        if float(np.max(np.abs(m[3] - np.array([0.0, 0.0, 0.0, 1.0])))) > HOMOGENEOUS_ROW_TOL:
            msg = f"expected last row [0, 0, 0, 1], got {m[3].tolist()}; not a rigid transform"
            raise InvalidInputError(msg)
        return cls(m[:3, :3], m[:3, 3])

    @classmethod
    def from_rotvec(cls, rotvec: Any, translation: Any) -> Pose:
        """Build from an axis-angle vector (radians) and a translation (metres)."""
        rv = _checked_vector(rotvec, 3, "rotvec")
        return cls(matrix_from_rotvec(rv), translation)

    @classmethod
    def from_quat_wxyz(cls, quat_wxyz: Any, translation: Any) -> Pose:
        """Build from a unit quaternion (w, x, y, z) and a translation (metres)."""
        q = _checked_vector(quat_wxyz, 4, "quat_wxyz")
        return cls._from_quat_xyzw(np.array([q[1], q[2], q[3], q[0]]), translation)

    @classmethod
    def from_quat_xyzw(cls, quat_xyzw: Any, translation: Any) -> Pose:
        """Build from a unit quaternion (x, y, z, w) and a translation (metres)."""
        return cls._from_quat_xyzw(_checked_vector(quat_xyzw, 4, "quat_xyzw"), translation)

    @classmethod
    def _from_quat_xyzw(cls, q: Vec3, translation: Any) -> Pose:
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 1e-3:
            msg = f"quaternion: expected unit norm (1 +- 1e-3), got norm {norm:.6f}"
            raise InvalidInputError(msg)
        return cls(matrix_from_quat_xyzw(q), translation)

    # ---- conversions --------------------------------------------------------------------
    def as_matrix(self) -> Mat4:
        """Return the homogeneous 4x4 matrix (a new writable array)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    @property
    def rotvec(self) -> Vec3:
        """Axis-angle vector in radians, |rotvec| <= pi."""
        return rotvec_from_matrix(self.rotation)

    @property
    def quat_wxyz(self) -> np.ndarray[Any, np.dtype[np.float64]]:
        """Unit quaternion (w, x, y, z) with w >= 0."""
        x, y, z, w = self.quat_xyzw
        return np.array([w, x, y, z])

    @property
    def quat_xyzw(self) -> np.ndarray[Any, np.dtype[np.float64]]:
        """Unit quaternion (x, y, z, w) with w >= 0."""
        return quat_xyzw_from_matrix(self.rotation)

    # ---- algebra ------------------------------------------------------------------------
    @classmethod
    def _composed(cls, rotation: Mat3, translation: Vec3) -> Pose:
        """A pose computed from valid poses (fresh arrays): no input checks, only the drift.

        Products and inverses dominate the cost of chains over many frames; the full checks
        of the constructor (shape, finiteness, orthonormality, det, an SVD) are for input.
        """
        if float(np.max(np.abs(rotation.T @ rotation - _EYE3))) > COMPOSED_DRIFT_TOL:
            u, _, vt = np.linalg.svd(rotation)
            rotation = u @ vt
        pose = object.__new__(cls)
        rotation.flags.writeable = False
        translation.flags.writeable = False
        object.__setattr__(pose, "rotation", rotation)
        object.__setattr__(pose, "translation", translation)
        return pose

    def __matmul__(self, other: Pose) -> Pose:
        if not isinstance(other, Pose):
            return NotImplemented
        return Pose._composed(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def inverse(self) -> Pose:
        """Return b_T_a for a pose a_T_b."""
        rt = np.ascontiguousarray(self.rotation.T)
        return Pose._composed(rt, -rt @ self.translation)

    def apply(self, points: Points3) -> Points3:
        """Map points from frame b to frame a: (N, 3) -> (N, 3), or (3,) -> (3,)."""
        p = np.asarray(points, dtype=np.float64)
        if p.shape == (3,):
            return np.asarray(self.rotation @ p + self.translation, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            msg = f"points: expected shape (N, 3), got {p.shape}"
            raise InvalidInputError(msg)
        return np.asarray(p @ self.rotation.T + self.translation, dtype=np.float64)

    def rotation_angle_to(self, other: Pose) -> float:
        """Geodesic angle between the two rotations, radians in [0, pi]."""
        return rotation_angle(self.rotation.T @ other.rotation)

    def translation_distance_to(self, other: Pose) -> float:
        """Euclidean distance between the two translations, metres."""
        return float(np.linalg.norm(self.translation - other.translation))

    def is_close(
        self, other: Pose, *, rot_tol_rad: float = 1e-9, trans_tol_m: float = 1e-9
    ) -> bool:
        """Compare by geodesic rotation angle and translation distance."""
        return (
            self.rotation_angle_to(other) <= rot_tol_rad
            and self.translation_distance_to(other) <= trans_tol_m
        )

    def __repr__(self) -> str:
        t = ", ".join(f"{v:.6g}" for v in self.translation)
        r = ", ".join(f"{v:.6g}" for v in self.rotvec)
        return f"Pose(rotvec=[{r}], translation=[{t}])"


def rotation_angle(rotation: Mat3) -> float:
    """Angle of a rotation matrix, radians in [0, pi] (robust near 0 and pi).

    `atan2(|vee(R - R^T)| / 2, (tr R - 1) / 2)`: sine and cosine of the angle, so that neither
    end loses precision as `arccos` of the trace alone would near 0.
    """
    r = np.asarray(rotation, dtype=np.float64)
    sin2 = np.hypot(np.hypot(r[2, 1] - r[1, 2], r[0, 2] - r[2, 0]), r[1, 0] - r[0, 1])
    return float(np.arctan2(sin2 / 2.0, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0))


def poses_from_matrices(matrices: Sequence[Any] | np.ndarray[Any, Any]) -> tuple[Pose, ...]:
    """Convert a sequence of 4x4 matrices to poses, naming the index of a bad one."""
    out = []
    for index, matrix in enumerate(matrices):
        try:
            out.append(Pose.from_matrix(matrix))
        except InvalidInputError as err:
            msg = f"pose {index}: {err}"
            raise InvalidInputError(msg) from None
    return tuple(out)


@dataclass(frozen=True, slots=True)
class FramedPose:
    """A pose with its frame names: `parent_T_child`."""

    parent: str
    child: str
    pose: Pose

    def __matmul__(self, other: FramedPose) -> FramedPose:
        if not isinstance(other, FramedPose):
            return NotImplemented
        if self.child != other.parent:
            msg = (
                f"cannot compose {self.parent}_T_{self.child} with {other.parent}_T_{other.child}: "
                f"expected inner frames to match, got '{self.child}' and '{other.parent}'"
            )
            raise FrameMismatchError(msg)
        return FramedPose(self.parent, other.child, self.pose @ other.pose)

    def inverse(self) -> FramedPose:
        """Return child_T_parent."""
        return FramedPose(self.child, self.parent, self.pose.inverse())


__all__ = ["FramedPose", "Pose", "poses_from_matrices", "rotation_angle"]
