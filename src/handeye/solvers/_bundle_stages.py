"""Helpers of the bundle adjustment: PnP start, consensus target, motion checks, intrinsics."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import cv2
import numpy as np

from handeye._types import FloatArray
from handeye.camera import CameraModel
from handeye.errors import SolverError
from handeye.geometry import Pose, chordal_mean
from handeye.setup import Setup
from handeye.solvers import _bundle_model as bm
from handeye.solvers._bundle_types import BundleOptions
from handeye.solvers._lm import covariance_blocks, normal_equations
from handeye.solvers.noise import CHI2_3_MEDIAN_RATIO, NoiseFit, iterate_variance_components
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)

INTRINSICS_MAX_REL_FOCAL_STD = 0.01
"""Refined intrinsics are kept only if the focal lengths' relative std is at most this."""

INTRINSICS_MAX_REL_CENTRE_STD = 0.02
"""... and the principal point's std is at most this fraction of the image size."""


def pnp_pose(camera: CameraModel, detection: Detection) -> Pose:
    """Best single-view pose of a detection (planar: IPPE, then iterative refinement).

    Raises:
        SolverError: If OpenCV finds no pose.
    """
    obj = np.ascontiguousarray(detection.object_points, dtype=np.float64)
    img = np.ascontiguousarray(detection.pixels, dtype=np.float64)
    k, dist = np.array(camera.K), np.array(camera.dist)
    planar = len(obj) >= 4 and float(np.ptp(obj[:, 2])) < 1e-9
    ok = False
    rvec = tvec = None
    if planar:
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok and len(obj) >= 6:
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok or rvec is None or tvec is None:
        msg = f"PnP: expected a pose from {len(obj)} corners, OpenCV found none"
        raise SolverError(msg)
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec, tvec)
    return Pose.from_rotvec(np.asarray(rvec).reshape(3), np.asarray(tvec).reshape(3))


def consensus_target(
    setup: Setup, base_T_flange: Sequence[Pose], camera_T_target: Sequence[Pose], mount: Pose
) -> Pose:
    chain = [p if setup is Setup.EYE_IN_HAND else p.inverse() for p in base_T_flange]
    ys = [g @ mount @ c for g, c in zip(chain, camera_T_target, strict=True)]
    rotation = chordal_mean([y.rotation for y in ys])
    return Pose(rotation, np.median([y.translation for y in ys], axis=0))


def check_bundle_motion(setup: Setup, base_T_flange: Sequence[Pose]) -> None:
    """Refuse pure translations and single-axis rotations (shared closed-form checks)."""
    from handeye.solvers._common import chain_poses, check_motion

    check_motion(setup, chain_poses(setup, base_T_flange))


def robust_scale(values: FloatArray, dof: float = 3.0) -> float:
    """Robust sigma per component from squared norms of dof-vectors (median based)."""
    if values.size == 0:
        return 0.0
    ratio = CHI2_3_MEDIAN_RATIO if dof == 3.0 else 1.0
    return math.sqrt(max(float(np.median(values)) / (dof * ratio), 0.0))


def try_intrinsics(
    fit: NoiseFit, intr0: FloatArray | None, options: BundleOptions, warnings: list[str]
) -> bool:
    """Add the intrinsics to the fit when the views determine them; warn otherwise."""
    if intr0 is None or fit.data.n_corners == 0:
        warnings.append("refine_intrinsics: no corner frames; intrinsics kept fixed")
        return False
    if fit.data.camera.dist.size > 5:
        msg = (
            f"refine_intrinsics: expected <= 5 distortion terms, got {fit.data.camera.dist.size}; "
            f"intrinsics kept fixed"
        )
        warnings.append(msg)
        return False
    trial = bm.ModelState(
        x_R=fit.state.x_R,
        x_t=fit.state.x_t,
        y_R=fit.state.y_R,
        y_t=fit.state.y_t,
        delta=fit.state.delta,
        intrinsics=intr0,
    )
    # Fit tentatively, then check that the refined intrinsics are determined.
    saved = (fit.state, fit.levels, fit.estimate, fit.info)
    fit.state = trial
    fit.estimate = (
        frozenset(
            name
            for name in fit.estimate | {"pixel_noise_px"}
            if not name.startswith("robot") or float(getattr(fit.levels, name)) > 0.0
        )
        if "pixel_noise_px" in fit.groups
        else fit.estimate
    )
    reason = ""
    try:
        iterate_variance_components(
            fit,
            robust=False,
            max_vce=options.max_vce_iterations,
            max_iterations=options.max_iterations,
        )
        weights = fit.levels.weights(fit.huber_k)
        lin = bm.linearize(fit.data, fit.state)
        neq = normal_equations(fit.data, fit.state, lin, weights)
        s_inv, _, _ = covariance_blocks(neq)
    except SolverError as err:
        reason = str(err)
    else:
        std = np.sqrt(np.maximum(np.diag(s_inv)[12:], 0.0))
        values = fit.state.intrinsics if fit.state.intrinsics is not None else intr0
        rel_f = float(np.max(std[:2] / np.abs(values[:2])))
        rel_c = max(std[2] / fit.data.camera.width, std[3] / fit.data.camera.height)
        if rel_f > INTRINSICS_MAX_REL_FOCAL_STD or rel_c > INTRINSICS_MAX_REL_CENTRE_STD:
            reason = (
                f"focal length std {100 * rel_f:.2g} % (expected <= "
                f"{100 * INTRINSICS_MAX_REL_FOCAL_STD:g} %), principal point std "
                f"{100 * rel_c:.2g} % of the image (expected <= "
                f"{100 * INTRINSICS_MAX_REL_CENTRE_STD:g} %)"
            )
    if reason:
        fit.state, fit.levels, fit.estimate, fit.info = saved
        msg = (
            f"refine_intrinsics: the views do not determine the intrinsics ({reason}); "
            f"intrinsics kept fixed"
        )
        logger.warning(msg)
        warnings.append(msg)
        return False
    return True


__all__ = [
    "INTRINSICS_MAX_REL_CENTRE_STD",
    "INTRINSICS_MAX_REL_FOCAL_STD",
    "check_bundle_motion",
    "consensus_target",
    "pnp_pose",
    "robust_scale",
    "try_intrinsics",
]
