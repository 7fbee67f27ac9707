"""Robot arm kinematics in the core: DH models, forward kinematics, Jacobian, inverse kinematics.

The estimator needs the arm's model to calibrate its kinematics from joint positions; the
simulator (`handeye.sim`) drives the same models. Built-in arms: `arm_model("ur5e")` etc.
"""

from handeye.kinematics.arm import (
    ArmModel,
    DHConvention,
    IKSolution,
    UnreachablePoseError,
    UnreachableReason,
    solve_ik,
)
from handeye.kinematics.description import RobotDescription, robot_from_dict
from handeye.kinematics.models import PANDA, UR3E, UR5E, UR10E, UR16E, ArmName, arm_model

__all__ = [
    "PANDA",
    "UR3E",
    "UR5E",
    "UR10E",
    "UR16E",
    "ArmModel",
    "ArmName",
    "DHConvention",
    "IKSolution",
    "RobotDescription",
    "UnreachablePoseError",
    "UnreachableReason",
    "arm_model",
    "robot_from_dict",
    "solve_ik",
]
