"""Simulated unsynchronised pose streams: a smoothly moving flange and a tracker on another clock.

The flange follows sums of sines (rotation vector and translation) for `duration_s`; the robot
stream samples it at `robot_rate_hz`, the camera stream holds `camera_T_target` (or its inverse)
at `camera_rate_hz` on a camera clock `offset_s` later than the robot's (camera minus robot),
with white noise on each camera pose. Truth: `flange_T_camera` and `base_T_target`
(eye-in-hand) or `base_T_camera` and `flange_T_target` (eye-to-hand).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handeye.choices import Setup
from handeye.data.streams import PoseStream, write_pose_stream
from handeye.geometry import Pose

MOUNT = Pose.from_rotvec([0.1, -0.2, 1.5], [0.03, -0.05, 0.08])
TARGET_EYE_IN_HAND = Pose.from_rotvec([3.0, 0.1, 0.0], [0.6, 0.1, -0.1])
TARGET_EYE_TO_HAND = Pose.from_rotvec([0.3, 0.2, 0.1], [0.0, 0.02, 0.12])
CAMERA_EYE_TO_HAND = Pose.from_rotvec([2.2, -1.0, 0.4], [1.0, 0.3, 0.6])


@dataclass(frozen=True)
class SimStreams:
    robot: PoseStream
    camera: PoseStream
    camera_T_target: tuple[Pose, ...]
    mount: Pose
    target_pose: Pose


def flange_pose(time_s: float) -> Pose:
    """base_T_flange on the robot clock (smooth, several rotation axes)."""
    t = time_s
    rotvec = np.array(
        [
            2.0 + 0.4 * np.sin(0.9 * t),
            0.3 * np.sin(0.6 * t + 1.0),
            0.5 * np.sin(0.45 * t + 2.0),
        ]
    )
    translation = np.array(
        [0.5 + 0.1 * np.sin(0.7 * t), 0.1 * np.sin(0.5 * t + 0.5), 0.4 + 0.08 * np.sin(0.8 * t)]
    )
    return Pose.from_rotvec(rotvec, translation)


def _stream(times: np.ndarray, poses: list[Pose]) -> PoseStream:
    return PoseStream(
        times_s=times,
        translations=np.array([p.translation for p in poses]),
        quat_xyzw=np.array([p.quat_xyzw for p in poses]),
    )


def make_streams(
    *,
    rng: np.random.Generator,
    offset_s: float,
    setup: Setup = Setup.EYE_IN_HAND,
    duration_s: float = 20.0,
    robot_rate_hz: float = 100.0,
    camera_rate_hz: float = 10.0,
    rot_noise_rad: float = 1e-3,
    trans_noise_m: float = 1e-3,
    robot_start_s: float = 1000.0,
) -> SimStreams:
    """Streams over `duration_s` with the camera clock `offset_s` ahead of the robot's."""
    robot_times = robot_start_s + np.arange(0.0, duration_s, 1.0 / robot_rate_hz)
    robot_poses = [flange_pose(t) for t in robot_times]
    true_times = robot_start_s + np.arange(0.3, duration_s - 0.3, 1.0 / camera_rate_hz)
    views = []
    for t in true_times:
        flange = flange_pose(t)
        if setup is Setup.EYE_IN_HAND:
            view = (flange @ MOUNT).inverse() @ TARGET_EYE_IN_HAND
        else:
            view = CAMERA_EYE_TO_HAND.inverse() @ flange @ TARGET_EYE_TO_HAND
        noise = Pose.from_rotvec(
            rng.normal(0.0, rot_noise_rad, 3), rng.normal(0.0, trans_noise_m, 3)
        )
        views.append(view @ noise)
    mount = MOUNT if setup is Setup.EYE_IN_HAND else CAMERA_EYE_TO_HAND
    target = TARGET_EYE_IN_HAND if setup is Setup.EYE_IN_HAND else TARGET_EYE_TO_HAND
    return SimStreams(
        robot=_stream(robot_times, robot_poses),
        camera=_stream(true_times + offset_s, views),
        camera_T_target=tuple(views),
        mount=mount,
        target_pose=target,
    )


def write_streams(streams: SimStreams, folder: Path) -> tuple[Path, Path]:
    """Write robot.csv (base_T_flange) and camera.csv (camera_T_target) into `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    robot = write_pose_stream(streams.robot, folder / "robot.csv")
    camera = write_pose_stream(streams.camera, folder / "camera.csv")
    return robot, camera
