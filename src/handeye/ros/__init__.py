"""ROS interop: rosbag import, URDF report, TF buffer, ROS image messages, capture node.

Nothing here imports ROS at import time: `rosbags` (the `ros` extra) is imported when a bag is
read, `rclpy` only when `handeye-ros2-capture` runs (`handeye.ros.live`).
"""

from handeye.ros.bag import RosbagOptions, import_rosbag
from handeye.ros.capture import (
    CaptureConfig,
    CaptureUnavailableError,
    ImageSource,
    JointSource,
    RosBackend,
    TransformSource,
    run_capture,
)
from handeye.ros.images import camera_from_info, image_from_message, png_from_message
from handeye.ros.stillness import StillnessCriteria, select_still
from handeye.ros.tf import TfBuffer, TransformUnavailableError
from handeye.ros.urdf import urdf_report

__all__ = [
    "CaptureConfig",
    "CaptureUnavailableError",
    "ImageSource",
    "JointSource",
    "RosBackend",
    "RosbagOptions",
    "StillnessCriteria",
    "TfBuffer",
    "TransformSource",
    "TransformUnavailableError",
    "camera_from_info",
    "image_from_message",
    "import_rosbag",
    "png_from_message",
    "run_capture",
    "select_still",
    "urdf_report",
]
