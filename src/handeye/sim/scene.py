"""Simulated calibration cells: a robot, a camera that renders what it sees, and the truth.

Conventions:
    Eye-in-hand: the camera sits on the flange at `mount = flange_T_camera`, the target lies
    on the table at `target_pose = base_T_target`;
    `camera_T_target = inv(base_T_flange @ flange_T_camera) @ base_T_target`.
    Eye-to-hand: the camera stands on a tripod at `mount = base_T_camera`, the target is
    held by the flange at `target_pose = flange_T_target`;
    `camera_T_target = inv(base_T_camera) @ base_T_flange @ flange_T_target`.
    `SimCamera.capture()` renders from the robot's TRUE flange pose; the robot reports its
    measured one. Ground truth (`mount`, `target_pose`, true poses) is for tests and demos.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from handeye._types import Image, Vec3
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel, UnreachablePoseError
from handeye.kinematics.models import UR5E
from handeye.planning import ViewGeometry
from handeye.planning.visibility import target_in_view
from handeye.sim.noise import ImageNoise, RobotNoise
from handeye.sim.render import DEFAULT_BACKGROUND_LEVEL, DEFAULT_MARGIN_M, render_target
from handeye.sim.robot import SimRobot, SimulatedArm
from handeye.targets.base import Target
from handeye.targets.chessboard import Chessboard
from handeye.targets.render import target_extent_m

logger = logging.getLogger(__name__)

DEFAULT_VIEW_DISTANCE_M = 0.45
"""Camera-to-target distance of the scene's nominal view, metres."""

MOUNT_ROT_MAX_RAD = 0.1
"""Largest random rotation of the true camera mount away from its nominal orientation."""

MOUNT_TRANS_JITTER_M = 0.01
"""Largest random offset of the true mount from its nominal position, per axis, metres."""

TRIPOD_ELEVATION_RAD = np.deg2rad(25.0)
"""Eye-to-hand: how far above the presentation point the tripod camera looks down from."""


class CaptureFailedError(HandEyeError):
    """A simulated camera capture failed (failure injection for tests)."""


def default_camera() -> CameraModel:
    """A 1280x720 camera with a 900 px focal length and mild barrel distortion."""
    return CameraModel.from_focal(
        1280, 720, 900.0, 900.0, 639.5, 359.5, dist=[-0.08, 0.04, 0.0004, -0.0003, 0.0]
    )


def _view_of(setup: Setup, mount: Pose, target_pose: Pose, base_T_flange: Pose) -> Pose:
    if setup is Setup.EYE_IN_HAND:
        return (base_T_flange @ mount).inverse() @ target_pose
    return mount.inverse() @ base_T_flange @ target_pose


class SimCamera:
    """A camera that renders the target from the robot's true pose.

    Args:
        robot: The robot whose true flange pose places the camera or the target.
        camera: Intrinsics and distortion (the image size too).
        target: The target that is rendered.
        setup: Eye-in-hand or eye-to-hand.
        mount: True `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).
        target_pose: True `base_T_target` (eye-in-hand) or `flange_T_target` (eye-to-hand).
        rng: Source of sensor noise.
        noise: Optics and sensor effects (None: sharp and noise-free).
        fail_first: The first `fail_first` captures raise CaptureFailedError.
        margin_m: White border around the printed target, metres.
        background_level: Grey level of the surroundings.
    """

    def __init__(
        self,
        *,
        robot: SimulatedArm,
        camera: CameraModel,
        target: Target,
        setup: Setup,
        mount: Pose,
        target_pose: Pose,
        rng: np.random.Generator,
        noise: ImageNoise | None = None,
        fail_first: int = 0,
        margin_m: float = DEFAULT_MARGIN_M,
        background_level: int = DEFAULT_BACKGROUND_LEVEL,
    ) -> None:
        if int(fail_first) < 0:
            msg = f"sim camera: expected fail_first >= 0, got {fail_first}"
            raise InvalidInputError(msg)
        self.robot = robot
        self.camera = camera
        self.target = target
        self.setup = setup
        self.mount = mount
        self.target_pose = target_pose
        self.noise = noise
        self.margin_m = margin_m
        self.background_level = background_level
        self._rng = rng
        self._fail_remaining = int(fail_first)
        self.n_captures = 0

    def true_camera_T_target(self) -> Pose:
        """Pose of the target in the camera frame at the robot's true pose (ground truth)."""
        return _view_of(self.setup, self.mount, self.target_pose, self.robot.true_flange_pose())

    def capture(self) -> Image:
        """Render the current view, grey uint8 (height, width).

        Raises:
            CaptureFailedError: For each of the first `fail_first` calls.
        """
        self.n_captures += 1
        if self._fail_remaining > 0:
            self._fail_remaining -= 1
            msg = (
                f"simulated capture failure ({self.n_captures} of the first "
                f"{self.n_captures + self._fail_remaining} captures fail)"
            )
            raise CaptureFailedError(msg)
        return render_target(
            self.target,
            self.camera,
            self.true_camera_T_target(),
            rng=self._rng,
            noise=self.noise,
            margin_m=self.margin_m,
            background_level=self.background_level,
        )

    def __repr__(self) -> str:
        return f"SimCamera({self.setup.value}, {self.camera!r}, {self.target!r})"


