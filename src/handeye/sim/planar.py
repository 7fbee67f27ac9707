"""Simulated SCARA and gantry cells: a robot whose flange only turns about base z, or not at all.

`PlanarSimRobot` drives a `handeye.kinematics.scara` model (closed-form inverse kinematics) with
the `SimRobot` interface the adapters and the session use; `make_planar_scene` builds a cell
around it (a camera looking along base z at a board on the table, or a camera on the table
looking up at a board held under the flange); `planar_views` plans the poses such a robot can
take: flange positions around the board, any height in the upper two thirds of the stroke, a
SCARA's yaw within +-90 degrees, kept when the planner's guess of the cell predicts the whole
board in the image.

Conventions:
    The controller reports the nominal forward kinematics of the commanded joints (these arms
    have no DH model here, so no kinematic error); the flange really sits at that pose composed
    with a per-move repeatability error in the flange frame (`SCARA_REPEATABILITY_M`,
    `SCARA_ROT_NOISE_RAD`; zero without realistic noise). Frames as `handeye.sim.scene`.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from typing import Any

import numpy as np

from handeye._types import Vector
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics.arm import UnreachablePoseError, UnreachableReason
from handeye.kinematics.scara import (
    DESKTOP_GANTRY,
    EPSON_GX4_C351S,
    FLANGE_DOWN,
    GantryModel,
    ScaraModel,
)
from handeye.planning import ViewGeometry
from handeye.sim.noise import ImageNoise
from handeye.sim.robot import SimArmBase
from handeye.sim.scene import SimScene, assemble_scene, default_camera
from handeye.targets.chessboard import Chessboard

logger = logging.getLogger(__name__)

PLANAR_ROBOTS: dict[str, ScaraModel | GantryModel] = {
    "scara": EPSON_GX4_C351S,
    "gantry": DESKTOP_GANTRY,
}
"""The simulator's `--robot` names of the robots without a rotation about two axes."""

ISO_PLANE_SIGMAS = 3.2
"""An ISO 9283 +- repeatability in a plane is about this many sigma of each axis's error
(the radius holding 99.7 % of a 2-D Gaussian)."""

ISO_AXIS_SIGMAS = 2.6
"""The same along one axis (the ISO 9283 figure of one coordinate)."""

SCARA_REPEATABILITY_M = np.array([0.01e-3 / ISO_PLANE_SIGMAS] * 2 + [0.01e-3 / ISO_AXIS_SIGMAS])
"""Per-move random flange translation, metres, per flange axis x, y, z: the Epson GX4-C351S
datasheet's +-0.01 mm for joints 1 + 2 (in the plane) and +-0.01 mm for joint 3 (along z)."""

SCARA_ROT_NOISE_RAD = np.full(3, float(np.deg2rad(0.005 / ISO_AXIS_SIGMAS)))
"""Per-move random flange rotation, radians, per flange axis: the datasheet's +-0.005 deg for
joint 4 (about z). The shaft's tilt (about x and y) has no datasheet figure; it is given the
same (0.002 deg)."""

FLANGE_DOWN_TOL_RAD = 1e-6
"""A commanded flange z axis further than this from base -z is unreachable."""

VIEW_RADIUS_M = 0.10
"""Horizontal spread of the planned flange positions about the board, metres."""

MOTION_TILT_RAD = 0.12
"""Largest tilt of the simulated camera (or held board) away from the flange axis."""

BOARD_CENTRE_XY_M = (0.25, 0.0)
"""Where the board lies (eye-in-hand) or is presented (eye-to-hand), base frame, metres."""


def planar_board() -> Chessboard:
    """The planar cells' board: 8x5 inner corners, 20 mm squares (fits a SCARA's view).

    Not symmetric under a half turn (8 and 5 differ in parity), so every detection's numbering
    is unambiguous: the pipeline's check of symmetric boards needs a closed-form solve, which
    one-axis motions do not allow.
    """
    return Chessboard((8, 5), 0.02)


