"""Simulator: robot arms (UR5e, UR10e, Panda), noise models, rendered camera images, cells.

Use it to test a calibration end to end without hardware: `make_sim_scene` builds a robot,
a camera that renders the target from the robot's true pose, and the ground truth.
"""

from handeye.sim.kinematics import (
    DHConvention,
    IKSolution,
    RobotModel,
    UnreachablePoseError,
    UnreachableReason,
    solve_ik,
)
from handeye.sim.noise import ImageNoise, RobotNoise
from handeye.sim.render import camera_rays, render_target
from handeye.sim.robot import SimRobot
from handeye.sim.robots import PANDA, UR5E, UR10E, RobotName, robot_model
from handeye.sim.scene import (
    CaptureFailedError,
    SimCamera,
    SimScene,
    default_camera,
    make_sim_scene,
    sample_views,
    target_outline,
)

__all__ = [
    "PANDA",
    "UR5E",
    "UR10E",
    "CaptureFailedError",
    "DHConvention",
    "IKSolution",
    "ImageNoise",
    "RobotModel",
    "RobotName",
    "RobotNoise",
    "SimCamera",
    "SimRobot",
    "SimScene",
    "UnreachablePoseError",
    "UnreachableReason",
    "camera_rays",
    "default_camera",
    "make_sim_scene",
    "render_target",
    "robot_model",
    "sample_views",
    "solve_ik",
    "target_outline",
]
