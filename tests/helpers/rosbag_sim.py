"""Write ROS 1 / ROS 2 bags of a simulated calibration run (TF, images, camera_info).

The robot alternates still phases (at one of the simulator's views) and smooth moves to the
next view. TF: `/tf_static` base_link -> base_link_inertia and flange -> tool0, `/tf`
base_link_inertia -> flange at 50 Hz, so `base_link -> tool0` needs the chain lookup. Images
at 4 Hz through the whole run, or a tracker's `/tf` camera_optical_frame -> tag_20 at 10 Hz.
With `joints`, `/joint_states` at 50 Hz: at each view the arm's IK solution (names in
`JOINT_NAMES` reversed, so an importer must reorder them), linearly interpolated in joint space
during the moves (those samples are moving and never imported), and a second message per
tick for a gripper joint alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.geometry import Pose, matrix_from_rpy
from handeye.kinematics import solve_ik
from handeye.ros.bag import DEFAULT_JOINT_NAMES
from handeye.sim import SimScene, make_sim_scene, render_target, sample_views
from handeye.targets import Chessboard

T0_S = 1_700_000_000.0
STILL_S = 1.0
MOVE_S = 1.0
TF_RATE_HZ = 50.0
IMAGE_PERIOD_S = 0.25
IMAGE_OFFSET_S = 0.125
TRACKER_PERIOD_S = 0.1
BASE_T_INERTIA = Pose(matrix_from_rpy([0.0, 0.0, math.pi]), [0.0, 0.0, 0.0])
FLANGE_T_TOOL0 = Pose(matrix_from_rpy([math.pi / 2, 0.0, math.pi / 2]), [0.0, 0.0, 0.0])

CAMERA = CameraModel.from_focal(
    640, 480, 520.0, 520.0, 319.5, 239.5, dist=[-0.05, 0.02, 0.0002, -0.0001, 0.0]
)
TARGET = Chessboard((7, 5), 0.03)
JOINT_NAMES = DEFAULT_JOINT_NAMES["ur5e"]


@dataclass
class SimBag:
    path: Path
    scene: SimScene
    views: tuple[Pose, ...]
    n_images: int
    n_tracker: int
    end_s: float
    joints: tuple[np.ndarray, ...] = ()


def _interp(a: Pose, b: Pose, alpha: float) -> Pose:
    s = alpha * alpha * (3.0 - 2.0 * alpha)  # smoothstep: zero speed at both ends
    rel = a.rotation.T @ b.rotation
    step = Pose(rel, np.zeros(3)).rotvec * s
    rotation = a.rotation @ Pose.from_rotvec(step, np.zeros(3)).rotation
    return Pose(rotation, a.translation + s * (b.translation - a.translation))


def _phase(n_views: int, time_s: float) -> tuple[int, float | None]:
    """(view k, None) while still at view k, or (k, alpha) on the move from k to k + 1."""
    cycle = STILL_S + MOVE_S
    local = time_s - T0_S
    k = math.floor(local / cycle) if local > 0 else 0
    if k >= n_views - 1:
        return n_views - 1, None
    phase = local - k * cycle
    return (k, None) if phase <= STILL_S else (k, (phase - STILL_S) / MOVE_S)


def flange_pose(views: tuple[Pose, ...], time_s: float) -> Pose:
    """base_T_tool0 at time_s (still phases then moves; held before and after)."""
    k, alpha = _phase(len(views), time_s)
    return views[k] if alpha is None else _interp(views[k], views[k + 1], alpha)


def joints_at(joints: tuple[np.ndarray, ...], time_s: float) -> np.ndarray:
    """The joint positions at time_s (views' IK solutions, linear during the moves)."""
    k, alpha = _phase(len(joints), time_s)
    return joints[k] if alpha is None else (1.0 - alpha) * joints[k] + alpha * joints[k + 1]


def is_still_phase(time_s: float, n_views: int) -> bool:
    cycle = STILL_S + MOVE_S
    local = time_s - T0_S
    k = math.floor(local / cycle)
    return k >= n_views - 1 or local < 0 or (local - k * cycle) <= STILL_S


class _Writer:
    def __init__(self, path: Path, version: int) -> None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.version = version
        if version == 1:
            from rosbags.rosbag1 import Writer

            self.ts = get_typestore(Stores.ROS1_NOETIC)
            self.ts.register(
                get_types_from_msg(
                    "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
                )
            )
            self.writer = Writer(path)
        else:
            from rosbags.rosbag2 import Writer

            self.ts = get_typestore(Stores.ROS2_HUMBLE)
            self.writer = Writer(path, version=9)
        self.conns: dict[str, object] = {}

    def __enter__(self) -> _Writer:
        self.writer.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.writer.close()

    def connection(self, topic: str, msgtype: str) -> object:
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.ts)
        return self.conns[topic]

    def header(self, time_s: float, frame_id: str) -> object:
        t = self.ts.types["builtin_interfaces/msg/Time"]
        sec = math.floor(time_s)
        stamp = t(sec=sec, nanosec=round((time_s - sec) * 1e9))
        cls = self.ts.types["std_msgs/msg/Header"]
        if self.version == 1:
            return cls(seq=0, stamp=stamp, frame_id=frame_id)
        return cls(stamp=stamp, frame_id=frame_id)

    def write(self, topic: str, msgtype: str, msg: object, time_s: float) -> None:
        conn = self.connection(topic, msgtype)
        data = (
            self.ts.serialize_ros1(msg, msgtype)
            if self.version == 1
            else self.ts.serialize_cdr(msg, msgtype)
        )
        self.writer.write(conn, round(time_s * 1e9), data)

    def transform(self, parent: str, child: str, pose: Pose, time_s: float) -> object:
        types = self.ts.types
        x, y, z, w = pose.quat_xyzw
        return types["geometry_msgs/msg/TransformStamped"](
            header=self.header(time_s, parent),
            child_frame_id=child,
            transform=types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](*pose.translation),
                rotation=types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
            ),
        )

    def tf(self, topic: str, transforms: list[object], time_s: float) -> None:
        msg = self.ts.types["tf2_msgs/msg/TFMessage"](transforms=transforms)
        self.write(topic, "tf2_msgs/msg/TFMessage", msg, time_s)

    def image(self, topic: str, image: np.ndarray, encoding: str, time_s: float) -> None:
        types = self.ts.types
        header = self.header(time_s, "camera_optical_frame")
        if encoding.startswith("compressed-"):
            fmt = encoding.split("-", 1)[1]
            ok, data = cv2.imencode(".png" if fmt == "png" else ".jpg", image)
            assert ok
            msg = types["sensor_msgs/msg/CompressedImage"](
                header=header, format=fmt, data=np.frombuffer(data.tobytes(), dtype=np.uint8)
            )
            self.write(topic, "sensor_msgs/msg/CompressedImage", msg, time_s)
            return
        if encoding == "mono8":
            pixels = image
        elif encoding == "mono16":
            pixels = image.astype(np.uint16) * 257
        elif encoding == "rgb8":
            pixels = np.repeat(image[:, :, None], 3, axis=2)
        else:  # bgr8
            pixels = np.repeat(image[:, :, None], 3, axis=2)
        channels = 1 if pixels.ndim == 2 else pixels.shape[2]
        raw = np.ascontiguousarray(pixels).astype(pixels.dtype.newbyteorder("<"))
        msg = types["sensor_msgs/msg/Image"](
            header=header,
            height=image.shape[0],
            width=image.shape[1],
            encoding=encoding,
            is_bigendian=0,
            step=image.shape[1] * channels * pixels.dtype.itemsize,
            data=np.frombuffer(raw.tobytes(), dtype=np.uint8),
        )
        self.write(topic, "sensor_msgs/msg/Image", msg, time_s)

    def joint_state(
        self, topic: str, names: list[str], positions: np.ndarray, time_s: float
    ) -> None:
        types = self.ts.types
        msg = types["sensor_msgs/msg/JointState"](
            header=self.header(time_s, ""),
            name=names,
            position=np.ascontiguousarray(positions, dtype=np.float64),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        self.write(topic, "sensor_msgs/msg/JointState", msg, time_s)

    def camera_info(self, topic: str, camera: CameraModel, time_s: float) -> None:
        types = self.ts.types
        p = np.zeros((3, 4))
        p[:, :3] = camera.K
        fields = {
            "header": self.header(time_s, "camera_optical_frame"),
            "height": camera.height,
            "width": camera.width,
            "distortion_model": "plumb_bob",
            "binning_x": 0,
            "binning_y": 0,
            "roi": types["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        }
        arrays = {
            "d": np.asarray(camera.dist5, dtype=np.float64),
            "k": camera.K.reshape(-1).astype(np.float64),
            "r": np.eye(3).reshape(-1),
            "p": p.reshape(-1),
        }
        for key, value in arrays.items():
            fields[key.upper() if self.version == 1 else key] = value
        msg = types["sensor_msgs/msg/CameraInfo"](**fields)
        self.write(topic, "sensor_msgs/msg/CameraInfo", msg, time_s)


def write_sim_bag(
    path: Path,
    *,
    version: int,
    rng: np.random.Generator,
    n_moments: int = 10,
    encoding: str | None = "mono8",
    tracker: bool = False,
    setup: Setup = Setup.EYE_IN_HAND,
    joints: bool = False,
    camera_time_offset_s: float = 0.0,
) -> SimBag:
    """Write a bag of `n_moments` still phases (images with `encoding`, or tracker TF).

    The images' (or the tracker's) stamps are `camera_time_offset_s` later than the robot
    clock's time of what they show (camera clock minus robot clock).
    """
    scene = make_sim_scene(rng=rng, camera=CAMERA, target=TARGET, setup=setup)
    views = sample_views(scene, n_moments, rng=rng)
    solutions: tuple[np.ndarray, ...] = ()
    if joints:
        seeds: list[np.ndarray] = []
        for view in views:
            q = solve_ik(
                scene.robot.model, view, seeds=seeds[-1:] or [scene.robot.model.home_rad], rng=rng
            ).joints_rad
            seeds.append(np.array(q))
        solutions = tuple(seeds)
    end_s = T0_S + (n_moments - 1) * (STILL_S + MOVE_S) + STILL_S
    n_images = 0
    n_tracker = 0
    with _Writer(path, version) as w:
        start_s = T0_S - 0.5
        w.tf(
            "/tf_static",
            [
                w.transform("base_link", "base_link_inertia", BASE_T_INERTIA, start_s),
                w.transform("flange", "tool0", FLANGE_T_TOOL0, start_s),
            ],
            start_s,
        )
        events: list[tuple[float, str]] = []
        n_tf = int((end_s + 0.5 - start_s) * TF_RATE_HZ) + 1
        events += [(start_s + i / TF_RATE_HZ, "tf") for i in range(n_tf)]
        if encoding is not None:
            t = T0_S + IMAGE_OFFSET_S - IMAGE_PERIOD_S * 2
            while t < end_s + 0.3:
                events.append((t, "image"))
                t += IMAGE_PERIOD_S
            events.append((start_s + 0.01, "info"))
        if tracker:
            t = T0_S + 0.05
            while t < end_s:
                events.append((t, "tracker"))
                t += TRACKER_PERIOD_S
        for time_s, kind in sorted(events):
            base_T_tool0 = flange_pose(views, time_s)
            if kind == "tf":
                inertia_T_flange = (
                    BASE_T_INERTIA.inverse() @ base_T_tool0 @ FLANGE_T_TOOL0.inverse()
                )
                w.tf(
                    "/tf",
                    [w.transform("base_link_inertia", "flange", inertia_T_flange, time_s)],
                    time_s,
                )
                if solutions:
                    q = joints_at(solutions, time_s)
                    w.joint_state("/joint_states", list(JOINT_NAMES[::-1]), q[::-1], time_s)
                    w.joint_state("/joint_states", ["gripper_joint"], np.zeros(1), time_s)
            elif kind == "info":
                w.camera_info("/camera/camera_info", CAMERA, time_s)
            elif kind == "image":
                view = scene.camera_T_target_at(base_T_tool0)
                image = render_target(TARGET, CAMERA, view, rng=rng)
                stamp_s = time_s + camera_time_offset_s
                w.image("/camera/image_raw", image, encoding or "mono8", stamp_s)
                n_images += 1
            else:
                view = scene.camera_T_target_at(base_T_tool0)
                stamp_s = time_s + camera_time_offset_s
                w.tf("/tf", [w.transform("camera_optical_frame", "tag_20", view, stamp_s)], stamp_s)
                n_tracker += 1
    return SimBag(
        path=path,
        scene=scene,
        views=views,
        n_images=n_images,
        n_tracker=n_tracker,
        end_s=end_s,
        joints=solutions,
    )


def image_times(n_moments: int) -> list[float]:
    """The image stamps write_sim_bag uses."""
    end_s = T0_S + (n_moments - 1) * (STILL_S + MOVE_S) + STILL_S
    times = []
    t = T0_S + IMAGE_OFFSET_S - IMAGE_PERIOD_S * 2
    while t < end_s + 0.3:
        times.append(t)
        t += IMAGE_PERIOD_S
    return times


def expected_class(time_s: float, n_moments: int, window_s: float = 0.25) -> str:
    """'no_tf', 'moving' or 'still' from the phase plan (independent of TF maths)."""
    end_s = T0_S + (n_moments - 1) * (STILL_S + MOVE_S) + STILL_S
    tf_start, tf_end = T0_S - 0.5, end_s + 0.5
    if time_s - window_s < tf_start - 1e-9 or time_s + window_s > tf_end + 1e-9:
        return "no_tf"
    cycle = STILL_S + MOVE_S
    for k in range(n_moments - 1):
        move_start = T0_S + k * cycle + STILL_S
        move_end = move_start + MOVE_S
        if time_s + window_s > move_start and time_s - window_s < move_end:
            return "moving"
    return "still"
