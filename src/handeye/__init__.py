"""handeye: hand-eye calibration for robot arms with cameras."""

import logging
import sys

from handeye._lazy import MovedModules, lazy_attribute
from handeye.errors import (
    ConfigError,
    DegenerateMotionError,
    FrameMismatchError,
    HandEyeError,
    InvalidInputError,
    SolverError,
    TargetNotFoundError,
)

logging.getLogger(__name__).addHandler(logging.NullHandler())

if not any(isinstance(f, MovedModules) for f in sys.meta_path):  # old import paths, one release
    sys.meta_path.append(MovedModules())

__version__ = "0.1.0"

_LAZY = {
    "CameraModel": "handeye.camera",
    "FramedPose": "handeye.geometry",
    "Pose": "handeye.geometry",
    "calibrate": "handeye.api",
    "compare_methods": "handeye.api",
    "rotation_variety": "handeye.api",
    "Calibration": "handeye.calibration",
    "Setup": "handeye.choices",
}


def __getattr__(name: str) -> object:
    """The facade and value types, imported on first use (`handeye --help` loads no OpenCV)."""
    return lazy_attribute(__name__, _LAZY, name)


__all__ = [
    "Calibration",
    "CameraModel",
    "ConfigError",
    "DegenerateMotionError",
    "FrameMismatchError",
    "FramedPose",
    "HandEyeError",
    "InvalidInputError",
    "Pose",
    "Setup",
    "SolverError",
    "TargetNotFoundError",
    "__version__",
    "calibrate",
    "compare_methods",
    "rotation_variety",
]
