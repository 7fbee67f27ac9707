"""Rigid transforms and rotation conversions.

The quaternion and rotation-vector conversions behind `Pose` (single and batched) are in
`handeye.geometry.rotations`.
"""

from handeye.geometry.frames import BASE, CAMERA, FLANGE, TARGET, WORLD
from handeye.geometry.pose import FramedPose, Pose, poses_from_matrices, rotation_angle
from handeye.geometry.rotations import (
    chordal_mean,
    matrix_from_orientation_vector,
    matrix_from_rpy,
    orientation_vector_from_matrix,
    project_to_rotation,
    rpy_from_matrix,
)

__all__ = [
    "BASE",
    "CAMERA",
    "FLANGE",
    "TARGET",
    "WORLD",
    "FramedPose",
    "Pose",
    "chordal_mean",
    "matrix_from_orientation_vector",
    "matrix_from_rpy",
    "orientation_vector_from_matrix",
    "poses_from_matrices",
    "project_to_rotation",
    "rotation_angle",
    "rpy_from_matrix",
]
