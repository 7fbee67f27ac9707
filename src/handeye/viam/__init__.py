"""Viam: the module viam-server runs, and the workstation's client of a Viam machine.

- `handeye.viam.module`: what viam-server runs as `python -m handeye.viam SOCKET_PATH` (see
  `docs/viam.md`): the chessboard/ChArUco pose trackers, the hand-eye and camera calibration
  services (`module.service` registers them with the SDK when imported), their attribute
  parsing (`module.config`, `module.hand_eye_config`) and one `run_calibration`
  (`module.run`).
- `handeye.viam.client`: the workstation side: the connection (`client.connection`), the
  `handeye calibrate --viam` backend (`client.backend`) and the touch test (`client.touch`).
- Shared by both: `cell` (a Viam machine as a capture backend), `devices` (the capture
  engine's Robot / observers over Viam resources),
  `camera` (images and intrinsics from a Viam camera, also used by
  `handeye capture-intrinsics`) and `convert` (SDK types <-> core; plain dicts are converted
  in `handeye.io.viam`).

Models (namespace `handeye`, family `calibration`): `chessboard` and `charuco`
(`rdk:component:pose_tracker`), `hand_eye_calibration` and `camera_calibration`
(`rdk:service:generic`). Attributes, commands and replies keep the viam-labs/opencv
module's names, so a configuration moves over by changing only the model names. This package
itself only exposes the attribute parsers and the pose converters, so it has no import-time
registration side effects.
"""

from handeye.viam.convert import pose_from_viam, pose_to_viam
from handeye.viam.module.config import (
    AdapterConfig,
    CameraCalibrationConfig,
    CharucoConfig,
    ChessboardConfig,
)
from handeye.viam.module.hand_eye_config import HandEyeConfig, PoseSelection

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