@dataclass(frozen=True, slots=True, kw_only=True)
class SimScene:
    """A simulated cell with its ground truth.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        robot: The arm (reports measured poses, sits at true ones).
        camera: The rendering camera.
        target: The calibration target.
        mount: True `flange_T_camera` (eye-in-hand) or `base_T_camera` (eye-to-hand).
        target_pose: True `base_T_target` (eye-in-hand) or `flange_T_target` (eye-to-hand).
        look_at_point: Base-frame point the nominal view centres on, metres (the target
            centre for eye-in-hand, where the flange presents the target for eye-to-hand).
        nominal_flange_pose: The flange pose of the nominal (fronto-parallel) view.
    """

    setup: Setup
    robot: SimulatedArm
    camera: SimCamera
    target: Target
    mount: Pose
    target_pose: Pose
    look_at_point: Vec3
    nominal_flange_pose: Pose

    @property
    def camera_model(self) -> CameraModel:
        """The camera's intrinsics."""
        return self.camera.camera

    def flange_pose_for_view(self, camera_T_target: Pose) -> Pose:
        """The `base_T_flange` at which the camera sees the target at `camera_T_target`.

        Computed with the true mount and target pose (the nominal model's pose to command).
        """
        if self.setup is Setup.EYE_IN_HAND:
            return self.target_pose @ camera_T_target.inverse() @ self.mount.inverse()
        return self.mount @ camera_T_target @ self.target_pose.inverse()

    def camera_T_target_at(self, base_T_flange: Pose) -> Pose:
        """The view the camera has when the flange is (truly) at `base_T_flange`."""
        return _view_of(self.setup, self.mount, self.target_pose, base_T_flange)


def _target_centre(target: Target) -> Vec3:
    x0, y0, x1, y1 = target_extent_m(target)
    return np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.0])


def target_outline(target: Target, *, margin_m: float = 0.0, per_edge: int = 8) -> np.ndarray:
    """Points along the edge of the printed target plus `margin_m`, metres, shape (N, 3)."""
    x0, y0, x1, y1 = target_extent_m(target)
    x0, y0, x1, y1 = x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m
    s = np.linspace(0.0, 1.0, per_edge, endpoint=False)
    xs = np.concatenate(
        [x0 + (x1 - x0) * s, np.full_like(s, x1), x1 - (x1 - x0) * s, np.full_like(s, x0)]
    )
    ys = np.concatenate(
        [np.full_like(s, y0), y0 + (y1 - y0) * s, np.full_like(s, y1), y1 - (y1 - y0) * s]
    )
    return np.column_stack([xs, ys, np.zeros_like(xs)])


def _look_at_camera(position: Vec3, point: Vec3) -> np.ndarray:
    """Camera rotation looking from `position` at `point`, image y towards base -z."""
    z = point - position
    z = z / np.linalg.norm(z)
    down = np.array([0.0, 0.0, -1.0])
    if abs(float(z @ down)) > 0.99:
        down = np.array([1.0, 0.0, 0.0])
    y = down - (down @ z) * z
    y /= np.linalg.norm(y)
    return np.column_stack([np.cross(y, z), y, z])


def _random_rotation(rng: np.random.Generator, max_angle_rad: float) -> Pose:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return Pose.from_rotvec(axis * rng.uniform(0.0, max_angle_rad), np.zeros(3))


