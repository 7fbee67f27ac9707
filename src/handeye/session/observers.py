"""What the capture engine observes at each stop: an image of the target, or a tracked pose.

One protocol, `Observer`, two implementations:

- `ImageObserver(camera, target)`: captures an image, detects the target and checks that
  enough corners were found; kept frames store the image (the data set can be re-solved
  from the pixels, intrinsics calibrated, corners refined);
- `PoseObserver(tracker)`: asks a pose tracker (a Viam pose tracker of another module, a TF
  frame published by a tag detector) for `camera_T_target`; kept frames store that pose.

`observe()` raises `CaptureError` for a failure worth retrying (a dropped frame, a USB
drop-out; the engine retries `camera_retries` times) and `TargetNotFoundError` when the
target is not seen (the stop is skipped at once).

Conventions:
    `camera_T_target` is the target pose in the camera frame, metres. Images are 8-bit grey
    (H, W) or BGR (H, W, 3).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

import numpy as np

from handeye._types import Image
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.session.devices import Camera, CaptureError
from handeye.targets import Target


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Observation:
    """What one stop saw: exactly one of an image or a tracked target pose.

    Attributes:
        image: The 8-bit image (the engine writes it as the frame's PNG).
        camera_T_target: The target pose in the camera frame, metres.
        meta: Extra JSON-able facts stored in the frame's `meta` (e.g. a tracker's pose
            recorded beside an image).
    """

    image: Image | None = None
    camera_T_target: Pose | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if (self.image is None) == (self.camera_T_target is None):
            msg = "observation: expected exactly one of image or camera_T_target"
            raise InvalidInputError(msg)
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))


@runtime_checkable
class Observer(Protocol):
    """What the engine observes with at each stop."""

    @property
    def target(self) -> Target | None:
        """The calibration target stored in the data set (None: tracked poses only)."""
        ...

    def intrinsics(self) -> CameraModel | None:
        """The camera model stored with the first kept frame (None: calibrate or pose-only)."""
        ...

    def observe(self) -> Observation:
        """Observe once.

        Raises:
            CaptureError: If this try failed and a retry may succeed.
            TargetNotFoundError: If the target is not seen (the stop is skipped).
        """
        ...


@runtime_checkable
class Tracker(Protocol):
    """A pose tracker: the target pose in the camera frame, now."""

    def camera_T_target(self) -> Pose:
        """Return the tracked target pose, metres.

        Raises:
            CaptureError: If the tracker failed and a retry may succeed.
            TargetNotFoundError: If it does not see (exactly one) target.
        """
        ...


def checked_image(image: Any) -> Image:
    """Return `image` as an array if it is an 8-bit (H, W) or (H, W, 3) image.

    Raises:
        CaptureError: If it is not (a camera delivering garbage is a failed capture).
    """
    array = np.asarray(image)
    ok_shape = array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (1, 3))
    if array.dtype != np.uint8 or not ok_shape or array.size == 0:
        msg = (
            f"camera: expected an 8-bit image of shape (H, W) or (H, W, 3), got dtype "
            f"{array.dtype} shape {array.shape}"
        )
        raise CaptureError(msg)
    return array


class ImageObserver:
    """Images from a camera, each checked for the target before it is kept.

    Args:
        camera: The camera (see `handeye.session.Camera`).
        target: The target to detect.
    """

    def __init__(self, camera: Camera, target: Target) -> None:
        if not isinstance(target, Target):
            msg = f"image observer: expected target a Target, got {type(target).__name__}"
            raise InvalidInputError(msg)
        self.camera = camera
        self._target = target

    @property
    def target(self) -> Target:
        """The target detected in every image."""
        return self._target

    def intrinsics(self) -> CameraModel | None:
        """The camera's intrinsics (None: calibrated from the images later).

        Raises:
            InvalidInputError: If the camera reports something other than a CameraModel.
        """
        model = self.camera.intrinsics()
        if model is not None and not isinstance(model, CameraModel):
            msg = f"camera.intrinsics(): expected a CameraModel or None, got {type(model).__name__}"
            raise InvalidInputError(msg)
        return model

    def observe(self) -> Observation:
        """Capture an image and check that the target is in it.

        Raises:
            CaptureError: If the capture failed.
            TargetNotFoundError: If the target is not found or too few corners are.
        """
        image = checked_image(self.camera.capture())
        target = self._target
        detection = target.detect(image)
        if len(detection) < target.min_corners:
            msg = f"only {len(detection)} corners found, need >= {target.min_corners}"
            raise TargetNotFoundError(msg)
        return Observation(image=image)

    def __repr__(self) -> str:
        return f"ImageObserver({self.camera!r}, {self._target.describe()})"


class PoseObserver:
    """Target poses from a pose tracker (frames store `camera_T_target`, no image).

    Args:
        tracker: The tracker (see `Tracker`).
    """

    def __init__(self, tracker: Tracker) -> None:
        self.tracker = tracker

    @property
    def target(self) -> None:
        """No target: the data set holds tracked poses only."""
        return None

    def intrinsics(self) -> None:
        """No intrinsics: the frames carry poses, not pixels."""
        return None

    def observe(self) -> Observation:
        """Ask the tracker for the target pose.

        Raises:
            CaptureError: If the tracker failed.
            TargetNotFoundError: If it sees no (or more than one) target.
        """
        return Observation(camera_T_target=self.tracker.camera_T_target())

    def __repr__(self) -> str:
        return f"PoseObserver({self.tracker!r})"


__all__ = [
    "ImageObserver",
    "Observation",
    "Observer",
    "PoseObserver",
    "Tracker",
    "checked_image",
]
