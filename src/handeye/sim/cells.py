"""Corner-level simulated cells with a real arm: joints, DH error, and the determined truth.

`kinematic_cell` drives a `SimRobot` (nominal controller model, true perturbed model) through
reachable views of a simulated cell and projects the target's corners from the true flange
pose with Gaussian pixel noise: the images are skipped, everything else (joints, reported
poses, kinematic error, repeatability) is as in `handeye demo`. Tests and benchmarks use it
to score solvers against the mount the data determine (`determined_truth`).

Conventions:
    The determined mount and target pose fold in the parts of the DH error no hand-eye data
    can separate from them (`handeye.kinematics.calibration.determined_split`: true
    `FK(q) = B FK_g(q) E`): eye-in-hand `flange_T_camera = E @ mount`, `base_T_target =
    B^-1 @ target`; eye-to-hand `base_T_camera = B^-1 @ mount`, `flange_T_target = E @ target`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel, UnreachablePoseError
from handeye.kinematics.calibration import determined_split
from handeye.kinematics.scara import GantryModel, ScaraModel
from handeye.setup import Setup
from handeye.sim.noise import RobotNoise
from handeye.sim.planar import (
    BOARD_CENTRE_XY_M,
    SCARA_REPEATABILITY_M,
    SCARA_ROT_NOISE_RAD,
    VIEW_RADIUS_M,
    planar_board,
    planar_geometry,
)
from handeye.sim.scene import SimScene, default_camera, make_sim_scene, sample_views
from handeye.targets.base import Detection


def determined_truth(
    setup: Setup, nominal: ArmModel, true: ArmModel, mount: Pose, target_pose: Pose
) -> tuple[Pose, Pose]:
    """The mount and target pose the data determine (module docstring).

    Returns:
        (mount, target pose), same frames as the physical ones.
    """
    before, after, _ = determined_split(nominal, true)
    if setup is Setup.EYE_IN_HAND:
        return after @ mount, before.inverse() @ target_pose
    return before.inverse() @ mount, after @ target_pose


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class KinematicCell:
    """A simulated capture at corner level, with its truth.

    Attributes:
        scene: The simulated cell (robot with its true model, camera, target, true mount).
        base_T_flange: The poses the controller reported, one per frame.
        joints_rad: The joint positions it reported, one (n,) array per frame.
        true_base_T_flange: Where the flange really was.
        detections: Projected corners with pixel noise.
        mount: The mount the data determine.
        target_pose: The target pose the data determine.
    """

    scene: SimScene
    base_T_flange: tuple[Pose, ...]
    joints_rad: tuple[np.ndarray, ...]
    true_base_T_flange: tuple[Pose, ...]
    detections: tuple[Detection, ...]
    mount: Pose
    target_pose: Pose

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        return self.scene.setup

    @property
    def camera(self) -> CameraModel:
        """The camera's intrinsics."""
        return self.scene.camera_model


def kinematic_cell(
    *,
    rng: np.random.Generator,
    setup: Setup = Setup.EYE_IN_HAND,
    robot_model: ArmModel,
    n_poses: int = 20,
    pixel_noise_px: float = 0.02,
    robot_noise: RobotNoise | None = None,
) -> KinematicCell:
    """Simulate a capture of `n_poses` reachable views (module docstring).

    Args:
        rng: Source of the cell, the arm's DH error, the views and all noise.
        setup: Eye-in-hand or eye-to-hand.
        robot_model: The arm's nominal model.
        n_poses: Views to capture.
        pixel_noise_px: Corner noise per coordinate, pixels.
        robot_noise: The arm's error model (default `RobotNoise()`: DH error and repeatability).

    Raises:
        InvalidInputError: If too few reachable views are found.
        UnreachablePoseError: If the nominal IK of a drawn view fails when the arm moves there
            (rare; another seed draws other views).
    """
    scene = make_sim_scene(rng=rng, setup=setup, robot_model=robot_model, robot_noise=robot_noise)
    views = sample_views(scene, n_poses, rng=rng)
    robot = scene.robot
    ids = np.arange(scene.target.n_corners)
    object_points = scene.target.object_points(ids)
    reported: list[Pose] = []
    joints: list[np.ndarray] = []
    true: list[Pose] = []
    detections: list[Detection] = []
    for flange in views:
        robot.move_to_pose(flange)
        reported.append(robot.measured_flange_pose())
        joints.append(robot.measured_joints_rad)
        at = robot.true_flange_pose()
        true.append(at)
        pixels = scene.camera_model.project_target(scene.camera_T_target_at(at), object_points)
        pixels = pixels + rng.normal(0.0, pixel_noise_px, pixels.shape)
        detections.append(Detection(ids, pixels, object_points))
    mount, target_pose = determined_truth(
        setup, robot.model, robot.true_model, scene.mount, scene.target_pose
    )
    return KinematicCell(
        scene=scene,
        base_T_flange=tuple(reported),
        joints_rad=tuple(joints),
        true_base_T_flange=tuple(true),
        detections=tuple(detections),
        mount=mount,
        target_pose=target_pose,
    )


