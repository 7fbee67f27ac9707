"""What a result becomes for other tools: URDF and Viam frames, ROS, kinematics YAML.

- `urdf.py`: URDF origins and joints, the optical-to-body rotation, plain pose JSON;
- `ros.py`: static TF commands and launch files, easy_handeye YAML, MoveIt samples;
- `kinematics.py`: a calibrated arm as URDF joint origins and a kinematics YAML.
"""

from handeye.io.exporters.kinematics import (
    calibrated_arm,
    corrected_poses,
    joint_origins,
    kinematics_yaml,
)
from handeye.io.exporters.ros import (
    easy_handeye_yaml,
    moveit_samples_yaml,
    ros2_static_transform_command,
    ros2_static_transform_launch,
)
from handeye.io.exporters.urdf import optical_to_body, pose_json, urdf_joint, urdf_origin

__all__ = [
    "calibrated_arm",
    "corrected_poses",
    "easy_handeye_yaml",
    "joint_origins",
    "kinematics_yaml",
    "moveit_samples_yaml",
    "optical_to_body",
    "pose_json",
    "ros2_static_transform_command",
    "ros2_static_transform_launch",
    "urdf_joint",
    "urdf_origin",
]