def make_sim_scene(
    *,
    rng: np.random.Generator,
    setup: Setup = Setup.EYE_IN_HAND,
    robot_model: ArmModel = UR5E,
    target: Target | None = None,
    camera: CameraModel | None = None,
    robot_noise: RobotNoise | None = None,
    image_noise: ImageNoise | None = None,
    view_distance_m: float = DEFAULT_VIEW_DISTANCE_M,
    fail_first: int = 0,
) -> SimScene:
    """Build a cell around the robot's home pose with a randomly perturbed true mount.

    Eye-in-hand: the camera is mounted beside the flange looking along flange +z; the
    target lies flat on the table under the camera's home view. Eye-to-hand: the target is
    held 1 cm in front of the flange facing along flange +z; the tripod camera stands
    `view_distance_m` outward from the home flange position, looking back and down at it,
    and the robot starts at the presenting pose.

    Args:
        rng: Source of the mount, the robot's kinematic error and all noise.
        setup: Eye-in-hand or eye-to-hand.
        robot_model: The arm (UR5E, UR10E, PANDA or a custom model).
        target: The target; a 9x6 chessboard of 30 mm squares when omitted.
        camera: Intrinsics; `default_camera()` when omitted.
        robot_noise: Robot error model; the default `RobotNoise()` when omitted.
        image_noise: Sensor effects; sharp and noise-free when omitted.
        view_distance_m: Camera-to-target distance of the nominal view, metres.
        fail_first: The camera's first `fail_first` captures fail.

    Returns:
        The scene, with the robot at the nominal view.

    Raises:
        InvalidInputError: If the nominal eye-to-hand presenting pose is unreachable.
    """
    board = target if target is not None else Chessboard((9, 6), 0.03)
    cam = camera if camera is not None else default_camera()
    robot = SimRobot(robot_model, rng=rng, noise=robot_noise)
    home = robot_model.flange_pose(robot_model.home_rad)
    centre = _target_centre(board)
    jitter = rng.uniform(-MOUNT_TRANS_JITTER_M, MOUNT_TRANS_JITTER_M, 3)
    tilt = _random_rotation(rng, MOUNT_ROT_MAX_RAD)
    if setup is Setup.EYE_IN_HAND:
        mount = Pose(tilt.rotation, np.array([0.0, 0.06, 0.03]) + jitter)
        base_T_camera = home @ mount
        axis = base_T_camera.rotation[:, 2]
        point = base_T_camera.translation + view_distance_m * axis
        # Board flat on the table (z into the table), x along the camera's x.
        cam_x = base_T_camera.rotation[:, 0]
        yaw = float(np.arctan2(cam_x[1], cam_x[0]))
        c, s = np.cos(yaw), np.sin(yaw)
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag(
            [1.0, -1.0, -1.0]
        )
        target_pose = Pose(rotation, point - rotation @ centre)
        look_at = point
        nominal = home
    else:
        rotation = np.diag([1.0, -1.0, -1.0]) @ tilt.rotation
        target_pose = Pose(rotation, np.array([0.0, 0.0, 0.01]) + jitter - rotation @ centre)
        look_at = home.translation.copy()
        radial = np.array([look_at[0], look_at[1], 0.0])
        radial = radial / max(float(np.linalg.norm(radial)), 1e-9)
        outward = np.cos(TRIPOD_ELEVATION_RAD) * radial + np.sin(TRIPOD_ELEVATION_RAD) * np.array(
            [0.0, 0.0, 1.0]
        )
        position = look_at + (view_distance_m + 0.01) * outward
        mount = Pose(_look_at_camera(position, look_at), position)
        # Present the board fronto-parallel: target axes = camera axes, at the look-at point.
        camera_T_target = Pose(np.eye(3), np.array([0.0, 0.0, view_distance_m]))
        nominal = mount @ camera_T_target @ target_pose.inverse()
        try:
            robot.move_to_pose(nominal)
        except UnreachablePoseError as err:
            msg = f"sim scene: the eye-to-hand presenting pose is unreachable for {robot_model.name}: {err}"
            raise InvalidInputError(msg) from err
    logger.info("sim scene: %s, %s, %s", setup.value, robot_model.name, board)
    return assemble_scene(
        setup=setup,
        robot=robot,
        camera=cam,
        target=board,
        mount=mount,
        target_pose=target_pose,
        rng=rng,
        image_noise=image_noise,
        fail_first=fail_first,
        look_at_point=look_at,
        nominal_flange_pose=nominal,
    )


