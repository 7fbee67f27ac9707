"""Viam module: chessboard/ChArUco pose trackers, hand-eye and camera calibration services.

Run by viam-server as `python -m handeye.viam SOCKET_PATH` (see `docs/viam.md`). Importing
`handeye.viam.service` registers the four models with the Viam SDK; this package itself
only exposes the attribute parsers and the unit converters, so it has no import-time
registration side effects.

Models (namespace `handeye`, family `calibration`): `chessboard` and `charuco`
(`rdk:component:pose_tracker`), `hand_eye_calibration` and `camera_calibration`
(`rdk:service:generic`). Attributes, commands and replies keep the viam-labs/opencv
module's names, so a configuration moves over by changing only the model names.
"""

from handeye.viam.config import (
    AdapterConfig,
    CameraCalibrationConfig,
    CharucoConfig,
    ChessboardConfig,
    HandEyeConfig,
    PoseSelection,
)
from handeye.viam.convert import pose_from_viam, pose_to_viam

__all__ = [
    "AdapterConfig",
    "CameraCalibrationConfig",
    "CharucoConfig",
    "ChessboardConfig",
    "HandEyeConfig",
    "PoseSelection",
    "pose_from_viam",
    "pose_to_viam",
]
