"""Result documents (`handeye.result/1`) and exports: URDF origin, Viam frame, plain JSON.

Conventions:
    Result documents store 4x4 matrices in metres. Exports convert to the units of their
    consumer: URDF uses metres and fixed-axis XYZ roll/pitch/yaw in radians; a Viam frame
    (`handeye.io.viam.viam_frame`) uses millimetres and an orientation vector in degrees.

    Optical to body: ROS camera drivers publish an optical frame (z forward, x right, y down)
    rotated from the camera body frame (x forward, y left, z up) by
    body_R_optical = Rz(-pi/2) @ Rx(-pi/2) (URDF rpy (-pi/2, 0, -pi/2)). `--optical-to-body`
    reports parent_T_body = parent_T_optical @ inv(body_T_optical), translation unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from handeye.geometry import (
    Pose,
    matrix_from_rpy,
    rpy_from_matrix,
)
from handeye.io.results import pose_to_list

BODY_R_OPTICAL = matrix_from_rpy([-math.pi / 2, 0.0, -math.pi / 2])


def optical_to_body(parent_T_optical: Pose) -> Pose:
    """Re-express a camera pose from its optical frame to its body frame (module docstring)."""
    return parent_T_optical @ Pose(BODY_R_OPTICAL, np.zeros(3)).inverse()


def _fixed6(value: float) -> str:
    """Six decimals, without the sign of a value that rounds to zero (no "-0.000000")."""
    text = f"{float(value):.6f}"
    return text[1:] if text == "-0.000000" else text


def urdf_origin(pose: Pose) -> str:
    """Return the URDF `<origin xyz=".." rpy=".."/>` tag for a pose (metres, radians)."""
    xyz = " ".join(_fixed6(v) for v in pose.translation)
    rpy = " ".join(_fixed6(v) for v in rpy_from_matrix(pose.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}" />'


def urdf_joint(pose: Pose, *, parent_link: str, child_link: str, name: str) -> str:
    """Return a fixed URDF joint with the pose as its origin."""
    return "\n".join(
        [
            f'<joint name="{name}" type="fixed">',
            f'  <parent link="{parent_link}"/>',
            f'  <child link="{child_link}"/>',
            f"  {urdf_origin(pose)}",
            "</joint>",
        ]
    )


def pose_json(pose: Pose) -> dict[str, Any]:
    """Return a pose as plain JSON with units in the keys."""
    return {
        "translation_m": [float(v) for v in pose.translation],
        "quat_wxyz": [float(v) for v in pose.quat_wxyz],
        "rotvec_rad": [float(v) for v in pose.rotvec],
        "matrix": pose_to_list(pose),
    }


__all__ = [
    "BODY_R_OPTICAL",
    "optical_to_body",
    "pose_json",
    "urdf_joint",
    "urdf_origin",
]