class PlanarSimRobot(SimArmBase):
    """A simulated SCARA or gantry with the `SimRobot` interface (module docstring).

    Args:
        model: The arm's kinematics.
        rng: Source of the per-move noise.
        repeatability_m: Per-move flange translation noise per axis, metres.
        rot_noise_rad: Per-move flange rotation noise per axis, radians.
    """

    model: ScaraModel | GantryModel

    def __init__(
        self,
        model: ScaraModel | GantryModel,
        *,
        rng: np.random.Generator,
        repeatability_m: float | Vector = SCARA_REPEATABILITY_M,
        rot_noise_rad: float | Vector = SCARA_ROT_NOISE_RAD,
    ) -> None:
        self.model = model
        self._rng = rng
        self._sigma = (
            np.broadcast_to(np.asarray(rot_noise_rad, dtype=np.float64), (3,)).copy(),
            np.broadcast_to(np.asarray(repeatability_m, dtype=np.float64), (3,)).copy(),
        )
        x, y = BOARD_CENTRE_XY_M
        self._joints = model.inverse(x, y, model.z_range_m[1], 0.0)
        self._repeat = Pose.identity()
        self.n_moves = 0

    @property
    def true_model(self) -> ScaraModel | GantryModel:
        """The arm's kinematics (no kinematic error is simulated)."""
        return self.model

    @property
    def joints_rad(self) -> Vector:
        """Commanded joints (SCARA q1, q2 rad, d3 m, q4 rad; gantry x, y, z m), a copy."""
        return np.array(self._joints)

    @property
    def measured_joints_rad(self) -> Vector:
        """What the encoders report (the commanded joints), a copy."""
        return np.array(self._joints)

    def solve(self, base_T_flange: Pose) -> Vector:
        """Joints that reach a flange pose (its z axis must point down, base -z).

        Raises:
            UnreachablePoseError: If the pose is tilted, outside the reach or the limits.
        """
        rotation = base_T_flange.rotation
        tilt = float(np.arccos(np.clip(-rotation[2, 2], -1.0, 1.0)))
        if tilt > FLANGE_DOWN_TOL_RAD:
            msg = (
                f"{self.model.name}: the flange only points down (base -z), the pose is tilted "
                f"{np.degrees(tilt):.2f} deg from it"
            )
            raise UnreachablePoseError(msg, reason=UnreachableReason.NO_SOLUTION)
        yaw = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
        x, y, z = (float(v) for v in base_T_flange.translation)
        if isinstance(self.model, GantryModel):
            if abs(yaw) > FLANGE_DOWN_TOL_RAD:
                msg = f"{self.model.name}: the flange cannot turn (yaw {np.degrees(yaw):.2f} deg)"
                raise UnreachablePoseError(msg, reason=UnreachableReason.NO_SOLUTION)
            yaw = 0.0
        return self.model.inverse(x, y, z, yaw)

    def move_to_pose(self, base_T_flange: Pose) -> Vector:
        """Move so that the controller reports `base_T_flange`; returns the joints.

        Raises:
            UnreachablePoseError: If the pose is unreachable (the robot does not move).
        """
        joints = self.solve(base_T_flange)
        self._arrive(joints)
        return joints

    def move_linear(self, base_T_flange: Pose) -> tuple[Vector, ...]:
        """Move to `base_T_flange` (the axes interpolate; the path is not checked here).

        Raises:
            UnreachablePoseError: If the goal is unreachable.
        """
        return (self.move_to_pose(base_T_flange),)

    def move_to_joints(self, joints_rad: Any) -> tuple[Vector, ...]:
        """Move to joints (4 for a SCARA, 3 for a gantry), checked against the reach.

        Raises:
            InvalidInputError: If the joint count is wrong.
            UnreachablePoseError: If the joints are outside the reach or the limits.
        """
        joints = np.asarray(joints_rad, dtype=np.float64).reshape(-1)
        expected = 4 if isinstance(self.model, ScaraModel) else 3
        if joints.shape != (expected,):
            msg = f"{self.model.name}: expected {expected} joints, got {joints.shape[0]}"
            raise InvalidInputError(msg)
        self.solve(self.model.flange_pose(joints))
        self._arrive(joints)
        return (joints,)

    def _arrive(self, joints: Vector) -> None:
        self._joints = np.array(joints, dtype=np.float64)
        rot, trans = self._sigma
        self._repeat = Pose.from_rotvec(
            self._rng.normal(0.0, 1.0, 3) * rot if np.any(rot > 0) else np.zeros(3),
            self._rng.normal(0.0, 1.0, 3) * trans if np.any(trans > 0) else np.zeros(3),
        )
        self.n_moves += 1

    def __repr__(self) -> str:
        return f"PlanarSimRobot({self.model.name}, joints={np.round(self._joints, 4).tolist()})"


def _tilt(rng: np.random.Generator, max_angle_rad: float) -> Any:
    axis = np.array([*rng.normal(size=2), 0.0])
    axis /= np.linalg.norm(axis)
    return Pose.from_rotvec(axis * rng.uniform(0.3, 1.0) * max_angle_rad, np.zeros(3)).rotation


