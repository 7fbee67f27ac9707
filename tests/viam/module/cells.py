"""Simulated cells for the reply tests: an arm with DH error, and one that turns about one axis.

Both are `helpers.viam_sim.SimCell`s (the same SDK resources as `make_cell`'s) over other
scenes: `dh_error_cell` a UR5e whose true DH table differs from the nominal one (its reported
flange poses are off by up to a millimetre; the joints it reports are exact), `one_axis_cell`
a perfect arm whose views all turn about the vertical through the target centre (one-axis
motion: the mount's translation along that axis is not determined by the data).
"""

from __future__ import annotations

import numpy as np

from handeye.geometry import Pose
from handeye.sim import RobotNoise, SimScene, make_sim_scene, sample_views
from helpers.viam_sim import SimArm, SimCameraResource, SimCell, SimMotion

DH_ERROR = RobotNoise(
    repeatability_trans_sigma_m=0.0,
    repeatability_rot_sigma_rad=0.0,
    dh_length_sigma_m=2e-4,
    dh_angle_sigma_rad=3e-4,
)
"""Fixed DH error only (0.2 mm lengths, 0.017 deg angles): kinematic calibration can remove it."""

ONE_AXIS_TURNS_DEG = (-40.0, -25.0, -10.0, 5.0, 20.0, 35.0, -30.0, 15.0)
"""Turns of the nominal view about the vertical through the target centre."""


def _cell(scene: SimScene, views: tuple[Pose, ...]) -> SimCell:
    return SimCell(
        scene=scene,
        arm=SimArm("arm", scene),
        camera=SimCameraResource("cam", scene),
        motion=SimMotion("motion", scene),
        views=views,
    )


def dh_error_cell(*, seed: int = 5, n_views: int = 20) -> SimCell:
    """An eye-in-hand UR5e with `DH_ERROR`, `n_views` views of the whole target."""
    rng = np.random.default_rng(seed)
    scene = make_sim_scene(rng=rng, robot_noise=DH_ERROR)
    return _cell(scene, sample_views(scene, n_views, rng=rng))


def one_axis_cell(*, seed: int = 5) -> SimCell:
    """A perfect eye-in-hand arm whose views turn about one (vertical) axis, a few cm apart."""
    scene = make_sim_scene(rng=np.random.default_rng(seed), robot_noise=RobotNoise.none())
    centre = np.asarray(scene.look_at_point)
    views = []
    for k, turn in enumerate(np.deg2rad(ONE_AXIS_TURNS_DEG)):
        shift = np.array([0.03 * np.cos(k), 0.03 * np.sin(k), 0.02 * (k % 3 - 1)])
        about_centre = Pose.from_rotvec([0.0, 0.0, turn], centre + shift) @ Pose.from_rotvec(
            [0.0, 0.0, 0.0], -centre
        )
        views.append(about_centre @ scene.nominal_flange_pose)
    return _cell(scene, tuple(views))


__all__ = ["DH_ERROR", "ONE_AXIS_TURNS_DEG", "dh_error_cell", "one_axis_cell"]
