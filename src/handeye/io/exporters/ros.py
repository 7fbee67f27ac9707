"""ROS file formats: static TF, ROS 2 launch file, easy_handeye YAML, moveit_calibration samples.

The static_transform_publisher arguments and launch file, easy_handeye's calibration YAML and
moveit_calibration's saved samples (written and read). None needs ROS installed.

Conventions:
    Poses are `parent_T_child` (the child frame's pose in the parent, tf's parent -> child),
    metres, unit quaternions (x, y, z, w) with w >= 0 as ROS writes them.

    static_transform_publisher: positional arguments `x y z qx qy qz qw parent child`; ROS 2
    (Humble and later) spells them `--x .. --qw .. --frame-id parent --child-frame-id child`.

    easy_handeye (ROS 1, `~/.ros/easy_handeye/NAMESPACE.yaml`): `parameters` (namespace,
    move_group_namespace, move_group, eye_on_hand, robot_base_frame, robot_effector_frame,
    tracking_base_frame, tracking_marker_frame, freehand_robot_movement) and `transformation`
    (x, y, z, qx, qy, qz, qw): the tracking base frame (camera) in the robot effector frame
    when `eye_on_hand`, else in the robot base frame.

    moveit_calibration samples YAML: a list of samples, each with `effector_wrt_world`
    (`base_T_flange`) and `object_wrt_sensor` (`camera_T_target`), each a row-major list of
    the 16 entries of the 4x4 matrix.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from typing import Any

import yaml

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose

logger = logging.getLogger(__name__)

DEFAULT_NODE_NAME = "handeye_camera_tf"


def _numbers(pose: Pose) -> list[str]:
    values = [*pose.translation, *pose.quat_xyzw]
    return [f"{float(v):.9f}" for v in values]


def static_transform_arguments(pose: Pose, *, parent: str, child: str) -> list[str]:
    """Return `x y z qx qy qz qw parent child` for tf2_ros' static_transform_publisher."""
    return [*_numbers(pose), parent, child]


def _ros2_flags(pose: Pose, *, parent: str, child: str) -> list[str]:
    out: list[str] = []
    for flag, value in zip(("x", "y", "z", "qx", "qy", "qz", "qw"), _numbers(pose), strict=True):
        out += [f"--{flag}", value]
    return [*out, "--frame-id", parent, "--child-frame-id", child]


def ros2_static_transform_command(pose: Pose, *, parent: str, child: str) -> str:
    """Return the `ros2 run tf2_ros static_transform_publisher --x .. --child-frame-id C` line."""
    flags = _ros2_flags(pose, parent=parent, child=child)
    return " ".join(["ros2", "run", "tf2_ros", "static_transform_publisher", *flags])


def ros2_static_transform_launch(
    pose: Pose, *, parent: str, child: str, node_name: str = DEFAULT_NODE_NAME, source: str = ""
) -> str:
    """Return a ROS 2 Python launch file that publishes the pose as a static transform.

    Args:
        pose: `parent_T_child`.
        parent: TF parent frame.
        child: TF child frame.
        node_name: Name of the static_transform_publisher node.
        source: Where the pose came from (a comment line), e.g. the result file.
    """
    args = _ros2_flags(pose, parent=parent, child=child)
    pairs = [f"{json.dumps(args[i])}, {json.dumps(args[i + 1])}," for i in range(0, len(args), 2)]
    body = "\n".join(f"                    {p}" for p in pairs)
    origin = f" from {source}" if source else ""
    return f'''"""Publish the hand-eye calibration {parent} -> {child} as a static transform.

Written by handeye{origin}. Run: ros2 launch <this file>
"""

from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    return LaunchDescription(
        [
            Node(
                package="tf2_ros",
                executable="static_transform_publisher",
                name={json.dumps(node_name)},
                arguments=[
{body}
                ],
            ),
        ]
    )
'''


def easy_handeye_document(
    pose: Pose,
    *,
    setup: Setup,
    robot_base_frame: str,
    robot_effector_frame: str,
    tracking_base_frame: str,
    tracking_marker_frame: str,
    namespace: str | None = None,
) -> dict[str, Any]:
    """Return easy_handeye's calibration document for a mount (see the module docstring).

    Args:
        pose: `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).
        setup: Eye-in-hand (`eye_on_hand: true`) or eye-to-hand.
        robot_base_frame: Robot base TF frame.
        robot_effector_frame: Robot tool TF frame.
        tracking_base_frame: The camera's TF frame (child of the published transform).
        tracking_marker_frame: The target's TF frame as the tracker publishes it.
        namespace: Calibration namespace (default `easy_handeye_eye_on_hand` / `_eye_on_base`).
    """
    eye_on_hand = setup is Setup.EYE_IN_HAND
    name = namespace or ("easy_handeye_eye_on_hand" if eye_on_hand else "easy_handeye_eye_on_base")
    x, y, z = (float(v) for v in pose.translation)
    qx, qy, qz, qw = (float(v) for v in pose.quat_xyzw)
    return {
        "parameters": {
            "namespace": name if name.endswith("/") else f"/{name.strip('/')}/",
            "move_group_namespace": "/",
            "move_group": "manipulator",
            "eye_on_hand": eye_on_hand,
            "robot_base_frame": robot_base_frame,
            "robot_effector_frame": robot_effector_frame,
            "tracking_base_frame": tracking_base_frame,
            "tracking_marker_frame": tracking_marker_frame,
            "freehand_robot_movement": True,
        },
        "transformation": {"x": x, "y": y, "z": z, "qx": qx, "qy": qy, "qz": qz, "qw": qw},
    }


def easy_handeye_yaml(pose: Pose, **kwargs: Any) -> str:
    """Return `easy_handeye_document(pose, **kwargs)` as YAML text."""
    return str(yaml.safe_dump(easy_handeye_document(pose, **kwargs), sort_keys=False))


def moveit_samples_yaml(base_T_flange: Sequence[Pose], camera_T_target: Sequence[Pose]) -> str:
    """Return moveit_calibration's samples YAML for paired robot and target poses.

    Raises:
        InvalidInputError: If the sequences differ in length or are empty.
    """
    if len(base_T_flange) != len(camera_T_target) or not base_T_flange:
        msg = (
            f"moveit samples: expected as many target poses as robot poses (>= 1), got "
            f"{len(camera_T_target)} and {len(base_T_flange)}"
        )
        raise InvalidInputError(msg)
    samples = [
        {
            "effector_wrt_world": [float(v) for v in g.as_matrix().reshape(-1)],
            "object_wrt_sensor": [float(v) for v in c.as_matrix().reshape(-1)],
        }
        for g, c in zip(base_T_flange, camera_T_target, strict=True)
    ]
    return str(yaml.safe_dump(samples, default_flow_style=None, sort_keys=False, width=1000))


__all__ = [
    "DEFAULT_NODE_NAME",
    "easy_handeye_document",
    "easy_handeye_yaml",
    "moveit_samples_yaml",
    "ros2_static_transform_command",
    "ros2_static_transform_launch",
    "static_transform_arguments",
]