MAX_DRAWS_PER_VIEW = 200
"""Draws per wanted view before a motion cell gives up."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class MotionCell:
    """A corner-level capture with a SCARA arm or a gantry, and its truth.

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        camera: The camera's intrinsics.
        base_T_flange: The poses the controller reported (its kinematics at the joints).
        joints: The joints per frame (SCARA q1, q2 rad, d3 m, q4 rad; gantry x, y, z m).
        true_base_T_flange: Where the flange really was (reported pose with repeatability).
        detections: Projected corners with pixel noise.
        mount: The true `flange_T_camera` / `base_T_camera`.
        target_pose: The true `base_T_target` / `flange_T_target`.
    """

    setup: Setup
    camera: CameraModel
    base_T_flange: tuple[Pose, ...]
    joints: tuple[np.ndarray, ...]
    true_base_T_flange: tuple[Pose, ...]
    detections: tuple[Detection, ...]
    mount: Pose
    target_pose: Pose


def motion_cell(
    *,
    rng: np.random.Generator,
    setup: Setup = Setup.EYE_IN_HAND,
    robot: ScaraModel | GantryModel,
    n_poses: int = 20,
    pixel_noise_px: float = 0.05,
    repeatability_m: float = SCARA_REPEATABILITY_M,
    rot_noise_rad: float = SCARA_ROT_NOISE_RAD,
) -> MotionCell:
    """Simulate a SCARA or gantry capture at corner level (flange z always along base -z).

    Eye-in-hand: the camera looks down at a 8x5 chessboard (`handeye.sim.planar.planar_board`) of 20 mm squares lying on the table
    (its origin 0-2 cm above the base plane); eye-to-hand: the board is held under the flange
    and a camera on the table looks up at it. The views are drawn around the board (flange
    within `VIEW_RADIUS_M`, anywhere in the upper two thirds of the stroke; the SCARA's yaw
    within +-90 deg) and kept when every corner is in the image.

    Raises:
        InvalidInputError: If too few views with the whole board in the image are found.
    """
    board = planar_board()
    camera = default_camera()
    scara = isinstance(robot, ScaraModel)
    centre_xy = np.array(BOARD_CENTRE_XY_M)
    mount, target = planar_geometry(rng, setup, board)
    ids = np.arange(board.n_corners)
    object_points = board.object_points(ids)
    z_low, z_high = robot.z_range_m
    z_low = z_high - 2.0 * (z_high - z_low) / 3.0
    reported: list[Pose] = []
    true: list[Pose] = []
    joints: list[np.ndarray] = []
    detections: list[Detection] = []
    for _ in range(MAX_DRAWS_PER_VIEW * n_poses):
        if len(reported) == n_poses:
            break
        xy = centre_xy + rng.uniform(-VIEW_RADIUS_M, VIEW_RADIUS_M, 2)
        z = rng.uniform(z_low, z_high)
        yaw = rng.uniform(-np.pi / 2, np.pi / 2) if scara else 0.0
        try:
            q = robot.inverse(float(xy[0]), float(xy[1]), z, yaw)
        except UnreachablePoseError:
            continue
        flange = robot.flange_pose(q)
        noise = Pose.from_rotvec(
            rng.normal(0.0, rot_noise_rad, 3), rng.normal(0.0, repeatability_m, 3)
        )
        at = flange @ noise
        if setup is Setup.EYE_IN_HAND:
            camera_T_target = (at @ mount).inverse() @ target
        else:
            camera_T_target = mount.inverse() @ at @ target
        points = camera_T_target.apply(object_points)
        if np.any(points[:, 2] < 0.05):
            continue
        pixels = camera.project_target(camera_T_target, object_points)
        width, height = camera.width, camera.height
        if (
            np.any(pixels < 0.0)
            or np.any(pixels[:, 0] > width - 1)
            or np.any(pixels[:, 1] > height - 1)
        ):
            continue
        pixels = pixels + rng.normal(0.0, pixel_noise_px, pixels.shape)
        reported.append(flange)
        true.append(at)
        joints.append(q)
        detections.append(Detection(ids, pixels, object_points))
    if len(reported) < n_poses:
        msg = f"motion cell: expected {n_poses} views with the whole board in the image, got {len(reported)}"
        raise InvalidInputError(msg)
    return MotionCell(
        setup=setup,
        camera=camera,
        base_T_flange=tuple(reported),
        joints=tuple(joints),
        true_base_T_flange=tuple(true),
        detections=tuple(detections),
        mount=mount,
        target_pose=target,
    )


__all__ = ["KinematicCell", "MotionCell", "determined_truth", "kinematic_cell", "motion_cell"]
