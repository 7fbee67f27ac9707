"""Corner-level simulated cells with a real arm: joints, DH error, and the determined truth.

`kinematic_cell` drives a `SimRobot` (nominal controller model, true perturbed model) through
reachable views of a simulated cell and projects the target's corners from the true flange
pose with Gaussian pixel noise: the images are skipped, everything else (joints, reported
poses, kinematic error, repeatability) is as in `handeye demo`. Tests and benchmarks use it
to score solvers against the mount the data determine (`determined_truth`). `motion_cell` does
the same with a SCARA arm or a gantry (`handeye.sim.planar`).

Conventions:
    The determined mount and target pose fold in the parts of the DH error no hand-eye data
    can separate from them (`handeye.kinematics.corrections.determined_split`: true
    `FK(q) = B FK_g(q) E`): eye-in-hand `flange_T_camera = E @ mount`, `base_T_target =
    B^-1 @ target`; eye-to-hand `base_T_camera = B^-1 @ mount`, `flange_T_target = E @ target`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel
from handeye.kinematics.corrections import determined_split
from handeye.kinematics.scara import GantryModel, ScaraModel
from handeye.sim.noise import RobotNoise
from handeye.sim.planar import make_planar_scene, planar_views
from handeye.sim.scene import SimScene, make_sim_scene, sample_views, view_geometry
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


def scene_truth(scene: SimScene) -> tuple[Pose, Pose]:
    """The mount and target pose a simulated scene's data determine.

    With an arm model, `determined_truth` of its nominal and true models (the part of the DH
    error no data separate from the mount folded in); otherwise the physical ones.
    """
    robot = scene.robot
    if not isinstance(robot.model, ArmModel) or not isinstance(robot.true_model, ArmModel):
        return scene.mount, scene.target_pose
    return determined_truth(
        scene.setup, robot.model, robot.true_model, scene.mount, scene.target_pose
    )


def truth_document(scene: SimScene) -> dict[str, Any]:
    """`truth.json` of a simulated session: the physical mount and what the data determine.

    Keys: `setup`, the mount's name (`flange_T_camera` or `base_T_camera`, 4x4 rows, metres)
    and `determined` with the mount and the target pose the data determine.
    """
    from handeye.io.results import pose_to_list

    setup = scene.setup
    mount, target = scene_truth(scene)
    return {
        "setup": setup.value,
        setup.mount_name: pose_to_list(scene.mount),
        "determined": {
            setup.mount_name: pose_to_list(mount),
            setup.target_name: pose_to_list(target),
        },
    }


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
    mount, target_pose = determined_truth(
        setup, robot.model, robot.true_model, scene.mount, scene.target_pose
    )
    return _captured(scene, views, rng, pixel_noise_px, mount, target_pose)


def _captured(
    scene: SimScene,
    views: Sequence[Pose],
    rng: np.random.Generator,
    pixel_noise_px: float,
    mount: Pose,
    target_pose: Pose,
) -> KinematicCell:
    """Move the scene's robot through `views` and project the corners with pixel noise."""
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
    return KinematicCell(
        scene=scene,
        base_T_flange=tuple(reported),
        joints_rad=tuple(joints),
        true_base_T_flange=tuple(true),
        detections=tuple(detections),
        mount=mount,
        target_pose=target_pose,
    )


def motion_cell(
    *,
    rng: np.random.Generator,
    setup: Setup = Setup.EYE_IN_HAND,
    robot: ScaraModel | GantryModel,
    n_poses: int = 20,
    pixel_noise_px: float = 0.05,
) -> KinematicCell:
    """Simulate a SCARA or gantry capture at corner level (`handeye.sim.planar`'s cell).

    The views are `planar_views` of the true cell (the whole board in the image); the robot
    has repeatability noise (`SCARA_REPEATABILITY_M`, `SCARA_ROT_NOISE_RAD`) and no DH model,
    so the mount and target pose the data determine are the physical ones; `joints_rad` are
    SCARA (q1, q2 rad, d3 m, q4 rad) or gantry (x, y, z m).

    Raises:
        InvalidInputError: If fewer than `n_poses` views with the board in the image are found.
    """
    scene = make_planar_scene(rng=rng, setup=setup, robot_model=robot)
    views = list(itertools.islice(planar_views(view_geometry(scene), robot, rng), n_poses))
    if len(views) < n_poses:
        msg = f"motion cell: expected {n_poses} views with the board in the image, got {len(views)}"
        raise InvalidInputError(msg)
    return _captured(scene, views, rng, pixel_noise_px, scene.mount, scene.target_pose)


__all__ = [
    "KinematicCell",
    "determined_truth",
    "kinematic_cell",
    "motion_cell",
    "scene_truth",
    "truth_document",
]
