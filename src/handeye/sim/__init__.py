"""Simulator: robot arms (`handeye.kinematics`), noise models, rendered camera images, cells.

Use it to test a calibration end to end without hardware: `make_sim_scene` builds a robot,
a camera that renders the target from the robot's true pose, and the ground truth.
"""

from handeye.sim.noise import ImageNoise, RobotNoise
from handeye.sim.render import camera_rays, render_target
from handeye.sim.robot import SimRobot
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
    "CaptureFailedError",
    "ImageNoise",
    "RobotNoise",
    "SimCamera",
    "SimRobot",
    "SimScene",
    "camera_rays",
    "default_camera",
    "make_sim_scene",
    "render_target",
    "sample_views",
    "target_outline",
]
