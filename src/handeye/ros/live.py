"""Live ROS 2 sources for the capture node: TF buffer, image, camera_info and joint_states topics.

`open_ros_sources(config)` starts an rclpy node with a TF listener and the subscriptions the
configuration names, spun by a background executor; `RosSources.close()` shuts it down. rclpy,
tf2_ros and sensor_msgs come from the sourced ROS environment (imported by name, when the node
runs), not from this distribution's dependencies.

Conventions:
    `lookup(parent, child)` returns `parent_T_child` (tf2's `lookup_transform(parent, child,
    Time())`). `sensor_msgs/JointState` positions are radians for revolute joints.
"""

from __future__ import annotations

import importlib
import importlib.util
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from numpy.typing import NDArray

from handeye.camera import CameraModel
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose


class CaptureUnavailableError(HandEyeError):
    """A transform, image or joint state needed for a sample is not available (now)."""


class TransformSource(Protocol):
    """The latest transforms of a TF tree."""

    def lookup(self, parent: str, child: str) -> Pose:
        """Return the latest `parent_T_child`; raise CaptureUnavailableError when unknown."""
        ...


class ImageSource(Protocol):
    """The latest image of a camera topic and the camera's intrinsics."""

    def latest_image(self) -> NDArray[Any]:
        """Return the latest image (grey, or BGR); raise CaptureUnavailableError if none."""
        ...

    def camera_model(self) -> CameraModel | None:
        """Return the camera's intrinsics (camera_info), or None when not known (yet)."""
        ...


class JointSource(Protocol):
    """The latest joint positions the robot driver published."""

    def joint_positions(self) -> tuple[float, ...] | None:
        """Return them in radians (None: none received); CaptureUnavailableError if unusable."""
        ...


def rclpy_available() -> bool:
    """True when the ROS 2 Python packages can be imported (a sourced ROS environment)."""
    return importlib.util.find_spec("rclpy") is not None


def _pose_from_transform(transform: Any) -> Pose:
    t, q = transform.translation, transform.rotation
    return Pose.from_quat_xyzw([q.x, q.y, q.z, q.w], [t.x, t.y, t.z])


class Tf2Source:
    """`TransformSource` over a tf2_ros Buffer (latest transforms)."""

    def __init__(self, buffer: Any, time_zero: Any, errors: type[BaseException]) -> None:
        self._buffer = buffer
        self._time_zero = time_zero
        self._errors = errors  # tf2_ros.TransformException

    def lookup(self, parent: str, child: str) -> Pose:
        """The latest `parent_T_child`.

        Raises:
            CaptureUnavailableError: If tf2 does not know the transform (yet).
        """
        try:
            stamped = self._buffer.lookup_transform(parent, child, self._time_zero)
        except self._errors as err:
            msg = f"tf {parent} -> {child}: {err}"
            raise CaptureUnavailableError(" ".join(msg.split())) from None
        return _pose_from_transform(stamped.transform)


