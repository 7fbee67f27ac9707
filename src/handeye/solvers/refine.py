"""The reference module's `hybrid` / `reprojection` refinement: robot poses trusted, pixels minimised.

Behaviour (viam-labs/opencv, `hybrid` and `reprojection` are the same code there):

1. A closed-form method gives `X_init`; `Y_init` is the consensus of the per-frame
   `G_i X_init C_i` (the reference module used frame 0 only; its later robust bootstrap uses a consensus).
2. Parameters (12): X and Y, each as a rotation vector and a translation, here as increments
   `(w, v)` about the start (`X = (Exp(w) R0, t0 + v)`), scaled by the Jacobian
   (`x_scale="jac"`, the reference module's fix for mixing radians and millimetres).
3. Residuals: every corner's predicted minus detected pixel through `C_i = X^-1 G_i^-1 Y`
   with the measured robot pose (robot exact), both coordinates stacked.
4. `scipy.optimize.least_squares(method="trf", loss="huber", f_scale=1 px)`; scipy's Huber acts
   on each scalar residual. Jacobians are analytic (the bundle model, `handeye.solvers.bundle`).
5. Diagnostics as the reference module's `refinement` block: `rmse_pixels` (RMS over all scalar residuals),
   `per_pose_rmse_pixels`, `iterations` (function evaluations), `success`, `message`; plus the
   mount covariance of this model, `s^2 (J^T J)^-1` with `s^2 = SSR / (m - n)` (optimistic when
   the robot poses are noisy: it ignores robot noise).

Conventions:
    Chain and covariance as in `handeye.solvers.bundle`: covariance of `(w, v)` of the mount,
    `w` in radians about the parent frame's axes, `v` in metres.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye._arrays import readonly
from handeye._types import FloatArray, Mat6, Vec3
from handeye.camera import CameraModel
from handeye.choices import Setup, Solver
from handeye.errors import InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.solvers.bundle import mount_covariance_from_information
from handeye.solvers.bundle._model import ModelData, ModelState, build_data, linearize
from handeye.solvers.bundle._so3 import right_jacobian
from handeye.solvers.chain import (
    consensus_pose,
    require_equal_lengths,
    require_frames,
    target_poses,
)
from handeye.solvers.classic import solve_classic
from handeye.solvers.pnp import pnp_pose
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)

HUBER_PX = 1.0
"""The reference module's Huber scale (`huber_pixels`), pixels."""

MAX_NFEV = 200
"""The reference module's evaluation limit."""

FRAME_WARN_FACTOR = 3.0
"""Frames whose reprojection RMS exceeds this multiple of the median get a warning."""


