"""The camera: its pinhole model with distortion, and its calibration from target views.

- `model.py`: `CameraModel` (intrinsics at one image size, projection);
- `intrinsics.py`: `calibrate_intrinsics` and the view selection every front end shares
  (`handeye.camera.intrinsics`; not imported here, it needs the targets).
"""

from handeye.camera.model import CameraModel

__all__ = ["CameraModel"]
