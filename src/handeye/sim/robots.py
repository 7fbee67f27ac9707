"""Published kinematic models: UR5e, UR10e (standard DH) and Franka Panda (modified DH).

Sources: Universal Robots' "DH parameters for calculations of kinematics and dynamics" table
for the e-Series (UR5e: d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996 m;
UR10e: d1 0.1807, a2 -0.6127, a3 -0.57155, d4 0.17415, d5 0.11985, d6 0.11655 m; alpha
(pi/2, 0, 0, pi/2, -pi/2, 0); every joint +-2 pi), and Franka Emika's "Robot and interface
specifications" (modified DH; flange 0.107 m beyond joint 7; joint limits as published).
The UR flange is the DH frame 6 (`tool0`); the Panda flange is Franka's frame F (without the
hand's -45 degree mounting).
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.sim.kinematics import DHConvention, RobotModel

_HALF_PI = np.pi / 2.0
_UR_ALPHA = (_HALF_PI, 0.0, 0.0, _HALF_PI, -_HALF_PI, 0.0)
_UR_LIMIT = 2.0 * np.pi
_UR_HOME = (0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)

UR5E = RobotModel(
    name="ur5e",
    convention=DHConvention.STANDARD,
    a_m=np.array((0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)),
    d_m=np.array((0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)),
    alpha_rad=np.array(_UR_ALPHA),
    theta_offset_rad=np.array((0.0,) * 6),
    joint_lower_rad=np.array((-_UR_LIMIT,) * 6),
    joint_upper_rad=np.array((_UR_LIMIT,) * 6),
    home_rad=np.array(_UR_HOME),
)
"""Universal Robots UR5e."""

UR10E = RobotModel(
    name="ur10e",
    convention=DHConvention.STANDARD,
    a_m=np.array((0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0)),
    d_m=np.array((0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655)),
    alpha_rad=np.array(_UR_ALPHA),
    theta_offset_rad=np.array((0.0,) * 6),
    joint_lower_rad=np.array((-_UR_LIMIT,) * 6),
    joint_upper_rad=np.array((_UR_LIMIT,) * 6),
    home_rad=np.array(_UR_HOME),
)
"""Universal Robots UR10e."""

PANDA = RobotModel(
    name="panda",
    convention=DHConvention.MODIFIED,
    a_m=np.array((0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)),
    d_m=np.array((0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)),
    alpha_rad=np.array((0.0, -_HALF_PI, _HALF_PI, _HALF_PI, -_HALF_PI, _HALF_PI, _HALF_PI)),
    theta_offset_rad=np.array((0.0,) * 7),
    joint_lower_rad=np.array((-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)),
    joint_upper_rad=np.array((2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)),
    home_rad=np.array((0.0, -np.pi / 4.0, 0.0, -3.0 * np.pi / 4.0, 0.0, _HALF_PI, np.pi / 4.0)),
    flange=Pose(np.eye(3), np.array([0.0, 0.0, 0.107])),
)
"""Franka Emika Panda (frame F, the flange)."""


class RobotName(str, Enum):
    """The built-in arm models."""

    UR5E = "ur5e"
    UR10E = "ur10e"
    PANDA = "panda"


_MODELS = {RobotName.UR5E: UR5E, RobotName.UR10E: UR10E, RobotName.PANDA: PANDA}


def robot_model(name: str | RobotName) -> RobotModel:
    """Return a built-in model by name ('ur5e', 'ur10e', 'panda').

    Raises:
        InvalidInputError: If the name is unknown.
    """
    try:
        key = RobotName(name)
    except ValueError:
        choices = ", ".join(repr(n.value) for n in RobotName)
        msg = f"robot: expected one of {choices}, got {name!r}"
        raise InvalidInputError(msg) from None
    return _MODELS[key]


__all__ = ["PANDA", "UR5E", "UR10E", "RobotName", "robot_model"]
