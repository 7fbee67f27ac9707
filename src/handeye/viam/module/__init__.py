"""The Viam module viam-server runs (`python -m handeye.viam SOCKET_PATH`).

`service` holds the four model classes and registers them with the SDK when imported (this
package does not import it); `tracker`, `hand_eye` and `camcal` their behaviour; `config`
(trackers, camera calibration) and `hand_eye_config` the attribute parsing shared by
`validate_config` and the constructors (and by `handeye calibrate --viam`, which takes the
same attributes; the models' configurations are re-exported by `handeye.viam`); `run` one
`run_calibration`.
"""

from handeye.viam.module.config import TrackerConfig
from handeye.viam.module.hand_eye_config import (
    SESSION_BACKEND,
    attributes_from_session_meta,
    session_meta,
)

__all__ = ["SESSION_BACKEND", "TrackerConfig", "attributes_from_session_meta", "session_meta"]
