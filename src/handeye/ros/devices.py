"""The capture engine's protocols over ROS sources: TF and joint states, tags, image topics.

`RosRobot` reports the arm as TF (`base -> flange`) and `joint_states` give it, and never
moves it (the capture node's plan is the operator's key presses); `TfTracker` is a tag
detector's TF as a session `Tracker`; `TopicCamera` an image topic as a session `Camera`;
`TrackedImageObserver` images checked for the target with the tracker's pose kept beside.

Conventions:
    `lookup(parent, child)` returns `parent_T_child`. Joint positions in radians.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handeye.camera import CameraModel
from handeye.errors import TargetNotFoundError
from handeye.geometry import Pose
from handeye.ros.live import CaptureUnavailableError, ImageSource, JointSource, TransformSource
from handeye.session import (
    CaptureError,
    ImageObserver,
    MotionPlanningError,
    Observation,
    RobotStateError,
)
from handeye.targets import Target


class RosRobot:
    """The arm as TF and joint states report it (a session `Robot` that never moves)."""

    def __init__(
        self,
        tf: TransformSource,
        *,
        base_frame: str,
        flange_frame: str,
        joints: JointSource | None,
    ) -> None:
        self.tf = tf
        self.base_frame = base_frame
        self.flange_frame = flange_frame
        self.joints = joints

    def move_to_pose(self, base_T_flange: Pose) -> None:
        """Refuse: the operator moves the arm (the node's plan only holds STAY entries).

        Raises:
            MotionPlanningError: Always.
        """
        msg = "the ROS capture node does not move the arm; move it, then press Enter"
        raise MotionPlanningError(msg)

    def move_to_joints(self, joints_rad: Sequence[float] | NDArray[Any]) -> None:
        """Refuse, as `move_to_pose`.

        Raises:
            MotionPlanningError: Always.
        """
        self.move_to_pose(Pose.identity())

    def flange_pose(self) -> Pose:
        """`base_T_flange` from TF.

        Raises:
            RobotStateError: If TF does not know it.
        """
        try:
            return self.tf.lookup(self.base_frame, self.flange_frame)
        except CaptureUnavailableError as err:
            raise RobotStateError(str(err)) from None

    def joint_positions(self) -> tuple[float, ...] | None:
        """The latest joint state, radians (None without a joint_states topic or message).

        Raises:
            RobotStateError: If the joint state lacks a configured joint.
        """
        if self.joints is None:
            return None
        try:
            return self.joints.joint_positions()
        except CaptureUnavailableError as err:
            raise RobotStateError(str(err)) from None


class TfTracker:
    """A tag detector's TF as a session `Tracker` (`tracker -> target`)."""

    def __init__(self, tf: TransformSource, tracker_frame: str, target_frame: str) -> None:
        self.tf = tf
        self.tracker_frame = tracker_frame
        self.target_frame = target_frame

    def camera_T_target(self) -> Pose:
        """The tracked target pose.

        Raises:
            TargetNotFoundError: If TF has no such transform (the tracker does not see it).
        """
        try:
            return self.tf.lookup(self.tracker_frame, self.target_frame)
        except CaptureUnavailableError as err:
            raise TargetNotFoundError(str(err)) from None


def _eight_bit(image: NDArray[Any]) -> NDArray[Any]:
    """A topic's image as 8-bit grey or BGR (16-bit scaled, alpha dropped)."""
    import cv2

    array = np.asarray(image)
    if array.dtype != np.uint8:
        array = cv2.convertScaleAbs(array, alpha=255.0 / max(float(array.max()), 1.0))
    if array.ndim == 3 and array.shape[2] == 4:
        array = cv2.cvtColor(array, cv2.COLOR_BGRA2BGR)
    return np.asarray(array, dtype=np.uint8)


class TopicCamera:
    """An image topic as a session `Camera`."""

    def __init__(self, images: ImageSource) -> None:
        self.images = images

    def capture(self) -> NDArray[Any]:
        """The latest image.

        Raises:
            CaptureError: If none is available.
        """
        try:
            return _eight_bit(self.images.latest_image())
        except CaptureUnavailableError as err:
            raise CaptureError(str(err)) from None

    def intrinsics(self) -> CameraModel | None:
        """The latest camera_info's intrinsics."""
        return self.images.camera_model()


class TrackedImageObserver:
    """Images checked for the target, with the tracker's pose of it kept in the frame's meta."""

    def __init__(self, images: ImageObserver, tracker: TfTracker) -> None:
        self.images = images
        self.tracker = tracker

    @property
    def target(self) -> Target:
        """The target detected in the images."""
        return self.images.target

    def intrinsics(self) -> CameraModel | None:
        """The camera's intrinsics."""
        return self.images.intrinsics()

    def observe(self) -> Observation:
        """An image with the target, plus `meta.tracker_camera_T_target`.

        Raises:
            CaptureError: If no image is available.
            TargetNotFoundError: If the image or the tracker misses the target.
        """
        tracked = self.tracker.camera_T_target()
        shot = self.images.observe()
        meta = {"tracker_camera_T_target": tracked.as_matrix().tolist()}
        return Observation(image=shot.image, meta=meta)


__all__ = ["RosRobot", "TfTracker", "TopicCamera", "TrackedImageObserver"]
