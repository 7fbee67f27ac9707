"""Rigid transforms and rotation conversions."""

from handeye.geometry.frames import BASE, CAMERA, FLANGE, TARGET, WORLD
from handeye.geometry.pose import FramedPose, Pose, poses_from_matrices, rotation_angle
from handeye.geometry.rotations import (
    chordal_mean,
    matrices_from_quats_xyzw,
    matrix_from_orientation_vector,
    matrix_from_quat_xyzw,
    matrix_from_rotvec,
    matrix_from_rpy,
    orientation_vector_from_matrix,
    project_to_rotation,
    quat_xyzw_from_matrix,
    quats_xyzw_from_matrices,
    rotvec_from_matrix,
    rotvecs_from_matrices,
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
    "matrices_from_quats_xyzw",
    "matrix_from_orientation_vector",
    "matrix_from_quat_xyzw",
    "matrix_from_rotvec",
    "matrix_from_rpy",
    "orientation_vector_from_matrix",
    "poses_from_matrices",
    "project_to_rotation",
    "quat_xyzw_from_matrix",
    "quats_xyzw_from_matrices",
    "rotation_angle",
    "rotvec_from_matrix",
    "rotvecs_from_matrices",
    "rpy_from_matrix",
]
