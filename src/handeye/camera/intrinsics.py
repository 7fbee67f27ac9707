"""Camera intrinsics calibration from target detections (OpenCV `calibrateCameraExtended`).

The calibration itself is OpenCV's (Zhang's planar initialisation, then Levenberg-Marquardt
over intrinsics and one pose per view). This module adds validation with messages that name
the offending view, per-view reprojection errors computed from the returned poses, and the
standard deviations of the intrinsics in a typed result.

`select_views` is the one rule for which detected views can be calibrated together (enough
corners, one image size: the most common), shared by the data path (`pipeline`), `handeye
intrinsics` and the Viam camera calibration service: detect (`targets.detect_images`), select,
then `calibrate_intrinsics(list(selection.detections.values()), selection.image_size)`.

Conventions:
    `camera_T_target[i]` is the pose of the target in the camera frame for view i, in the
    units of the detections' object points (metres for every `handeye` target). Pixel (0, 0)
    is the centre of the top-left pixel (OpenCV). Reprojection errors are Euclidean distances
    in pixels; an RMS is the square root of the mean squared distance over corners.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import cv2
import numpy as np

from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.targets.base import Detection

logger = logging.getLogger(__name__)

MIN_VIEWS = 3
"""Fewest views accepted for a calibration."""

MIN_CORNERS_PER_VIEW = 4
"""Fewest corners a view needs (OpenCV initialises each view's pose from a homography)."""

PLANAR_Z_TOL_M = 1e-9
"""Largest |z| of an object point for the target to count as planar (z = 0)."""

N_DIST_FLAGS: dict[int, int] = {
    4: cv2.CALIB_FIX_K3,
    5: 0,
    8: cv2.CALIB_RATIONAL_MODEL,
    12: cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL,
    14: cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL | cv2.CALIB_TILTED_MODEL,
}
"""Distortion model per number of coefficients (OpenCV order k1 k2 p1 p2 k3 k4 k5 k6 s1..s4 tx ty)."""

_FIX_ALL_DISTORTION = (
    cv2.CALIB_FIX_K1
    | cv2.CALIB_FIX_K2
    | cv2.CALIB_FIX_K3
    | cv2.CALIB_FIX_K4
    | cv2.CALIB_FIX_K5
    | cv2.CALIB_FIX_K6
    | cv2.CALIB_FIX_TANGENT_DIST
    | cv2.CALIB_FIX_S1_S2_S3_S4
    | cv2.CALIB_FIX_TAUX_TAUY
)

_MODEL_FLAGS = cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL | cv2.CALIB_TILTED_MODEL


@dataclass(frozen=True, slots=True, kw_only=True)
class IntrinsicsStd:
    """Standard deviations of the estimated intrinsics (OpenCV's `stdDeviationsIntrinsics`).

    A parameter that was held fixed has a standard deviation of 0.

    Attributes:
        fx: Of the focal length along x, pixels.
        fy: Of the focal length along y, pixels.
        cx: Of the principal point x, pixels.
        cy: Of the principal point y, pixels.
        dist: Of each distortion coefficient, OpenCV order, same length as `camera.dist`.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        """Return `{"fx", "fy", "cx", "cy", "dist"}` with plain floats."""
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "dist": list(self.dist)}


@dataclass(frozen=True, slots=True, kw_only=True)
class IntrinsicsResult:
    """Result of `calibrate_intrinsics`.

    Attributes:
        camera: The calibrated model at the given image size.
        rms_px: Reprojection RMS over all corners of all views, pixels (OpenCV's return value).
        per_image_rms_px: Reprojection RMS of each view with its own pose, pixels.
        std: Standard deviations of the intrinsics.
        camera_T_target: Pose of the target in the camera frame for each view.
        n_images: Number of views used.
        n_points: Number of corners used over all views.
        covariance: Covariance of fx, fy, cx, cy and the distortion coefficients (OpenCV
            order), square of side 4 + len(camera.dist); zero rows and columns for a
            parameter held fixed (`intrinsics_covariance`). Its diagonal is `std` squared.
    """

    camera: CameraModel
    rms_px: float
    per_image_rms_px: tuple[float, ...]
    std: IntrinsicsStd
    camera_T_target: tuple[Pose, ...]
    n_images: int
    n_points: int
    covariance: np.ndarray[Any, Any]


@dataclass(frozen=True, slots=True, kw_only=True)
class ViewSelection:
    """The views that can be calibrated together, and why the others cannot.

    Attributes:
        detections: The usable views by input index, in ascending index order.
        image_size: Their common (width, height), pixels; None when no usable view has a known
            size (pre-detected corners only).
        rejected: The reason for each view left out, by input index, ascending.
    """

    detections: Mapping[int, Detection]
    image_size: tuple[int, int] | None
    rejected: Mapping[int, str]


def select_views(
    detections: Mapping[int, Detection],
    image_sizes: Mapping[int, tuple[int, int]],
    *,
    min_corners: int = MIN_CORNERS_PER_VIEW,
) -> ViewSelection:
    """Keep the views with at least `min_corners` corners and the most common image size.

    Args:
        detections: Detected (or given) corners by view index.
        image_sizes: (width, height) in pixels by view index; a view without one (corners given
            without an image) is kept whatever the others' size.
        min_corners: Fewest corners a view needs (the target's own minimum, at least 4 for
            calibrating intrinsics).

    Returns:
        The usable views, their common size (ties go to the earliest view's size) and a
        reason for each view left out: `only N corners, need >= M` or `image size WxH
        differs from WxH`.
    """
    rejected: dict[int, str] = {}
    kept: dict[int, Detection] = {}
    for index in sorted(detections):
        detection = detections[index]
        if len(detection) < min_corners:
            rejected[index] = f"only {len(detection)} corners, need >= {min_corners}"
        else:
            kept[index] = detection
    votes = Counter(
        (int(image_sizes[i][0]), int(image_sizes[i][1])) for i in kept if i in image_sizes
    )
    size = votes.most_common(1)[0][0] if votes else None
    if size is not None:
        for index in [i for i in kept if i in image_sizes]:
            width, height = (int(v) for v in image_sizes[index])
            if (width, height) != size:
                rejected[index] = f"image size {width}x{height} differs from {size[0]}x{size[1]}"
                del kept[index]
    return ViewSelection(
        detections=MappingProxyType(kept),
        image_size=size,
        rejected=MappingProxyType(dict(sorted(rejected.items()))),
    )


def _validated_size(image_size: Any) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in image_size)
    except (TypeError, ValueError):
        msg = f"image_size: expected (width, height) in pixels, got {image_size!r}"
        raise InvalidInputError(msg) from None
    if width <= 0 or height <= 0:
        msg = f"image_size: expected positive (width, height) in pixels, got ({width}, {height})"
        raise InvalidInputError(msg)
    return width, height


def _validated_views(
    detections: Sequence[Detection], *, planar_required: bool
) -> tuple[list[np.ndarray[Any, Any]], list[np.ndarray[Any, Any]]]:
    if len(detections) < MIN_VIEWS:
        msg = f"intrinsics: expected at least {MIN_VIEWS} views, got {len(detections)}"
        raise InvalidInputError(msg)
    object_points, image_points = [], []
    for index, detection in enumerate(detections):
        if not isinstance(detection, Detection):
            msg = f"detections[{index}]: expected a Detection, got {type(detection).__name__}"
            raise InvalidInputError(msg)
        if len(detection) < MIN_CORNERS_PER_VIEW:
            msg = (
                f"detections[{index}] (image {index}): expected at least "
                f"{MIN_CORNERS_PER_VIEW} corners, got {len(detection)}"
            )
            raise InvalidInputError(msg)
        z_max = float(np.max(np.abs(detection.object_points[:, 2])))
        if planar_required and z_max > PLANAR_Z_TOL_M:
            msg = (
                f"detections[{index}] (image {index}): expected planar object points (z = 0) "
                f"when no initial camera is given, got |z| up to {z_max:.3g}"
            )
            raise InvalidInputError(msg)
        object_points.append(detection.object_points.astype(np.float64).reshape(-1, 1, 3))
        image_points.append(detection.pixels.astype(np.float64).reshape(-1, 1, 2))
    return object_points, image_points


def _initial_guess(
    initial: CameraModel | None, size: tuple[int, int], n_dist: int
) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    dist = np.zeros(max(n_dist, 5))
    if initial is None:
        # Values unused without CALIB_USE_INTRINSIC_GUESS, except fx/fy = 1 for FIX_ASPECT_RATIO.
        return np.eye(3), dist
    if (initial.width, initial.height) != size:
        msg = (
            f"initial: expected a camera of image size {size[0]}x{size[1]}, got "
            f"{initial.width}x{initial.height} (use CameraModel.rescaled)"
        )
        raise InvalidInputError(msg)
    n = min(initial.dist.size, n_dist)
    dist[:n] = initial.dist[:n]
    return initial.K.copy(), dist


def calibrate_intrinsics(
    detections: Sequence[Detection],
    image_size: tuple[int, int],
    *,
    flags: int = 0,
    initial: CameraModel | None = None,
    fix_distortion: bool = False,
    n_dist: int = 5,
) -> IntrinsicsResult:
    """Calibrate a pinhole camera with OpenCV distortion from views of a target.

    Args:
        detections: One detection per view; views may show different subsets of the
            corners (ChArUco, AprilGrid). Object points in metres.
        image_size: (width, height) of the images, pixels.
        flags: Extra OpenCV `CALIB_*` flags (e.g. `cv2.CALIB_FIX_ASPECT_RATIO`), OR-ed with
            the ones this function derives from the other options. The distortion model is
            chosen by `n_dist`, not by model flags.
        initial: Starting camera (`CALIB_USE_INTRINSIC_GUESS`), at `image_size`. Required
            for non-planar object points.
        fix_distortion: Keep the distortion at `initial.dist` (or zero without `initial`)
            and estimate only K and the poses.
        n_dist: Number of distortion coefficients: 4 (k1 k2 p1 p2), 5 (+ k3), 8 (rational),
            12 (+ thin prism) or 14 (+ tilted sensor).

    Returns:
        The calibrated camera, its errors, standard deviations and the per-view poses.

    Raises:
        InvalidInputError: With fewer than 3 views, a view with fewer than 4 corners,
            non-planar points without `initial`, an `initial` of another size, a bad
            `n_dist` or model flags in `flags`, or when OpenCV rejects the input.
    """
    size = _validated_size(image_size)
    if n_dist not in N_DIST_FLAGS:
        msg = f"n_dist: expected one of {sorted(N_DIST_FLAGS)}, got {n_dist}"
        raise InvalidInputError(msg)
    if flags & _MODEL_FLAGS:
        msg = (
            f"flags: expected no distortion model flags (choose the model with n_dist), got {flags}"
        )
        raise InvalidInputError(msg)
    if flags & cv2.CALIB_USE_INTRINSIC_GUESS and initial is None:
        msg = "flags: CALIB_USE_INTRINSIC_GUESS expects an initial camera, got initial=None"
        raise InvalidInputError(msg)
    object_points, image_points = _validated_views(detections, planar_required=initial is None)
    camera_matrix, dist = _initial_guess(initial, size, n_dist)

    all_flags = int(flags) | N_DIST_FLAGS[n_dist]
    if initial is not None:
        all_flags |= cv2.CALIB_USE_INTRINSIC_GUESS
    if fix_distortion:
        all_flags |= _FIX_ALL_DISTORTION
    logger.info(
        "calibrating intrinsics on %d views (%d corners), %d distortion terms, flags %d",
        len(object_points),
        sum(len(p) for p in object_points),
        n_dist,
        all_flags,
    )
    try:
        rms, k, dist_out, rvecs, tvecs, std_intrinsics, _, _ = cv2.calibrateCameraExtended(
            object_points, image_points, size, camera_matrix, dist, flags=all_flags
        )
    except cv2.error as err:
        message = " ".join(str(err).split())
        msg = f"intrinsics: OpenCV calibrateCameraExtended rejected the input: {message}"
        raise InvalidInputError(msg) from err

    dist_n = np.asarray(dist_out, dtype=np.float64).reshape(-1)[:n_dist]
    camera = CameraModel(size[0], size[1], np.asarray(k, dtype=np.float64), dist_n)
    poses = tuple(
        Pose.from_rotvec(np.asarray(r).reshape(3), np.asarray(t).reshape(3))
        for r, t in zip(rvecs, tvecs, strict=True)
    )
    per_image = tuple(
        _view_rms_px(camera, pose, detection)
        for pose, detection in zip(poses, detections, strict=True)
    )
    s = np.asarray(std_intrinsics, dtype=np.float64).reshape(-1)
    std = IntrinsicsStd(
        fx=float(s[0]),
        fy=float(s[1]),
        cx=float(s[2]),
        cy=float(s[3]),
        dist=tuple(float(v) for v in s[4 : 4 + n_dist]),
    )
    logger.info("intrinsics: RMS %.4f px, %r", rms, camera)
    free = np.asarray(s[: 4 + n_dist] > 0.0)
    return IntrinsicsResult(
        camera=camera,
        rms_px=float(rms),
        per_image_rms_px=per_image,
        std=std,
        camera_T_target=poses,
        n_images=len(poses),
        n_points=sum(len(d) for d in detections),
        covariance=intrinsics_covariance(camera, poses, detections, free),
    )


def intrinsics_covariance(
    camera: CameraModel,
    camera_T_target: Sequence[Pose],
    detections: Sequence[Detection],
    free: np.ndarray[Any, Any],
) -> np.ndarray[Any, Any]:
    """The full covariance of an image-only calibration's intrinsics, at its solution.

    The Gauss-Newton information of fx, fy, cx, cy and the distortion (`free` of them, a mask
    over that order) from every view's corners, each view's own pose eliminated (Schur
    complement), times the residual variance per coordinate with the estimated parameters'
    degrees of freedom removed: what OpenCV's `stdDeviationsIntrinsics` is the diagonal of,
    with the correlations (fx with fy, a principal point with the views' rotations) kept.

    Returns:
        (4 + len(dist), 4 + len(dist)), zero where a parameter is not `free`.

    Raises:
        InvalidInputError: If the free intrinsics are not determined by the views.
    """
    n = 4 + camera.dist.size
    idx = np.flatnonzero(free[:n])
    info = np.zeros((n, n))
    sq = 0.0
    for pose, det in zip(camera_T_target, detections, strict=True):
        obj = np.ascontiguousarray(det.object_points, dtype=np.float64)
        img, jac = cv2.projectPoints(
            obj, pose.rotvec, np.asarray(pose.translation), camera.K, camera.dist
        )
        sq += float(np.sum((img.reshape(-1, 2) - det.pixels) ** 2))
        j_pose, j_cam = jac[:, :6], jac[:, 6 : 6 + n]
        h_pp = j_pose.T @ j_pose
        h_pc = j_pose.T @ j_cam
        info += j_cam.T @ j_cam - h_pc.T @ np.linalg.solve(h_pp, h_pc)
    dof = 2 * sum(len(d) for d in detections) - 6 * len(detections) - len(idx)
    if dof <= 0:
        msg = f"intrinsics: expected more corner coordinates than parameters, got {dof} spare"
        raise InvalidInputError(msg)
    cov = np.zeros((n, n))
    sub = info[np.ix_(idx, idx)]
    try:
        cov[np.ix_(idx, idx)] = np.linalg.inv(sub) * (sq / dof)
    except np.linalg.LinAlgError:
        msg = "intrinsics: the views do not determine the free intrinsics (singular information)"
        raise InvalidInputError(msg) from None
    return 0.5 * (cov + cov.T)


def _view_rms_px(camera: CameraModel, camera_T_target: Pose, detection: Detection) -> float:
    projected = camera.project_target(camera_T_target, detection.object_points)
    squared = np.sum((projected - detection.pixels) ** 2, axis=1)
    return float(np.sqrt(np.mean(squared)))


__all__ = [
    "MIN_CORNERS_PER_VIEW",
    "MIN_VIEWS",
    "N_DIST_FLAGS",
    "IntrinsicsResult",
    "IntrinsicsStd",
    "ViewSelection",
    "calibrate_intrinsics",
    "select_views",
]