REFINE_SOLVERS = (Solver.HYBRID, Solver.REPROJECTION)
"""The reference module's two names for the same refinement (the result's label)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RefinementResult:
    """Result of the reference-module refinement.

    Attributes:
        setup: Eye-in-hand (`mount = flange_T_camera`) or eye-to-hand (`base_T_camera`).
        solver: `hybrid` or `reprojection`.
        mount: The refined camera pose X.
        target_pose: The refined target pose Y.
        init_mount: The closed-form start.
        rmse_px: RMS over all scalar residuals (the reference module's `rmse_pixels`).
        per_frame_rmse_px: RMS per frame over its 2N residuals.
        iterations: Function evaluations (the reference module's `iterations`).
        success: scipy's `status > 0`.
        message: scipy's message.
        covariance: 6x6 mount covariance `s^2 (J^T J)^-1` block (w rad, v m).
        std_rot_rad: Its rotation standard deviations, (3,).
        std_trans_m: Its translation standard deviations, (3,).
        warnings: Notes such as frames far above the median error.
    """

    setup: Setup
    solver: Solver
    mount: Pose
    target_pose: Pose
    init_mount: Pose
    rmse_px: float
    per_frame_rmse_px: tuple[float, ...]
    iterations: int
    success: bool
    message: str
    covariance: Mat6
    std_rot_rad: Vec3
    std_trans_m: Vec3
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("covariance", "std_rot_rad", "std_trans_m"):
            object.__setattr__(self, name, readonly(getattr(self, name)))

    def refinement_dict(self) -> dict[str, Any]:
        """The reference module's `refinement` block (keys as in the Viam module's response)."""
        return {
            "rmse_pixels": self.rmse_px,
            "per_pose_rmse_pixels": list(self.per_frame_rmse_px),
            "iterations": self.iterations,
            "success": self.success,
            "message": self.message,
        }


def _frames_with_corners(
    base_T_flange: Sequence[Pose], detections: Sequence[Detection], huber_px: float, max_nfev: int
) -> list[int]:
    """Check the inputs; return the frames that have corners.

    Raises:
        InvalidInputError: If the inputs are malformed.
        DegenerateMotionError: With fewer than `MIN_FRAMES` frames with corners.
    """
    require_equal_lengths(base_T_flange, detections, other_name="detections")
    if not (huber_px > 0.0) or max_nfev < 1:
        msg = f"refinement: expected huber_px > 0 and max_nfev >= 1, got {huber_px}, {max_nfev}"
        raise InvalidInputError(msg)
    frames = [i for i, d in enumerate(detections) if isinstance(d, Detection) and len(d) > 0]
    require_frames(len(frames), what="frames with corners", context="refinement")
    for i, d in enumerate(detections):
        if not isinstance(d, Detection):
            msg = f"detections[{i}]: expected a Detection, got {type(d).__name__}"
            raise InvalidInputError(msg)
    return frames


def _least_squares(
    data: ModelData, start: ModelState, huber_px: float, max_nfev: int
) -> tuple[ModelState, Any]:
    """Run scipy's robust least squares on the 12 increments of X and Y about `start`.

    Returns:
        (the refined state, scipy's result).

    Raises:
        SolverError: If scipy fails.
    """
    from scipy.optimize import least_squares  # 0.2 s to import; only this solver uses it

    zeros = np.zeros((data.n_frames, 6))

    def at(x: FloatArray) -> ModelState:
        return start.retract(x, zeros)

    def fun(x: FloatArray) -> FloatArray:
        return np.asarray(linearize(data, at(x), jacobian=False).pix_res.reshape(-1))

    def jac(x: FloatArray) -> FloatArray:
        lin = linearize(data, at(x))
        if lin.pix_jg is None:
            msg = "refinement: Jacobian unavailable"
            raise SolverError(msg)
        # Chart about the start: R = Exp(w) R0, so d/dw = (left twist Jacobian) J_l(w) with
        # J_l(w) = J_r(w)^T.
        chart = np.eye(12)
        chart[0:3, 0:3] = right_jacobian(x[0:3]).T
        chart[6:9, 6:9] = right_jacobian(x[6:9]).T
        return np.asarray(lin.pix_jg.reshape(-1, 12) @ chart)

    try:
        sol = least_squares(
            fun,
            np.zeros(12),
            jac=jac,
            method="trf",
            loss="huber",
            f_scale=huber_px,
            x_scale="jac",
            max_nfev=max_nfev,
        )
    except (ValueError, np.linalg.LinAlgError) as err:
        msg = f"refinement: least squares failed: {err}"
        raise SolverError(msg) from err
    return at(np.asarray(sol.x)), sol


def _mount_covariance(data: ModelData, state: ModelState) -> tuple[Mat6, FloatArray]:
    """`s^2 (J^T J)^-1` mount block with `s^2 = SSR / (m - 12)`, and the pixel residuals.

    Raises:
        SolverError: If `J^T J` is singular.
    """
    lin = linearize(data, state)
    if lin.pix_jg is None:
        msg = "refinement: Jacobian unavailable"
        raise SolverError(msg)
    res = lin.pix_res
    j = lin.pix_jg.reshape(-1, 12)
    s2 = float(np.sum(res**2)) / max(res.size - 12, 1)
    try:
        cov = mount_covariance_from_information(j.T @ j, scale=s2)
    except SolverError as err:
        msg = f"refinement: {err}"
        raise SolverError(msg) from None
    return cov, res


def refine_reprojection(
    *,
    setup: Setup | str,
    base_T_flange: Sequence[Pose],
    detections: Sequence[Detection],
    camera: CameraModel,
    init_mount: Pose | None = None,
    method: Any = "PARK",
    init_target: Pose | None = None,
    camera_T_target: Sequence[Pose] | None = None,
    huber_px: float = HUBER_PX,
    max_nfev: int = MAX_NFEV,
    solver: Solver | str = Solver.HYBRID,
) -> RefinementResult:
    """Refine X and Y on corner reprojection with the robot poses taken as exact.

    Args:
        setup: Eye-in-hand or eye-to-hand.
        base_T_flange: Measured flange poses, one per frame (metres).
        detections: Corners per frame.
        camera: Camera model (fixed).
        init_mount: Starting mount; default the closed form `method` on all frames (the
            seed's `hybrid`).
        method: Closed-form method for that start (`handeye.solvers.classic.Method` or name);
            unused when `init_mount` is given.
        init_target: Starting target pose; default the consensus of `G_i X C_i`.
        camera_T_target: Per-frame PnP poses for that consensus (computed when missing).
        huber_px: Huber scale in pixels (scipy's per-residual Huber).
        max_nfev: Function-evaluation limit.
        solver: Label of the result, `Solver.HYBRID` or `Solver.REPROJECTION`.

    Returns:
        The refined poses with the reference module's diagnostics and this model's covariance.

    Raises:
        InvalidInputError: If the inputs are malformed.
        DegenerateMotionError: With fewer than 3 frames, or degenerate motions for the start.
        SolverError: If the closed form or the least-squares problem fails.
    """
    setup = Setup.parse(setup)
    solver = Solver.parse(solver)
    if solver not in REFINE_SOLVERS:
        msg = f"solver: expected hybrid or reprojection, got {solver.value!r}"
        raise InvalidInputError(msg)
    if init_mount is None:
        if camera_T_target is None:
            camera_T_target = [pnp_pose(camera, d) for d in detections]
        init_mount = solve_classic(base_T_flange, camera_T_target, setup=setup, method=method).mount
    frames = _frames_with_corners(base_T_flange, detections, huber_px, max_nfev)
    flange = [base_T_flange[i] for i in frames]
    if init_target is None:
        cams = (
            [camera_T_target[i] for i in frames]
            if camera_T_target is not None
            else [pnp_pose(camera, detections[i]) for i in frames]
        )
        init_target = consensus_pose(target_poses(setup, flange, cams, init_mount))
    data = build_data(setup, flange, [detections[i] for i in frames], camera)
    start = ModelState.from_poses(init_mount, init_target, data.n_frames)
    state, sol = _least_squares(data, start, huber_px, max_nfev)
    mount_cov, res = _mount_covariance(data, state)
    per_frame = data.frame_rms_px(res)
    per_frame_all = [float("nan")] * len(detections)
    for k, i in enumerate(frames):
        per_frame_all[i] = float(per_frame[k])
    median = float(np.median(per_frame))
    warnings = tuple(
        f"frame {i}: reprojection RMS {per_frame[k]:.3g} px is > 3x the median ({median:.3g} px)"
        for k, i in enumerate(frames)
        if per_frame[k] > FRAME_WARN_FACTOR * median
    )
    for w in warnings:
        logger.warning("%s: %s", solver.value, w)
    return RefinementResult(
        setup=setup,
        solver=solver,
        mount=state.mount,
        target_pose=state.target_pose,
        init_mount=init_mount,
        rmse_px=float(np.sqrt(np.mean(res**2))),
        per_frame_rmse_px=tuple(per_frame_all),
        iterations=int(sol.nfev),
        success=bool(sol.status > 0),
        message=str(sol.message),
        covariance=mount_cov,
        std_rot_rad=np.sqrt(np.maximum(np.diag(mount_cov)[:3], 0.0)),
        std_trans_m=np.sqrt(np.maximum(np.diag(mount_cov)[3:], 0.0)),
        warnings=warnings,
    )


__all__ = [
    "HUBER_PX",
    "MAX_NFEV",
    "REFINE_SOLVERS",
    "RefinementResult",
    "refine_reprojection",
]
