"""The Viam module viam-server runs (`python -m handeye.viam SOCKET_PATH`).

`service` holds the four model classes and registers them with the SDK when imported (this
package does not import it); `tracker`, `hand_eye` and `camcal` their behaviour; `config`
the attribute parsing shared by `validate_config` and the constructors (and by
`handeye calibrate --viam`, which takes the same attributes); `run` one `run_calibration`.
"""

from handeye.viam.module.config import (
    AdapterConfig,
    CameraCalibrationConfig,
    CharucoConfig,
    ChessboardConfig,
    HandEyeConfig,
    PoseSelection,
    TrackerConfig,
)

__all__ = [
    "AdapterConfig",
    "CameraCalibrationConfig",
    "CharucoConfig",
    "ChessboardConfig",
    "HandEyeConfig",
    "PoseSelection",
    "TrackerConfig",
]
