"""Calibration: the one data path from a data set to a trusted result.

`calibrate_dataset(dataset, options)` (`run.py`) runs prepare -> fit -> assess; the options
(`options.py`) are what every front end builds; `Calibration` (`result.py`) is the frozen result.
"""

from handeye.calibration.assess import RECOMMENDED_FRAMES, assess, chain_reprojection_px
from handeye.calibration.fit import POSE_ONLY_CAMERA, Fit, fit_prepared
from handeye.calibration.options import (
    ALL_METHODS,
    DEFAULT_OPTIONS,
    DEFAULT_SOLVER,
    MIN_FRAMES,
    CalibrationOptions,
    NotEnoughFramesError,
    Solver,
    parse_method,
    require_frames,
)
from handeye.calibration.result import Calibration
from handeye.calibration.run import calibrate_dataset, calibrate_prepared

__all__ = [
    "ALL_METHODS",
    "DEFAULT_OPTIONS",
    "DEFAULT_SOLVER",
    "MIN_FRAMES",
    "POSE_ONLY_CAMERA",
    "RECOMMENDED_FRAMES",
    "Calibration",
    "CalibrationOptions",
    "Fit",
    "NotEnoughFramesError",
    "Solver",
    "assess",
    "calibrate_dataset",
    "calibrate_prepared",
    "chain_reprojection_px",
    "fit_prepared",
    "parse_method",
    "require_frames",
]
