"""Behaviour of the chessboard and ChArUco pose trackers (the Viam classes are in `service`).

One observation is: capture an image, resolve the intrinsics (cached per image size), detect
the target, estimate its pose with both planar PnP branches. `get_poses` reports one body per
detected corner, `corner_<id>`, at the corner's position with the board's orientation (the
board pose itself at `corner_0` of a chessboard). `do_command` answers the reference module's
observation key plus `capture_image` and `get_target` (what the hand-eye service records).

Conventions:
    Body poses are `camera_T_corner` in millimetres and orientation vectors in degrees, in
    the camera's frame (`reference_frame` = the camera's name). Observation replies give
    `corners_3d` and `tvec` in millimetres, `rvec` in radians (OpenCV Rodrigues vector).
"""

from __future__ import annotations

import asyncio
import base64
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from viam.components.camera import Camera
from viam.proto.common import PoseInFrame

from handeye.camera import CameraModel
from handeye.errors import ConfigError, TargetNotFoundError
from handeye.files import jsonable
from handeye.geometry import Pose
from handeye.solvers import PnPCandidates, pnp_candidates
from handeye.targets import Detection, Target
from handeye.units import mm_from_m
from handeye.viam.camera import (
    CapturedImage,
    camera_model_from_camera,
    capture_image,
    choose_distortion,
)
from handeye.viam.convert import encode_png_base64, pose_to_viam
from handeye.viam.devices import CAPTURE_IMAGE_KEY, GET_TARGET_KEY
from handeye.viam.module.config import CharucoConfig, ChessboardConfig, TrackerConfig


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class TrackedView:
    """One detection with its camera model and pose hypotheses."""

    captured: CapturedImage
    camera: CameraModel
    detection: Detection
    pnp: PnPCandidates

    @property
    def camera_T_target(self) -> Pose:
        """The best pose hypothesis."""
        return self.pnp.best


def _rvec(pose: Pose) -> list[float]:
    rvec, _ = cv2.Rodrigues(np.array(pose.rotation))
    return [float(v) for v in np.asarray(rvec).reshape(3)]


def _mm(values: Any) -> list[Any]:
    return (np.asarray(values, dtype=np.float64) * mm_from_m(1.0)).tolist()  # type: ignore[no-any-return]


