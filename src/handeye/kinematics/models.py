"""Published kinematic models: the UR e-Series (standard DH) and Franka Panda (modified DH).

Sources: Universal Robots' "DH parameters for calculations of kinematics and dynamics" table
for the e-Series (UR3e: d1 0.15185, a2 -0.24355, a3 -0.2132, d4 0.13105, d5 0.08535, d6 0.0921 m;
UR5e: d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996 m;
UR10e: d1 0.1807, a2 -0.6127, a3 -0.57155, d4 0.17415, d5 0.11985, d6 0.11655 m;
UR16e: d1 0.1807, a2 -0.4784, a3 -0.36, d4 0.17415, d5 0.11985, d6 0.11655 m; alpha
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
from handeye.kinematics.arm import ArmModel, DHConvention

_HALF_PI = np.pi / 2.0
_UR_ALPHA = (_HALF_PI, 0.0, 0.0, _HALF_PI, -_HALF_PI, 0.0)
_UR_LIMIT = 2.0 * np.pi
_UR_HOME = (0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)


def _ur(name: str, d1: float, a2: float, a3: float, d4: float, d5: float, d6: float) -> ArmModel:
    return ArmModel(
        name=name,
        convention=DHConvention.STANDARD,
        a_m=np.array((0.0, a2, a3, 0.0, 0.0, 0.0)),
        d_m=np.array((d1, 0.0, 0.0, d4, d5, d6)),
        alpha_rad=np.array(_UR_ALPHA),
        theta_offset_rad=np.array((0.0,) * 6),
        joint_lower_rad=np.array((-_UR_LIMIT,) * 6),
        joint_upper_rad=np.array((_UR_LIMIT,) * 6),
        home_rad=np.array(_UR_HOME),
    )


UR3E = _ur("ur3e", 0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921)
"""Universal Robots UR3e."""

UR5E = _ur("ur5e", 0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996)
"""Universal Robots UR5e."""

UR10E = _ur("ur10e", 0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655)
"""Universal Robots UR10e."""

UR16E = _ur("ur16e", 0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655)
"""Universal Robots UR16e."""

PANDA = ArmModel(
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


class ArmName(str, Enum):
    """The built-in arm models."""

    UR3E = "ur3e"
    UR5E = "ur5e"
    UR10E = "ur10e"
    UR16E = "ur16e"
    PANDA = "panda"


_MODELS = {
    ArmName.UR3E: UR3E,
    ArmName.UR5E: UR5E,
    ArmName.UR10E: UR10E,
    ArmName.UR16E: UR16E,
    ArmName.PANDA: PANDA,
}


def arm_model(name: str | ArmName) -> ArmModel:
    """Return a built-in model by name ('ur3e', 'ur5e', 'ur10e', 'ur16e', 'panda').

    Raises:
        InvalidInputError: If the name is unknown.
    """
    try:
        key = ArmName(name)
    except ValueError:
        choices = ", ".join(repr(n.value) for n in ArmName)
        msg = f"robot: expected one of {choices}, got {name!r}"
        raise InvalidInputError(msg) from None
    return _MODELS[key]


__all__ = ["PANDA", "UR3E", "UR5E", "UR10E", "UR16E", "ArmName", "arm_model"]
