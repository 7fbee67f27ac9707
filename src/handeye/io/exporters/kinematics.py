"""`--format urdf-calibration`: the calibrated arm as URDF joint origins.

A URDF describes a serial arm by one fixed origin per joint (`<origin xyz rpy>`, the transform
from the parent link to the joint frame, whose z is the axis) followed by the joint's rotation.
The calibrated DH table (`robot_calibration.dh` in the result JSON) regroups exactly into such
origins, because a rotation about z commutes with a translation along z and with the joint's
zero offset:

- standard DH (`Rz(q_i + o_i) Tz(d_i) Tx(a_i) Rx(alpha_i)` per link): origin of joint i is
  `Tx(a_{i-1}) Rx(alpha_{i-1}) Tz(d_i) Rz(o_i)` (nothing before the first joint), and the
  flange follows joint n at `Tx(a_n) Rx(alpha_n) flange`. This is the grouping of Universal
  Robots' `ur_description` calibration files (`kinematics: shoulder / upper_arm / forearm /
  wrist_1 / wrist_2 / wrist_3`, each `x y z roll pitch yaw`), which `ur_calibration` writes
  from the controller's own calibration; a UR arm gets those names so the file drops in as
  `kinematics_params`.
- modified DH (`Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(q_i + o_i) Tz(d_i)`, Franka): origin of joint
  i is `Rx(alpha) Tx(a) Tz(d_i) Rz(o_i)` with the table's row i, and the flange follows at the
  fixed `flange` transform.

Units: metres and radians; rpy is URDF's fixed-axis roll, pitch, yaw.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose, rpy_from_matrix
from handeye.kinematics.arm import ArmModel, DHConvention
from handeye.kinematics.description import RobotDescription

UR_JOINT_NAMES = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
"""The joint origins of a `ur_description` calibration file, in chain order."""


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _t(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    out = np.eye(4)
    out[0, 3], out[2, 3] = x, z
    return out


def joint_origins(model: ArmModel) -> tuple[list[Pose], Pose]:
    """Each joint's URDF origin (parent link to joint frame) and the flange after the last.

    `flange_pose(q)` equals the product of `origin_i Rz(q_i)` followed by the flange.
    """
    n = model.n_joints
    a, d, alpha, o = model.a_m, model.d_m, model.alpha_rad, model.theta_offset_rad
    origins: list[Pose] = []
    if model.convention is DHConvention.STANDARD:
        for i in range(n):
            before = np.eye(4) if i == 0 else _t(x=float(a[i - 1])) @ _rx(float(alpha[i - 1]))
            origins.append(Pose.from_matrix(before @ _t(z=float(d[i])) @ _rz(float(o[i]))))
        last = _t(x=float(a[-1])) @ _rx(float(alpha[-1])) @ model.flange.as_matrix()
        return origins, Pose.from_matrix(last)
    for i in range(n):
        m = _rx(float(alpha[i])) @ _t(x=float(a[i])) @ _t(z=float(d[i])) @ _rz(float(o[i]))
        origins.append(Pose.from_matrix(m))
    return origins, model.flange


def calibrated_arm(robot_calibration: Mapping[str, Any], *, where: str) -> ArmModel:
    """The calibrated arm of a result JSON's `robot_calibration` (its `dh` table).

    Raises:
        InvalidInputError: If the object has no valid `dh` table.
    """
    if not isinstance(robot_calibration, Mapping) or "dh" not in robot_calibration:
        msg = f"{where}: expected an object with the calibrated 'dh' table, got {robot_calibration!r:.60}"
        raise InvalidInputError(msg)
    with prefixed_errors(where, catch=(TypeError, ValueError)):
        flange = robot_calibration.get("flange")
        return RobotDescription(
            dh=robot_calibration["dh"],
            convention=DHConvention(robot_calibration.get("convention", "standard")),
            flange=None if flange is None else Pose.from_matrix(np.asarray(flange, dtype=float)),
        ).arm()


def corrected_poses(
    robot_calibration: Mapping[str, Any] | None,
    nominal: ArmModel | None,
    base_T_flange: Sequence[Pose],
    joints_rad: Sequence[Sequence[float] | None],
) -> tuple[Pose, ...]:
    """Reported flange poses moved to where a result's calibrated arm puts them.

    `robot_calibration` is a result JSON's block (None or no corrections: the poses as they
    are); `nominal` the data set's arm; frames without joints keep their reported pose.

    Raises:
        InvalidInputError: If the block has no valid `dh` table.
    """
    poses = tuple(base_T_flange)
    if not robot_calibration or not robot_calibration.get("parameters") or nominal is None:
        return poses
    if not joints_rad:
        return poses
    arm = calibrated_arm(robot_calibration, where="result: robot_calibration")
    return tuple(
        pose if q is None else arm.flange_pose(q) @ (nominal.flange_pose(q).inverse() @ pose)
        for pose, q in zip(poses, joints_rad, strict=True)
    )


def _number(value: float) -> str:
    text = f"{value:.12g}"
    return "0" if text in ("-0", "0") else text


def kinematics_yaml(model: ArmModel, *, model_name: str, source: str) -> str:
    """The calibrated arm as a `kinematics:` YAML of joint origins (module docstring).

    A UR arm (`model_name` "ur3e", "ur5e", ...) gets `ur_description`'s joint names, any
    other arm `joint1` ... and `flange`.
    """
    origins, flange = joint_origins(model)
    is_ur = model_name.startswith("ur") and model.n_joints == len(UR_JOINT_NAMES)
    names = list(UR_JOINT_NAMES) if is_ur else [f"joint{i + 1}" for i in range(model.n_joints)]
    entries = list(zip(names, origins, strict=True))
    if not is_ur:
        entries.append(("flange", flange))
    lines = [
        f"# Calibrated kinematics of the {model_name} arm from {source} (handeye).",
        "# Joint origins: parent link to joint frame, metres and radians (URDF xyz, rpy).",
    ]
    if is_ur:
        lines.append("# ur_description calibration format: pass as kinematics_params.")
    lines.append("kinematics:")
    digest = hashlib.sha256()
    for name, pose in entries:
        x, y, z = (float(v) for v in pose.translation)
        roll, pitch, yaw = (float(v) for v in rpy_from_matrix(pose.rotation))
        lines.append(f"  {name}:")
        for key, value in (
            ("x", x),
            ("y", y),
            ("z", z),
            ("roll", roll),
            ("pitch", pitch),
            ("yaw", yaw),
        ):
            lines.append(f"    {key}: {_number(value)}")
            digest.update(f"{name}.{key}={_number(value)};".encode())
    if is_ur:
        lines.append(f"  hash: calib_handeye_{digest.hexdigest()[:16]}")
    return "\n".join(lines) + "\n"


__all__ = [
    "UR_JOINT_NAMES",
    "calibrated_arm",
    "corrected_poses",
    "joint_origins",
    "kinematics_yaml",
]