class TopicImages:
    """`ImageSource` over an image subscription and an optional camera_info subscription."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._image: Any = None
        self._info: Any = None

    def on_image(self, msg: Any) -> None:
        """Subscription callback: keep the latest image."""
        with self._lock:
            self._image = msg

    def on_info(self, msg: Any) -> None:
        """Subscription callback: keep the latest camera_info."""
        with self._lock:
            self._info = msg

    def latest_image(self) -> NDArray[Any]:
        """The latest image (grey or BGR).

        Raises:
            CaptureUnavailableError: If none was received yet or it cannot be decoded.
        """
        from handeye.ros.images import image_from_message

        with self._lock:
            msg = self._image
        if msg is None:
            text = "no image received yet on the image topic"
            raise CaptureUnavailableError(text)
        try:
            return image_from_message(msg)
        except InvalidInputError as err:
            raise CaptureUnavailableError(str(err)) from None

    def camera_model(self) -> CameraModel | None:
        """The intrinsics of the latest camera_info (None: none received)."""
        from handeye.ros.images import camera_from_info

        with self._lock:
            info = self._info
        return None if info is None else camera_from_info(info)


class JointStates:
    """`JointSource` over a `sensor_msgs/JointState` subscription.

    Args:
        names: Joint names in kinematic order (None: the message's order).
    """

    def __init__(self, names: Sequence[str] | None = None) -> None:
        self._lock = threading.Lock()
        self._msg: Any = None
        self.names = None if names is None else tuple(names)

    def on_joint_state(self, msg: Any) -> None:
        """Subscription callback: keep the latest joint state."""
        with self._lock:
            self._msg = msg

    def joint_positions(self) -> tuple[float, ...] | None:
        """The latest positions, radians (None: no message yet).

        Raises:
            CaptureUnavailableError: If a configured joint name is not in the message.
        """
        with self._lock:
            msg = self._msg
        if msg is None:
            return None
        positions = [float(v) for v in msg.position]
        if self.names is None:
            return tuple(positions)
        index = {str(name): i for i, name in enumerate(msg.name)}
        missing = [name for name in self.names if name not in index]
        if missing:
            msg_text = f"joint_states: expected joints {list(self.names)}, got {list(index)}"
            raise CaptureUnavailableError(msg_text)
        return tuple(positions[index[name]] for name in self.names)


def _nothing() -> None:
    return None


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RosSources:
    """The sources a capture records from, and how to stop them.

    Attributes:
        tf: Latest transforms.
        images: Latest images and intrinsics (None: pose-only frames from a tracker).
        joints: Latest joint states (None: no joints recorded).
        close: Stops the node that feeds them (nothing for test fakes).
    """

    tf: TransformSource
    images: ImageSource | None = None
    joints: JointSource | None = None
    close: Callable[[], None] = field(default=_nothing)


def open_ros_sources(
    *,
    image_topic: str | None,
    camera_info_topic: str | None,
    joint_states_topic: str | None,
    joint_names: Sequence[str] | None,
) -> RosSources:  # pragma: no cover - needs a ROS 2 installation
    """Start a node with a TF listener and the configured subscriptions.

    Raises:
        HandEyeError: If rclpy is not available (ROS 2 not sourced).
    """
    if not rclpy_available():
        msg = (
            "rclpy is not available; source your ROS 2 setup (e.g. /opt/ros/humble/setup.bash) "
            "and run again"
        )
        raise HandEyeError(msg)
    rclpy = importlib.import_module("rclpy")
    executors = importlib.import_module("rclpy.executors")
    rclpy_node = importlib.import_module("rclpy.node")
    rclpy_time = importlib.import_module("rclpy.time")
    tf2_ros = importlib.import_module("tf2_ros")
    sensor_msgs = importlib.import_module("sensor_msgs.msg")
    qos = importlib.import_module("rclpy.qos")

    rclpy.init()
    node = rclpy_node.Node("handeye_capture")
    buffer = tf2_ros.Buffer()
    tf2_ros.TransformListener(buffer, node)
    images: TopicImages | None = None
    if image_topic:
        images = TopicImages()
        compressed = image_topic.rstrip("/").endswith("compressed")
        msg_type = sensor_msgs.CompressedImage if compressed else sensor_msgs.Image
        node.create_subscription(
            msg_type, image_topic, images.on_image, qos.qos_profile_sensor_data
        )
        if camera_info_topic:
            node.create_subscription(sensor_msgs.CameraInfo, camera_info_topic, images.on_info, 10)
    joints: JointStates | None = None
    if joint_states_topic:
        joints = JointStates(joint_names)
        node.create_subscription(
            sensor_msgs.JointState, joint_states_topic, joints.on_joint_state, 10
        )
    executor = executors.MultiThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()

    def close() -> None:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()

    tf = Tf2Source(buffer, rclpy_time.Time(), tf2_ros.TransformException)
    return RosSources(tf=tf, images=images, joints=joints, close=close)


__all__ = [
    "CaptureUnavailableError",
    "ImageSource",
    "JointSource",
    "JointStates",
    "RosSources",
    "Tf2Source",
    "TopicImages",
    "TransformSource",
    "open_ros_sources",
    "rclpy_available",
]
