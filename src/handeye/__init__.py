"""handeye: hand-eye calibration for robot arms with cameras."""

import logging

from handeye.camera import CameraModel
from handeye.errors import (
    ConfigError,
    DegenerateMotionError,
    FrameMismatchError,
    HandEyeError,
    InvalidInputError,
    SolverError,
    TargetNotFoundError,
)
from handeye.geometry import FramedPose, Pose

logging.getLogger(__name__).addHandler(logging.NullHandler())

__version__ = "0.1.0"

__all__ = [
    "CameraModel",
    "ConfigError",
    "DegenerateMotionError",
    "FrameMismatchError",
    "FramedPose",
    "HandEyeError",
    "InvalidInputError",
    "Pose",
    "SolverError",
    "TargetNotFoundError",
    "__version__",
]
