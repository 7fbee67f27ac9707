"""Pinhole camera model with OpenCV distortion (k1, k2, p1, p2[, k3[, k4, k5, k6[, ...]]])."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from handeye._arrays import checked_mapping, readonly
from handeye._types import FloatArray, Mat3, Points2, Points3
from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose

DIST_LENGTHS = (0, 4, 5, 8, 12, 14)
"""Distortion vector lengths OpenCV accepts."""

RESCALE_ASPECT_TOL = 0.02
"""Largest relative difference between x and y scale factors accepted when rescaling."""


@dataclass(frozen=True, slots=True, eq=False)
class CameraModel:
    """Intrinsics of one camera at one image size.

    Conventions:
        K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in pixels, pixel (0, 0) is the centre of the
        top-left pixel (OpenCV). `dist` is in OpenCV order.
    """

    width: int
    height: int
    K: Mat3
    dist: FloatArray

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            msg = f"camera: expected positive width and height, got {self.width}x{self.height}"
            raise InvalidInputError(msg)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        k = np.asarray(self.K, dtype=np.float64)
        if k.shape != (3, 3) or not np.all(np.isfinite(k)):
            msg = f"camera.K: expected a finite 3x3 matrix, got shape {k.shape}"
            raise InvalidInputError(msg)
        if (
            k[0, 0] <= 0
            or k[1, 1] <= 0
            or abs(k[2, 2] - 1.0) > 1e-9
            or np.any(k[[1, 2, 2], [0, 0, 1]])
        ):
            msg = f"camera.K: expected [[fx,s,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0, got {k.tolist()}"
            raise InvalidInputError(msg)
        d = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if d.size not in DIST_LENGTHS or not np.all(np.isfinite(d)):
            msg = f"camera.dist: expected {DIST_LENGTHS} finite coefficients, got {d.tolist()}"
            raise InvalidInputError(msg)
        object.__setattr__(self, "K", readonly(k))
        object.__setattr__(self, "dist", readonly(d))

    @classmethod
    def from_focal(
        cls, width: int, height: int, fx: float, fy: float, cx: float, cy: float, dist: Any = ()
    ) -> CameraModel:
        """Build from focal lengths and principal point (pixels)."""
        return cls(width, height, np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), dist)

    @property
    def fx(self) -> float:
        """Focal length along x, pixels."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length along y, pixels."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point x, pixels."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point y, pixels."""
        return float(self.K[1, 2])

    @property
    def dist5(self) -> FloatArray:
        """Distortion padded or cut to OpenCV's 5 standard terms (k1, k2, p1, p2, k3)."""
        d = np.zeros(max(5, self.dist.size))
        d[: self.dist.size] = self.dist
        return d[:5] if self.dist.size <= 5 else d

    def project(self, points_camera: Points3) -> Points2:
        """Project points given in the camera frame to pixels, (N, 3) -> (N, 2)."""
        p = np.asarray(points_camera, dtype=np.float64).reshape(-1, 3)
        if p.size == 0:
            return np.zeros((0, 2))
        pixels, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), self.K, self.dist)
        return np.asarray(pixels.reshape(-1, 2), dtype=np.float64)

    def project_target(self, camera_T_target: Pose, object_points: Points3) -> Points2:
        """Project target-frame points through `camera_T_target`, (N, 3) -> (N, 2)."""
        return self.project(camera_T_target.apply(np.asarray(object_points).reshape(-1, 3)))

    def undistort_points(self, pixels: Points2) -> Points2:
        """Remove distortion: pixels -> normalised image coordinates (x/z, y/z), (N, 2)."""
        p = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        return np.asarray(
            cv2.undistortPoints(p, self.K, self.dist).reshape(-1, 2), dtype=np.float64
        )

    def rescaled(self, width: int, height: int) -> CameraModel:
        """Return the same camera at another image size (same field of view).

        Raises:
            InvalidInputError: If the aspect ratio changes by more than RESCALE_ASPECT_TOL.
        """
        sx, sy = width / self.width, height / self.height
        if abs(sx - sy) > RESCALE_ASPECT_TOL * max(sx, sy):
            msg = (
                f"camera: cannot rescale intrinsics from {self.width}x{self.height} to "
                f"{width}x{height}: expected equal x/y scale factors, got {sx:.4f} and {sy:.4f}"
            )
            raise InvalidInputError(msg)
        k = self.K.copy()
        k[0, :] *= sx
        k[1, :] *= sy
        # Pixel centres: OpenCV's (0,0) is the centre of the first pixel.
        k[0, 2] = (self.cx + 0.5) * sx - 0.5
        k[1, 2] = (self.cy + 0.5) * sy - 0.5
        return CameraModel(width, height, k, self.dist)

    def as_dict(self) -> dict[str, Any]:
        """Serialise as the data set format's `camera` object."""
        return {
            "width": self.width,
            "height": self.height,
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "camera") -> CameraModel:
        """Parse the data set format's `camera` object, naming `where` in errors."""
        data = checked_mapping(data, where=where, expected="an object with width, height, K, dist")
        for key in ("width", "height", "K"):
            if key not in data:
                msg = f"{where}.{key}: missing (expected width, height, K and optional dist)"
                raise InvalidInputError(msg)
        with prefixed_errors(where, catch=(TypeError, ValueError)):
            camera = cls(int(data["width"]), int(data["height"]), data["K"], data.get("dist", []))
        _refuse_normalised(camera, where)
        return camera

    def __repr__(self) -> str:
        return (
            f"CameraModel({self.width}x{self.height}, fx={self.fx:.2f}, fy={self.fy:.2f}, "
            f"cx={self.cx:.2f}, cy={self.cy:.2f}, dist={np.round(self.dist, 5).tolist()})"
        )


def _refuse_normalised(camera: CameraModel, where: str) -> None:
    """Refuse intrinsics given in image-size units: the principal point at the image's corner.

    Normalised intrinsics (divided by the image size) have focal lengths of a few units and a
    principal point near (0.5, 0.5). No lens over an image more than 100 px wide has a focal
    length under 10 px (a field of view near 180 degrees), nor its principal point within 2 px
    of the corner. Both together are refused, because they would scale every pose and the
    mount by the image size.

    Raises:
        InvalidInputError: Naming `where.K`, the values and how to convert them.
    """
    w, h = camera.width, camera.height
    tiny = max(camera.fx, camera.fy) < 10.0 and max(camera.cx, camera.cy) < 2.0
    if min(w, h) > 100 and tiny:
        msg = (
            f"{where}.K: expected pixels, got fx {camera.fx:g}, fy {camera.fy:g}, cx "
            f"{camera.cx:g}, cy {camera.cy:g} for a {w}x{h} image: normalised intrinsics (in "
            f"units of the image size); multiply fx and cx by {w}, fy and cy by {h}"
        )
        raise InvalidInputError(msg, field=f"{where}.K")


__all__ = ["CameraModel"]
