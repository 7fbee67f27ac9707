"""A Cramér-Rao bound of the mount computed here, independently of the estimator's own code.

The bound is the inverse Fisher information of the corner pixels for the 12 pose parameters
(the mount and the target pose), from central finite differences of the camera's projection of
every corner (`CameraModel.project`). None of the bundle's model, data packing or normal
equations (`build_data`, `linearize`, `ChainAt`, `fisher_information`, `view_information`) is
used.

Robot noise is the simulator's (`handeye.sim.synthetic`): a measured flange pose is the true
one moved in the flange frame, `measured = true @ Pose.from_rotvec(N(0, rot), N(0, trans))`.
That noise is one draw per frame shared by all of the frame's corners, so it is eliminated
exactly (to first order) by giving each frame's pixels the covariance
`sigma_px^2 I + J_d diag(rot^2, trans^2) J_d^T`, J_d the pixels' derivative by the frame's
flange perturbation.

Parameters (the estimator's conventions): rotations perturb on the left (`exp(w) R`, axes of
the parent frame), translations add. Order: mount rotation, mount translation, target rotation,
target translation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.geometry import Pose

FD_STEP = 1e-6
"""Finite-difference step, radians and metres."""


def perturbed(pose: Pose, delta: np.ndarray) -> Pose:
    """The pose moved by a left rotation delta[:3] (rad) and a translation delta[3:] (m)."""
    rotation = Rotation.from_rotvec(delta[:3]).as_matrix() @ pose.rotation
    return Pose(rotation, pose.translation + delta[3:])


def camera_T_target(setup: Setup, flange: Pose, mount: Pose, target: Pose) -> Pose:
    """The camera's view of the target: eye-in-hand (mount flange_T_camera, target
    base_T_target) or eye-to-hand (mount base_T_camera, target flange_T_target)."""
    if setup is Setup.EYE_IN_HAND:
        return (flange @ mount).inverse() @ target
    return mount.inverse() @ flange @ target


def _frame_pixels(
    setup: Setup,
    camera: CameraModel,
    points: np.ndarray,
    flange: Pose,
    mount: Pose,
    target: Pose,
) -> np.ndarray:
    view = camera_T_target(setup, flange, mount, target)
    return np.asarray(camera.project(view.apply(points))).reshape(-1)


def _central(function: object, n: int) -> np.ndarray:
    """Columns of the central finite-difference Jacobian of function(step) at step = 0."""
    columns = []
    for k in range(n):
        step = np.zeros(n)
        step[k] = FD_STEP
        columns.append((function(step) - function(-step)) / (2.0 * FD_STEP))  # type: ignore[operator]
    return np.stack(columns, axis=1)


def chain_information(
    setup: Setup,
    camera: CameraModel,
    points: np.ndarray,
    flanges: Sequence[Callable[[np.ndarray], Pose]],
    n_extra: int,
    mount: Pose,
    target: Pose,
    *,
    pixel_px: float,
    robot_trans_m: float = 0.0,
    robot_rot_rad: float = 0.0,
) -> np.ndarray:
    """The (12 + n_extra)-square Fisher information of the mount, the target pose and
    `n_extra` parameters of the flange poses: frame i's true flange is `flanges[i](extra)`
    (before its robot noise), evaluated here at extra = 0."""
    robot_var = np.array([robot_rot_rad**2] * 3 + [robot_trans_m**2] * 3)
    n = 12 + n_extra
    information = np.zeros((n, n))
    for flange_of in flanges:
        flange = flange_of(np.zeros(n_extra))

        def pixels(
            theta: np.ndarray, flange_of: Callable[[np.ndarray], Pose] = flange_of
        ) -> np.ndarray:
            return _frame_pixels(
                setup,
                camera,
                points,
                flange_of(theta[12:]),
                perturbed(mount, theta[:6]),
                perturbed(target, theta[6:12]),
            )

        def robot(delta: np.ndarray, flange: Pose = flange) -> np.ndarray:
            moved = flange @ Pose.from_rotvec(delta[:3], delta[3:])
            return _frame_pixels(setup, camera, points, moved, mount, target)

        jac = _central(pixels, n)
        cov = pixel_px**2 * np.eye(jac.shape[0])
        if robot_var.any():
            j_robot = _central(robot, 6)
            cov += j_robot @ np.diag(robot_var) @ j_robot.T
        information += jac.T @ np.linalg.solve(cov, jac)
    return information


def pose_information(
    setup: Setup,
    camera: CameraModel,
    points: np.ndarray,
    base_T_flange: Sequence[Pose],
    mount: Pose,
    target: Pose,
    *,
    pixel_px: float,
    robot_trans_m: float = 0.0,
    robot_rot_rad: float = 0.0,
) -> np.ndarray:
    """The 12x12 Fisher information of the mount and target pose (see the module docstring)."""
    return chain_information(
        setup,
        camera,
        points,
        [lambda _, flange=flange: flange for flange in base_T_flange],
        0,
        mount,
        target,
        pixel_px=pixel_px,
        robot_trans_m=robot_trans_m,
        robot_rot_rad=robot_rot_rad,
    )


def mount_bound(
    setup: Setup,
    camera: CameraModel,
    points: np.ndarray,
    base_T_flange: Sequence[Pose],
    mount: Pose,
    target: Pose,
    *,
    pixel_px: float,
    robot_trans_m: float = 0.0,
    robot_rot_rad: float = 0.0,
) -> np.ndarray:
    """The mount's 6x6 Cramér-Rao bound (rotation rad, translation m)."""
    information = pose_information(
        setup,
        camera,
        points,
        base_T_flange,
        mount,
        target,
        pixel_px=pixel_px,
        robot_trans_m=robot_trans_m,
        robot_rot_rad=robot_rot_rad,
    )
    return np.asarray(np.linalg.inv(information)[:6, :6])


def mount_error(estimate: Pose, truth: Pose) -> np.ndarray:
    """(rotation rad about the parent axes, translation m) of estimate against truth."""
    rot = Rotation.from_matrix(estimate.rotation @ truth.rotation.T).as_rotvec()
    return np.concatenate([rot, estimate.translation - truth.translation])


__all__ = [
    "camera_T_target",
    "chain_information",
    "mount_bound",
    "mount_error",
    "perturbed",
    "pose_information",
]
