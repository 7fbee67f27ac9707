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

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import (
    Pose,
    matrix_from_rpy,
    rpy_from_matrix,
)
from handeye.setup import Setup

RESULT_FORMAT = "handeye.result/1"
BODY_R_OPTICAL = matrix_from_rpy([-math.pi / 2, 0.0, -math.pi / 2])


@dataclass(frozen=True, slots=True, kw_only=True)
class ResultDocument:
    """The parts of a result document that exports need."""

    setup: Setup
    mount: Pose
    target_pose: Pose | None
    solver: str
    method: str | None
    camera: CameraModel | None
    raw: Mapping[str, Any]


def pose_to_list(pose: Pose) -> list[list[float]]:
    """Serialise a pose as a nested 4x4 list (metres)."""
    return [[float(v) for v in row] for row in pose.as_matrix()]


def _pose_at(data: Mapping[str, Any], key: str, where: str) -> Pose:
    with prefixed_errors(f"{where}.{key}"):
        return Pose.from_matrix(data[key])


def parse_result(data: Mapping[str, Any], *, where: str = "result") -> ResultDocument:
    """Parse a `handeye.result/1` document.

    Raises:
        InvalidInputError: If the format tag, setup or mount is missing or malformed.
    """
    data = checked_mapping(data, where=where, expected="a JSON object")
    if data.get("format") != RESULT_FORMAT:
        msg = f"{where}.format: expected '{RESULT_FORMAT}', got {data.get('format')!r}"
        raise InvalidInputError(msg)
    setup = Setup.parse(data.get("setup", ""), where=f"{where}.setup")
    if setup.mount_name not in data:
        msg = f"{where}.{setup.mount_name}: missing (required for a {setup.value} result)"
        raise InvalidInputError(msg)
    mount = _pose_at(data, setup.mount_name, where)
    target = None
    if data.get(setup.target_name) is not None:
        target = _pose_at(data, setup.target_name, where)
    camera = None
    if data.get("camera") is not None:
        camera = CameraModel.from_dict(data["camera"], where=f"{where}.camera")
    return ResultDocument(
        setup=setup,
        mount=mount,
        target_pose=target,
        solver=str(data.get("solver", "")),
        method=None if data.get("method") is None else str(data.get("method")),
        camera=camera,
        raw=data,
    )


def load_result(path: str | Path) -> ResultDocument:
    """Read a result JSON file.

    Raises:
        InvalidInputError: If the file is missing, not JSON, or not a result document.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        msg = f"result file '{p}': not found"
        raise InvalidInputError(msg) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        msg = f"result file '{p}': invalid JSON at line {err.lineno} column {err.colno}: {err.msg}"
        raise InvalidInputError(msg) from None
    return parse_result(data, where=f"result file '{p}'")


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
    "RESULT_FORMAT",
    "ResultDocument",
    "load_result",
    "optical_to_body",
    "parse_result",
    "pose_json",
    "pose_to_list",
    "urdf_joint",
    "urdf_origin",
]
