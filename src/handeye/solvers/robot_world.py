"""Robot-world hand-eye methods (SHAH, LI) via OpenCV `calibrateRobotWorldHandEye`.

These solve the mount and the target pose together from absolute poses (no relative motions).

Conventions:
    The chain is `Y = G_i @ X @ C_i` (see `handeye.solvers.chain`). Rearranged,
    `C_i @ inv(Y) = inv(X) @ inv(G_i)`, which is OpenCV's `A_i X' = Z' B_i` with

    - `A_i` = `R/t_world2cam` = `C_i = camera_T_target[i]` (OpenCV's "world" is the target),
    - `B_i` = `R/t_base2gripper` = `inv(G_i)`,
    - outputs `base2world` = `X' = inv(Y)` and `gripper2cam` = `Z' = inv(X)`.

    Eye-in-hand: `inv(G_i) = flange_T_base[i]` (Tabb's `B_i`); outputs `target_T_base` and
    `camera_T_flange`. Eye-to-hand: `inv(G_i) = base_T_flange[i]` as measured; outputs
    `target_T_flange` and `camera_T_base` (mapping (a) in the industrial data set's notes).
    OpenCV 5.1 wants every translation shaped (3, 1).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2

from handeye.choices import Method, MethodFamily, Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.solvers._common import check_motion, opencv_solve, pose_from_rt, solved_result
from handeye.solvers.chain import chain_poses, validate_frames
from handeye.solvers.results import HandEyeResult


def robot_world_chain(
    chain: Sequence[Pose], camera_T_target: Sequence[Pose], method: Method
) -> tuple[Pose, Pose]:
    """Solve `Y = G_i X C_i` for `(X, Y)` with a robot-world method (no input checks).

    Args:
        chain: The `G_i`.
        camera_T_target: The `C_i`.
        method: SHAH or LI.

    Returns:
        `(X, Y)`.

    Raises:
        SolverError: If OpenCV fails or returns non-finite values.
    """
    r_b2w, t_b2w, r_g2c, t_g2c = opencv_solve(
        cv2.calibrateRobotWorldHandEye,
        method,
        world2cam=camera_T_target,
        base2gripper=[g.inverse() for g in chain],
    )
    y_inv = pose_from_rt(r_b2w, t_b2w, what=f"{method.value} base2world")
    x_inv = pose_from_rt(r_g2c, t_g2c, what=f"{method.value} gripper2cam")
    return x_inv.inverse(), y_inv.inverse()


def solve_robot_world(
    base_T_flange: Sequence[Pose],
    camera_T_target: Sequence[Pose],
    *,
    setup: Setup,
    method: Method | str = Method.SHAH,
) -> HandEyeResult:
    """Solve the mount and the target pose together with SHAH or LI.

    Args:
        base_T_flange: Flange poses, one per frame (metres).
        camera_T_target: Target poses in the camera, one per frame (metres).
        setup: Eye-in-hand or eye-to-hand.
        method: `Method.SHAH` or `Method.LI` (names accepted).

    Returns:
        `EyeInHandResult` or `EyeToHandResult`.

    Raises:
        InvalidInputError: If the inputs are malformed or the method is a hand-eye method.
        DegenerateMotionError: Fewer than 3 frames, pure translations or one rotation axis.
        SolverError: If OpenCV fails or returns non-finite values.
    """
    method = Method.parse(method)
    setup = Setup.parse(setup)
    if method.family is not MethodFamily.ROBOT_WORLD:
        msg = f"method: expected a robot-world method (SHAH or LI), got {method.value}"
        raise InvalidInputError(msg)
    validate_frames(base_T_flange, camera_T_target)
    chain = chain_poses(setup, base_T_flange)
    stats = check_motion(setup, chain)
    mount, target_pose = robot_world_chain(chain, camera_T_target, method)
    return solved_result(
        setup, method=method, mount=mount, target_pose=target_pose, n_frames=len(chain), stats=stats
    )


__all__ = ["robot_world_chain", "solve_robot_world"]
