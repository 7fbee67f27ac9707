"""The live ROS 2 adapters, fed real message layouts (ROS 2 Humble definitions from rosbags).

`open_ros_sources` needs rclpy; the adapters it wires (`Tf2Source`, `JointStates`,
`TopicImages`) take plain messages, so they are tested here with `geometry_msgs` and
`sensor_msgs` messages built from the ROS 2 message definitions and round-tripped through CDR,
the way a subscription delivers them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handeye.ros.live import CaptureUnavailableError, JointStates, Tf2Source, TopicImages

typesys = pytest.importorskip("rosbags.typesys")
STORE = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
T = STORE.types

UR_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


def _delivered(msg: Any) -> Any:
    """The message as a subscription hands it over: serialised to CDR and read back."""
    return STORE.deserialize_cdr(STORE.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)


def _header(frame_id: str) -> Any:
    stamp = T["builtin_interfaces/msg/Time"](sec=12, nanosec=5)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)


def _transform_stamped(rotation: Rotation, translation_m: np.ndarray) -> Any:
    x, y, z, w = rotation.as_quat()  # scipy's layout is x, y, z, w like geometry_msgs
    transform = T["geometry_msgs/msg/Transform"](
        translation=T["geometry_msgs/msg/Vector3"](
            x=translation_m[0], y=translation_m[1], z=translation_m[2]
        ),
        rotation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
    )
    return _delivered(
        T["geometry_msgs/msg/TransformStamped"](
            header=_header("base_link"), child_frame_id="tool0", transform=transform
        )
    )


class _LookupError(Exception):
    """Stands in for tf2_ros.TransformException."""


class _Buffer:
    """A tf2 buffer that knows one transform."""

    def __init__(self, known: dict[tuple[str, str], Any]) -> None:
        self.known = known
        self.asked: list[tuple[str, str, Any]] = []

    def lookup_transform(self, parent: str, child: str, time: Any) -> Any:
        self.asked.append((parent, child, time))
        if (parent, child) not in self.known:
            msg = f'"{child}" passed to lookupTransform argument source_frame does not exist.'
            raise _LookupError(msg)
        return self.known[(parent, child)]


def test_tf2_source_reads_the_quaternion_x_y_z_w() -> None:
    # A rotation with no symmetry between the components: any reordering of x, y, z, w
    # (w first, or a sign flip) gives another rotation.
    rotation = Rotation.from_rotvec([0.4, -0.7, 1.1])
    translation_m = np.array([0.31, -0.12, 0.57])
    stamped = _transform_stamped(rotation, translation_m)
    assert [f for f in stamped.transform.rotation.__dataclass_fields__ if f != "__msgtype__"] == [
        "x",
        "y",
        "z",
        "w",
    ]
    zero = object()
    source = Tf2Source(_Buffer({("base_link", "tool0"): stamped}), zero, _LookupError)
    pose = source.lookup("base_link", "tool0")
    np.testing.assert_allclose(pose.rotation, rotation.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(pose.translation, translation_m, atol=1e-12)
    # base_T_tool0 maps tool0 coordinates into base: the tool's x axis is the first column.
    np.testing.assert_allclose(
        pose.apply(np.array([[1.0, 0.0, 0.0]]))[0], translation_m + rotation.as_matrix()[:, 0]
    )
    with pytest.raises(CaptureUnavailableError, match=r"tf base_link -> camera: .*does not exist"):
        source.lookup("base_link", "camera")


def _joint_state(names: list[str], positions_rad: list[float]) -> Any:
    return _delivered(
        T["sensor_msgs/msg/JointState"](
            header=_header(""),
            name=names,
            position=np.asarray(positions_rad, dtype=np.float64),
            velocity=np.zeros(len(names)),
            effort=np.zeros(0),
        )
    )


def test_joint_states_follow_the_configured_names_not_the_message_order() -> None:
    # ros2_control's joint_state_broadcaster publishes in its own (alphabetical) order, not the
    # arm's kinematic order.
    truth = dict(zip(UR_JOINTS, [0.1, -1.2, 1.3, -0.4, 1.5, -0.6], strict=True))
    published = sorted(UR_JOINTS)
    assert published != list(UR_JOINTS)
    joints = JointStates(UR_JOINTS)
    assert joints.joint_positions() is None
    joints.on_joint_state(_joint_state(published, [truth[n] for n in published]))
    assert joints.joint_positions() == tuple(truth[n] for n in UR_JOINTS)
    # Without configured names, the message's order is taken as it is.
    unnamed = JointStates()
    unnamed.on_joint_state(_joint_state(published, [truth[n] for n in published]))
    assert unnamed.joint_positions() == tuple(truth[n] for n in published)
    # A configured joint the driver does not publish makes the sample unavailable.
    joints.on_joint_state(_joint_state(published[:5], [truth[n] for n in published[:5]]))
    with pytest.raises(CaptureUnavailableError, match="joint_states: expected joints"):
        joints.joint_positions()


def test_topic_images_decode_the_latest_mono8_image() -> None:
    images = TopicImages()
    with pytest.raises(CaptureUnavailableError, match="no image received yet"):
        images.latest_image()
    pixels = np.random.default_rng(2311).integers(0, 256, size=(4, 7), dtype=np.uint8)
    padded = np.pad(pixels, ((0, 0), (0, 1)))  # step 8 > width 7
    msg = T["sensor_msgs/msg/Image"](
        header=_header("camera"),
        height=4,
        width=7,
        encoding="mono8",
        is_bigendian=0,
        step=8,
        data=padded.reshape(-1),
    )
    images.on_image(_delivered(msg))
    np.testing.assert_array_equal(images.latest_image(), pixels)
    assert images.camera_model() is None