class TrackerLogic:
    """The pose-tracker behaviour shared by the chessboard and ChArUco models.

    Subclasses set `OBSERVATION_KEY` and `NOT_FOUND_MESSAGE`; the Viam model classes mix this
    in before `PoseTracker`.
    """

    OBSERVATION_KEY = "get_chessboard_observation"
    NOT_FOUND_MESSAGE = "Could not find chessboard pattern in image"

    name: str
    logger: Any
    settings: TrackerConfig
    target: Target
    camera: Any
    _cameras: dict[tuple[int, int], CameraModel]

    def configure(self, settings: TrackerConfig, dependencies: Mapping[Any, Any]) -> None:
        """Take the parsed attributes and find the camera among the dependencies.

        Raises:
            ConfigError: If the camera is not among the dependencies.
        """
        camera = dependencies.get(Camera.get_resource_name(settings.camera_name))
        if camera is None:
            msg = (
                f"Could not find camera resource {settings.camera_name}. Expected it among "
                f"the dependencies, got {sorted(str(k) for k in dependencies)}"
            )
            raise ConfigError(msg)
        self.settings = settings
        self.target = settings.target()
        self.camera = camera
        self._cameras = {}

    # ---- one observation --------------------------------------------------------------------

    async def _camera_model(
        self, captured: CapturedImage, detection: Detection | None
    ) -> CameraModel:
        size = captured.size
        cached = self._cameras.get(size)
        if cached is not None:
            return cached
        configured = self.settings.camera_model(*size)
        if configured is not None:
            self._cameras[size] = configured
            return configured
        candidates = await camera_model_from_camera(self.camera, size)
        model, checked = choose_distortion(candidates, detection)
        if checked:
            self._cameras[size] = model
        return model

    async def _detect(self, captured: CapturedImage) -> Detection:
        try:
            return await asyncio.to_thread(self.target.detect, captured.image)
        except TargetNotFoundError as err:
            msg = f"{self.NOT_FOUND_MESSAGE} ({err})"
            raise TargetNotFoundError(msg) from None

    async def observe(self) -> TrackedView:
        """Capture, detect and estimate the target pose once.

        Raises:
            TargetNotFoundError: If the target is not in the image.
            InvalidInputError: If the camera gives no usable image or intrinsics.
        """
        captured = await capture_image(self.camera)
        detection = await self._detect(captured)
        camera = await self._camera_model(captured, detection)
        pnp = await asyncio.to_thread(pnp_candidates, camera, detection)
        self.logger.debug("detected %d corners", len(detection))
        return TrackedView(captured=captured, camera=camera, detection=detection, pnp=pnp)

    # ---- PoseTracker ------------------------------------------------------------------------

    async def get_poses(
        self,
        body_names: list[str],
        *,
        extra: Mapping[str, Any] | None = None,
        timeout: float | None = None,
        **kwargs: Any,
    ) -> dict[str, PoseInFrame]:
        """One `corner_<id>` body per detected corner (all, or those in `body_names`).

        Raises:
            TargetNotFoundError: If the target is not in view.
            InvalidInputError: If a requested body was not detected.
        """
        obs = await self.observe()
        camera_T_target = obs.camera_T_target
        frame = self.settings.camera_name
        poses: dict[str, PoseInFrame] = {}
        for corner_id, point in zip(obs.detection.ids, obs.detection.object_points, strict=True):
            corner = Pose(
                camera_T_target.rotation, camera_T_target.apply(np.asarray(point)[None])[0]
            )
            poses[f"corner_{int(corner_id)}"] = PoseInFrame(
                reference_frame=frame, pose=pose_to_viam(corner)
            )
        if not body_names:
            return poses
        missing = [name for name in body_names if name not in poses]
        if missing:
            msg = (
                f"requested body name '{missing[0]}' not found in detected corners "
                f"(detected corner_0 .. corner_{self.target.n_corners - 1}, {len(poses)} of them)"
            )
            raise TargetNotFoundError(msg)
        return {name: poses[name] for name in body_names}

    def observation_metadata(self) -> dict[str, Any]:
        """Target fields added to the observation reply (millimetres, as configured)."""
        settings = self.settings
        if isinstance(settings, ChessboardConfig):
            board = settings.board
            return {
                "pattern_size": list(board.inner_corners),
                "square_size_mm": _config_mm(board.square_size_m),
            }
        if isinstance(settings, CharucoConfig):
            charuco = settings.board
            cols, rows = charuco.squares
            return {
                "squares_x": cols,
                "squares_y": rows,
                "square_size_mm": _config_mm(charuco.square_size_m),
                "marker_size_mm": _config_mm(charuco.marker_size_m),
                "dictionary": charuco.dictionary,
                "legacy_pattern": charuco.legacy_pattern,
            }
        return {}

    async def observation_reply(self) -> dict[str, Any]:
        """The reference module's observation dict (plus ids, candidates and image size)."""
        obs = await self.observe()
        best = obs.camera_T_target
        det = obs.detection
        reply: dict[str, Any] = {
            "corners_2d": det.pixels.tolist(),
            "corners_3d": _mm(det.object_points),
            "ids": [int(i) for i in det.ids],
            "K": obs.camera.K.tolist(),
            "dist": obs.camera.dist.tolist(),
            "rvec": _rvec(best),
            "tvec": _mm(best.translation),
            "rvec_candidates": [_rvec(p) for p in obs.pnp.candidates],
            "tvec_candidates": [_mm(p.translation) for p in obs.pnp.candidates],
            "reproj_err_candidates": [float(v) for v in obs.pnp.rms_px],
            "image_size": {"width": obs.camera.width, "height": obs.camera.height},
        }
        reply.update(self.observation_metadata())
        return reply

    async def capture_reply(self) -> dict[str, Any]:
        """The current image as base64 (the camera's own encoding; RGBA re-encoded as PNG)."""
        captured = await capture_image(self.camera)
        if captured.mime_type in ("image/jpeg", "image/png"):
            data = base64.b64encode(captured.data).decode("ascii")
            mime = captured.mime_type
        else:
            data, mime = encode_png_base64(captured.image), "image/png"
        width, height = captured.size
        return {"image": data, "mime_type": mime, "width": width, "height": height}

    async def target_reply(self) -> dict[str, Any]:
        """The target (data set format) and the intrinsics at the current image size."""
        captured = await capture_image(self.camera)
        try:
            detection: Detection | None = await self._detect(captured)
        except TargetNotFoundError:
            detection = None
        camera = await self._camera_model(captured, detection)
        return {
            "target": self.target.as_dict(),
            "camera": camera.as_dict(),
            "camera_name": self.settings.camera_name,
        }

    async def do_command(
        self,
        command: Mapping[str, Any],
        *,
        timeout: float | None = None,
        **kwargs: Any,
    ) -> Mapping[str, Any]:
        """Answer the observation key, `capture_image` and `get_target`; others are unsupported."""
        reply: dict[str, Any] = {}
        for key in command:
            if key == self.OBSERVATION_KEY:
                reply[key] = await self.observation_reply()
            elif key == CAPTURE_IMAGE_KEY:
                reply[key] = await self.capture_reply()
            elif key == GET_TARGET_KEY:
                reply[key] = await self.target_reply()
            else:
                reply[key] = "unsupported key"
        return jsonable(reply)  # type: ignore[no-any-return]

    async def get_geometries(
        self, *, extra: Mapping[str, Any] | None = None, timeout: float | None = None
    ) -> Any:
        """Not implemented (as the reference module).

        Raises:
            NotImplementedError: Always.
        """
        msg = "get_geometries is not implemented by the handeye pose trackers"
        raise NotImplementedError(msg)


class CharucoLogic(TrackerLogic):
    """The ChArUco tracker: partial views allowed, corners keep their board ids."""

    OBSERVATION_KEY = "get_charuco_observation"
    NOT_FOUND_MESSAGE = "Could not find ChArUco board in image"


def _config_mm(value_m: float) -> float:
    """Millimetres as the user typed them: 63.7 mm is stored as 0.0637 m and echoed as 63.7."""
    return round(mm_from_m(value_m), 9)


__all__ = [
    "CharucoLogic",
    "TrackedView",
    "TrackerLogic",
]
