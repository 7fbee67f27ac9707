"""What the capture engine needs from a robot and a camera: small protocols and their errors.

The simulator (`handeye.sim.adapters`), a Viam machine (`handeye.viam.devices`) and ROS
(`handeye.ros.capture`) plug into the one capture engine by implementing `Robot` and either a
`Camera` (images, detected by `handeye.session.observers.ImageObserver`) or a pose tracker.
Backends translate their own failures into the errors below, so that the engine can tell a
pose to skip from a fault that must stop the session:

- `PoseUnreachableError`: no joint configuration reaches the pose (the pose is skipped);
- `MotionPlanningError`: the pose may be reachable but no collision-free path was found
  (skipped);
- `RobotStateError`: the robot cannot report where it is right now (skipped);
- `CaptureError`: one capture failed (retried, then the pose is skipped).

Anything else a backend raises (a lost connection, an emergency stop, Ctrl-C) ends the
session; everything captured so far is already on disk and `resume_session` continues.

Conventions:
    `base_T_flange` is the pose of the flange (or TCP) in the robot base, metres. Joint
    positions in radians. Images are 8-bit grey (H, W) or BGR (H, W, 3).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import Protocol, runtime_checkable

from handeye._types import Image, Vector
from handeye.camera import CameraModel
from handeye.errors import HandEyeError
from handeye.geometry import Pose


class RobotMotionError(HandEyeError):
    """A commanded move was refused; the arm did not reach the pose (base class)."""


class PoseUnreachableError(RobotMotionError):
    """No joint configuration within the limits reaches the commanded flange pose."""


class MotionPlanningError(RobotMotionError):
    """No acceptable path to the commanded pose was found (collisions, path breaks, timeouts)."""


class RobotStateError(HandEyeError):
    """The robot's pose (or joints) could not be read for this stop (e.g. a stale TF tree)."""


class CaptureError(HandEyeError):
    """One camera capture failed (a timeout, a dropped frame); a retry may succeed."""


class SkipReason(str, Enum):
    """Why a planned pose produced no frame."""

    UNREACHABLE = "unreachable"
    PLANNING_FAILED = "planning-failed"
    ROBOT_STATE_UNAVAILABLE = "robot-state-unavailable"
    TARGET_NOT_VISIBLE = "target-not-visible"
    CAMERA_ERROR = "camera-error"


@runtime_checkable
class Robot(Protocol):
    """An arm the session can move and read.

    Moves are synchronous: they return once the arm has arrived (or raise).
    """

    def move_to_pose(self, base_T_flange: Pose) -> None:
        """Move the flange to `base_T_flange` (metres).

        Raises:
            PoseUnreachableError: If no configuration reaches the pose.
            MotionPlanningError: If no acceptable path to it is found.
        """
        ...

    def move_to_joints(self, joints_rad: Sequence[float] | Vector) -> None:
        """Move to a joint configuration, radians.

        Raises:
            PoseUnreachableError: If the configuration is outside the joint limits.
            MotionPlanningError: If no acceptable path to it is found.
        """
        ...

    def flange_pose(self) -> Pose:
        """Return the measured `base_T_flange` as the controller reports it (metres).

        Raises:
            RobotStateError: If the pose cannot be read now (the stop is skipped).
        """
        ...

    def joint_positions(self) -> tuple[float, ...] | None:
        """Return the joint positions the controller reports, radians; None if it cannot.

        Raises:
            RobotStateError: If they cannot be read now (the stop is skipped).
        """
        ...


@runtime_checkable
class Camera(Protocol):
    """A camera the session can trigger."""

    def capture(self) -> Image:
        """Capture one 8-bit image, grey (H, W) or BGR (H, W, 3).

        Raises:
            CaptureError: If this capture failed (the session retries).
        """
        ...

    def intrinsics(self) -> CameraModel | None:
        """Return the camera's intrinsics, or None to calibrate them from the captured images."""
        ...


__all__ = [
    "Camera",
    "CaptureError",
    "MotionPlanningError",
    "PoseUnreachableError",
    "Robot",
    "RobotMotionError",
    "RobotStateError",
    "SkipReason",
]
