"""handeye: hand-eye calibration for robot arms with cameras."""

import logging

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

__version__ = "0.1.0"

_LAZY = {
    "CameraModel": "handeye.camera",
    "FramedPose": "handeye.geometry",
    "Pose": "handeye.geometry",
    "calibrate": "handeye.api",
    "compare_methods": "handeye.api",
    "rotation_variety": "handeye.api",
    "Calibration": "handeye.calibration",
    "Setup": "handeye.setup",
}


def __getattr__(name: str) -> object:
    """Import the facade and the value types lazily so that `import handeye` stays light.

    (The command line starts with it: `handeye --help` must not load OpenCV or SciPy.)
    """
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    msg = f"module 'handeye' has no attribute {name!r}"
    raise AttributeError(msg)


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
