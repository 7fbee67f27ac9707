"""Corner-level synthetic hand-eye scenes with known truth (no rendering).

Used by the in-memory demo, solver tests and accuracy benchmarks. The image-level simulator
(rendered views, robot kinematics) builds on the same conventions.

Conventions:
    Eye-in-hand: `base_T_target` fixed, `flange_T_camera` is the mount;
    `base_T_target = base_T_flange @ flange_T_camera @ camera_T_target`.
    Eye-to-hand: `base_T_camera` fixed, `flange_T_target` is the target pose on the flange;
    `base_T_camera @ camera_T_target = base_T_flange @ flange_T_target`.
    Robot noise perturbs the measured flange pose in the flange frame:
    `measured = true @ Pose.from_rotvec(N(0, rot_noise_rad), N(0, trans_noise_m))`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handeye._types import Points3
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.targets.base import Detection

DEFAULT_TILT_MAX_RAD = np.deg2rad(35.0)
DEFAULT_ROLL_MAX_RAD = np.deg2rad(45.0)
MAX_VIEW_ATTEMPTS = 1000


@dataclass(frozen=True, slots=True, kw_only=True)
class SceneConfig:
    """Parameters of a synthetic scene (defaults follow the field notes' benchmark set-up)."""

    setup: Setup = Setup.EYE_IN_HAND
    n_frames: int = 15
    pixel_noise_px: float = 0.5
    robot_trans_noise_m: float = 0.0
    robot_rot_noise_rad: float = 0.0
    board_cols: int = 9
    board_rows: int = 6
    square_size_m: float = 0.03
    distance_range_m: tuple[float, float] = (0.4, 0.7)
    tilt_max_rad: float = float(DEFAULT_TILT_MAX_RAD)
    roll_max_rad: float = float(DEFAULT_ROLL_MAX_RAD)
    camera: CameraModel = field(
        default_factory=lambda: CameraModel.from_focal(1280, 1024, 1000.0, 1000.0, 640.0, 512.0)
    )
    mount_rot_max_rad: float = 0.3
    mount_trans_max_m: float = 0.08
    outlier_frames: tuple[int, ...] = ()
    outlier_trans_m: float = 0.02


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticScene:
    """A scene with its ground truth and its noisy measurements."""

    config: SceneConfig
    camera: CameraModel
    object_points: Points3
    mount: Pose
    target_pose: Pose
    base_T_flange_true: tuple[Pose, ...]
    base_T_flange: tuple[Pose, ...]
    camera_T_target_true: tuple[Pose, ...]
    detections: tuple[Detection, ...]

    @property
    def setup(self) -> Setup:
        """The scene's configuration."""
        return self.config.setup

    @property
    def target_dict(self) -> dict[str, object]:
        """The target as the data set format's object."""
        return {
            "type": "chessboard",
            "inner_corners": [self.config.board_cols, self.config.board_rows],
            "square_size_m": self.config.square_size_m,
        }


def board_points(cols: int, rows: int, square_size_m: float) -> Points3:
    """Chessboard inner corners in OpenCV order: id k at (k mod cols, k div cols) * square."""
    k = np.arange(cols * rows)
    return np.column_stack(
        [(k % cols) * square_size_m, (k // cols) * square_size_m, np.zeros(len(k))]
    ).astype(np.float64)


def _random_rotation(rng: np.random.Generator, max_angle_rad: float) -> Pose:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return Pose.from_rotvec(axis * rng.uniform(0.0, max_angle_rad), np.zeros(3))


def _look_at(position: np.ndarray, point: np.ndarray, roll_rad: float) -> np.ndarray:
    z = point - position
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    base = np.column_stack([x, y, z])
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    return np.asarray(base @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


def random_view(config: SceneConfig, object_points: Points3, rng: np.random.Generator) -> Pose:
    """Draw a `camera_T_target` with the whole board in view, within tilt and distance limits.

    Raises:
        InvalidInputError: If no view fits the image after MAX_VIEW_ATTEMPTS draws.
    """
    centre = object_points.mean(axis=0)
    extent = float(np.ptp(object_points[:, :2], axis=0).max())
    cam = config.camera
    for _ in range(MAX_VIEW_ATTEMPTS):
        tilt = rng.uniform(0.0, config.tilt_max_rad)
        azimuth = rng.uniform(-np.pi, np.pi)
        # Camera on the -z side of the target (OpenCV board frame: z points away from the camera).
        direction = np.array(
            [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt)]
        )
        distance = rng.uniform(*config.distance_range_m)
        look = centre + np.append(rng.uniform(-0.15, 0.15, 2) * extent, 0.0)
        position = centre + distance * direction
        roll = rng.uniform(-config.roll_max_rad, config.roll_max_rad)
        target_T_camera = Pose(_look_at(position, look, roll), position)
        camera_T_target = target_T_camera.inverse()
        points_cam = camera_T_target.apply(object_points)
        if np.any(points_cam[:, 2] <= 0.05):
            continue
        pixels = cam.project(points_cam)
        margin = 10.0
        if (
            pixels[:, 0].min() >= margin
            and pixels[:, 1].min() >= margin
            and pixels[:, 0].max() <= cam.width - 1 - margin
            and pixels[:, 1].max() <= cam.height - 1 - margin
        ):
            return camera_T_target
    msg = (
        f"synthetic scene: no view with the whole board in a {cam.width}x{cam.height} image after "
        f"{MAX_VIEW_ATTEMPTS} draws; expected a smaller board or a larger distance range"
    )
    raise InvalidInputError(msg)


def _perturb(pose: Pose, rng: np.random.Generator, rot_sigma: float, trans_sigma: float) -> Pose:
    if rot_sigma <= 0 and trans_sigma <= 0:
        return pose
    delta = Pose.from_rotvec(rng.normal(0.0, rot_sigma, 3), rng.normal(0.0, trans_sigma, 3))
    return pose @ delta


def make_scene(config: SceneConfig, *, rng: np.random.Generator) -> SyntheticScene:
    """Draw a synthetic scene: truth, robot poses (with noise) and noisy corner detections."""
    if config.n_frames < 1:
        msg = f"synthetic scene: expected n_frames >= 1, got {config.n_frames}"
        raise InvalidInputError(msg)
    points = board_points(config.board_cols, config.board_rows, config.square_size_m)
    mount_rot = _random_rotation(rng, config.mount_rot_max_rad)
    mount_t = rng.uniform(-config.mount_trans_max_m, config.mount_trans_max_m, 3)
    if config.setup is Setup.EYE_IN_HAND:
        # Camera on the flange looking roughly along flange +z; board on the table.
        mount = Pose(mount_rot.rotation, mount_t + np.array([0.0, 0.0, 0.05]))
        target_pose = Pose.from_rotvec([np.pi, 0.0, 0.0], [0.55, 0.05, 0.02])  # base_T_target
    else:
        # Camera on a tripod looking at the workspace; board on the flange.
        camera_rot = Pose.from_rotvec([np.pi * 0.75, 0.0, 0.0], np.zeros(3)) @ mount_rot
        mount = Pose(camera_rot.rotation, np.array([0.6, -0.9, 0.7]) + mount_t)  # base_T_camera
        target_pose = Pose(mount_rot.inverse().rotation, np.array([0.0, 0.0, 0.08]) + mount_t)
    views = tuple(random_view(config, points, rng) for _ in range(config.n_frames))
    flange_true: list[Pose] = []
    for camera_T_target in views:
        if config.setup is Setup.EYE_IN_HAND:
            base_T_camera = target_pose @ camera_T_target.inverse()
            flange_true.append(base_T_camera @ mount.inverse())
        else:
            base_T_target = mount @ camera_T_target
            flange_true.append(base_T_target @ target_pose.inverse())
    measured = [
        _perturb(p, rng, config.robot_rot_noise_rad, config.robot_trans_noise_m)
        for p in flange_true
    ]
    for index in config.outlier_frames:
        if not 0 <= index < config.n_frames:
            msg = f"synthetic scene: outlier frame {index} outside 0..{config.n_frames - 1}"
            raise InvalidInputError(msg)
        direction = rng.normal(size=3)
        direction *= config.outlier_trans_m / np.linalg.norm(direction)
        measured[index] = measured[index] @ Pose(np.eye(3), direction)
    ids = np.arange(len(points))
    detections = []
    for camera_T_target in views:
        pixels = config.camera.project_target(camera_T_target, points)
        if config.pixel_noise_px > 0:
            pixels = pixels + rng.normal(0.0, config.pixel_noise_px, pixels.shape)
        detections.append(Detection(ids, pixels, points))
    return SyntheticScene(
        config=config,
        camera=config.camera,
        object_points=points,
        mount=mount,
        target_pose=target_pose,
        base_T_flange_true=tuple(flange_true),
        base_T_flange=tuple(measured),
        camera_T_target_true=views,
        detections=tuple(detections),
    )


__all__ = ["SceneConfig", "SyntheticScene", "board_points", "make_scene", "random_view"]