def assemble_scene(
    *,
    setup: Setup,
    robot: SimulatedArm,
    camera: CameraModel,
    target: Target,
    mount: Pose,
    target_pose: Pose,
    rng: np.random.Generator,
    image_noise: ImageNoise | None,
    fail_first: int,
    look_at_point: Vec3,
    nominal_flange_pose: Pose,
) -> SimScene:
    """A scene around a robot: its rendering camera (from the robot's true pose) and the truth."""
    sim_camera = SimCamera(
        robot=robot,
        camera=camera,
        target=target,
        setup=setup,
        mount=mount,
        target_pose=target_pose,
        rng=rng,
        noise=image_noise,
        fail_first=fail_first,
    )
    return SimScene(
        setup=setup,
        robot=robot,
        camera=sim_camera,
        target=target,
        mount=mount,
        target_pose=target_pose,
        look_at_point=np.asarray(look_at_point, dtype=np.float64),
        nominal_flange_pose=nominal_flange_pose,
    )


def view_geometry(
    scene: SimScene, *, mount: Pose | None = None, target_pose: Pose | None = None
) -> ViewGeometry:
    """The planner's view of a scene: its camera and target, with the true or a guessed mount.

    Args:
        scene: The cell.
        mount: The mount to plan with (default the true one).
        target_pose: The target pose to plan with (default the true one).
    """
    target = scene.target
    return ViewGeometry(
        setup=scene.setup,
        camera=scene.camera_model,
        object_points=target.object_points(np.arange(target.n_corners)),
        mount=scene.mount if mount is None else mount,
        target_pose=scene.target_pose if target_pose is None else target_pose,
        visibility_points=target_outline(target, margin_m=scene.camera.margin_m),
    )


def sample_views(
    scene: SimScene,
    n_views: int,
    *,
    rng: np.random.Generator,
    distance_range_m: tuple[float, float] = (0.35, 0.6),
    tilt_max_rad: float = np.deg2rad(35.0),
    roll_max_rad: float = np.deg2rad(60.0),
    max_draws: int = 2000,
) -> tuple[Pose, ...]:
    """Draw reachable flange poses from which the whole target is in view (using the truth).

    Views look at a point near the target centre from a random direction within
    `tilt_max_rad` of the target normal, at a random distance and roll.

    Returns:
        `n_views` commanded `base_T_flange` poses.

    Raises:
        InvalidInputError: If fewer than `n_views` views are found in `max_draws` draws.
    """
    outline = target_outline(scene.target, margin_m=scene.camera.margin_m)
    centre = _target_centre(scene.target)
    extent = float(np.ptp(outline[:, :2], axis=0).max())
    poses: list[Pose] = []
    for _ in range(max_draws):
        if len(poses) >= n_views:
            break
        tilt = rng.uniform(0.0, tilt_max_rad)
        azimuth = rng.uniform(-np.pi, np.pi)
        direction = np.array(
            [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt)]
        )
        distance = rng.uniform(*distance_range_m)
        look = centre + np.append(rng.uniform(-0.1, 0.1, 2) * extent, 0.0)
        position = centre + distance * direction
        roll = rng.uniform(-roll_max_rad, roll_max_rad)
        z = look - position
        z /= np.linalg.norm(z)
        ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = ref - (ref @ z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        c, s = np.cos(roll), np.sin(roll)
        target_T_camera = Pose(np.column_stack([c * x + s * y, -s * x + c * y, z]), position)
        view = target_T_camera.inverse()
        if not target_in_view(scene.camera_model, view, outline):
            continue
        flange = scene.flange_pose_for_view(view)
        if scene.robot.is_reachable(flange):
            poses.append(flange)
    if len(poses) < n_views:
        msg = (
            f"sample views: found {len(poses)} reachable views with the target in the image "
            f"after {max_draws} draws, expected {n_views}"
        )
        raise InvalidInputError(msg)
    return tuple(poses)


__all__ = [
    "CaptureFailedError",
    "SimCamera",
    "SimScene",
    "assemble_scene",
    "default_camera",
    "make_sim_scene",
    "sample_views",
    "target_outline",
    "view_geometry",
]