def planar_geometry(rng: np.random.Generator, setup: Setup, board: Chessboard) -> tuple[Pose, Pose]:
    """The true mount and target pose of a planar cell (camera looking along base z).

    Eye-in-hand: the camera sits 6 cm below the flange beside the shaft, looking down; the
    board lies on the table at `BOARD_CENTRE_XY_M`, its origin 0-2 cm above the base plane.
    Eye-to-hand: the board is held 3 cm below the flange facing down; the camera stands on the
    table 0-4 cm above the base plane looking up at it.

    Returns:
        (mount, target pose).
    """
    cols, rows = board.inner_corners
    half = np.array(
        [(cols - 1) * board.square_size_m / 2.0, (rows - 1) * board.square_size_m / 2.0, 0.0]
    )
    centre = np.array(BOARD_CENTRE_XY_M)
    if setup is Setup.EYE_IN_HAND:
        mount = Pose(
            _tilt(rng, MOTION_TILT_RAD),
            np.array([0.04, 0.01, 0.06]) + rng.uniform(-0.01, 0.01, 3),
        )
        yaw = Pose.from_rotvec([0.0, 0.0, rng.uniform(-np.pi, np.pi)], np.zeros(3)).rotation
        rotation = FLANGE_DOWN @ yaw
        target = Pose(rotation, np.array([*centre, rng.uniform(0.0, 0.02)]) - rotation @ half)
        return mount, target
    rotation = FLANGE_DOWN @ _tilt(rng, MOTION_TILT_RAD)
    target = Pose(
        rotation, np.array([0.0, 0.0, 0.03]) + rng.uniform(-0.01, 0.01, 3) - rotation @ half
    )
    cam_rotation = np.diag([1.0, -1.0, -1.0]) @ FLANGE_DOWN @ _tilt(rng, MOTION_TILT_RAD)
    mount = Pose(cam_rotation, np.array([*centre, rng.uniform(0.0, 0.04)]))
    return mount, target


def make_planar_scene(
    *,
    rng: np.random.Generator,
    setup: Setup,
    robot_model: ScaraModel | GantryModel,
    realistic_noise: bool = True,
    image_noise: ImageNoise | None = None,
    fail_first: int = 0,
) -> SimScene:
    """Build a SCARA or gantry cell (module docstring) with the robot above the board.

    Args:
        rng: Source of the mount, the board's place and all noise.
        setup: Eye-in-hand or eye-to-hand.
        robot_model: The arm.
        realistic_noise: Robot repeatability (else a perfect robot).
        image_noise: Sensor effects; sharp and noise-free when omitted.
        fail_first: The camera's first `fail_first` captures fail.
    """
    board = planar_board()
    mount, target_pose = planar_geometry(rng, setup, board)
    robot = PlanarSimRobot(
        robot_model,
        rng=rng,
        repeatability_m=SCARA_REPEATABILITY_M if realistic_noise else 0.0,
        rot_noise_rad=SCARA_ROT_NOISE_RAD if realistic_noise else 0.0,
    )
    home = robot.measured_flange_pose()
    return assemble_scene(
        setup=setup,
        robot=robot,
        camera=default_camera(),
        target=board,
        mount=mount,
        target_pose=target_pose,
        rng=rng,
        image_noise=image_noise,
        fail_first=fail_first,
        look_at_point=(
            np.array([*BOARD_CENTRE_XY_M, 0.0]) if setup is Setup.EYE_IN_HAND else home.translation
        ),
        nominal_flange_pose=home,
    )


MAX_MISSES = 20_000
"""Draws in a row without a view in the image after which a plan ends."""


def planar_views(
    geometry: ViewGeometry, model: ScaraModel | GantryModel, rng: np.random.Generator
) -> Iterator[Pose]:
    """Flange poses a SCARA or gantry can take that the guess predicts in view.

    Ends after `MAX_MISSES` draws in a row without one (a cell the guess puts out of reach).
    """
    z_low, z_high = model.z_range_m
    z_low = z_high - 2.0 * (z_high - z_low) / 3.0
    centre = np.array(BOARD_CENTRE_XY_M)
    scara = isinstance(model, ScaraModel)
    misses = 0
    while misses < MAX_MISSES:
        misses += 1
        xy = centre + rng.uniform(-VIEW_RADIUS_M, VIEW_RADIUS_M, 2)
        yaw = rng.uniform(-np.pi / 2, np.pi / 2) if scara else 0.0
        try:
            joints = model.inverse(float(xy[0]), float(xy[1]), rng.uniform(z_low, z_high), yaw)
        except UnreachablePoseError:
            continue
        flange = model.flange_pose(joints)
        if geometry.sees_target(flange):
            misses = 0
            yield flange


__all__ = [
    "BOARD_CENTRE_XY_M",
    "PLANAR_ROBOTS",
    "SCARA_REPEATABILITY_M",
    "SCARA_ROT_NOISE_RAD",
    "PlanarSimRobot",
    "make_planar_scene",
    "planar_board",
    "planar_geometry",
    "planar_views",
]
