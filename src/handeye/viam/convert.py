"""Viam SDK types <-> core: Pose protos, joint positions, camera intrinsics, images.

The SDK-typed half of the Viam edge; plain dicts (pose dicts, frames, `pose_sampling`) are
converted in `handeye.io.viam`, and the proto conversions here go through it, so millimetres
and degrees are converted in one place. Joint positions are converted here and nowhere else
(`joints_rad_from_viam`, `joints_to_viam`). Rotations use `handeye.geometry`'s
orientation-vector rule (rdk's convention), never `viam.spatialmath`.

Conventions:
    A Viam pose is (x, y, z) in millimetres plus an orientation vector (o_x, o_y, o_z) and a
    twist theta in degrees; it is the pose of the child (end effector, target corner) in the
    parent frame named by the call (`a_T_b`). Viam reports joint positions in degrees for
    revolute joints (millimetres for prismatic ones; handeye's arms are revolute). Viam
    distortion parameters are listed per model: `brown_conrady` is (k1, k2, k3, p1, p2),
    `brown_conrady_k6` is (k1..k6, p1, p2); `CameraModel.dist` is OpenCV order (k1, k2, p1,
    p2, k3, k4, k5, k6).
"""

from __future__ import annotations

import base64
import binascii
import math
from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
from viam.proto.common import Pose as ViamPose
from viam.proto.component.arm import JointPositions

from handeye._types import FloatArray, Image
from handeye.camera.model import DIST_LENGTHS, CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.io.viam import POSE_KEYS, pose_from_viam_dict, pose_to_viam_dict
from handeye.units import deg_from_rad, rad_from_deg

BROWN_CONRADY_ORDER = (0, 1, 3, 4, 2)
"""`brown_conrady` (k1, k2, k3, p1, p2) -> OpenCV (k1, k2, p1, p2, k3)."""

BROWN_CONRADY_K6_ORDER = (0, 1, 6, 7, 2, 3, 4, 5)
"""`brown_conrady_k6` (k1..k6, p1, p2) -> OpenCV (k1, k2, p1, p2, k3, k4, k5, k6)."""

DIST_ORDER_BETTER_RATIO = 1.2
"""Another distortion ordering replaces the name-based one only if its PnP RMS is this much lower."""


# ---- poses and joints -----------------------------------------------------------------------


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        msg = f"{where}: expected a number, got {value!r}"
        raise InvalidInputError(msg)
    number = float(value)
    if not math.isfinite(number):
        msg = f"{where}: expected a finite number, got {value!r}"
        raise InvalidInputError(msg)
    return number


def viam_pose_dict(pose: ViamPose) -> dict[str, float]:
    """The fields of a Viam pose proto as a plain dict (same units)."""
    return {key: float(getattr(pose, key)) for key in POSE_KEYS}


def pose_from_viam(pose: ViamPose | Mapping[str, Any], *, where: str = "pose") -> Pose:
    """Convert a Viam pose (proto or dict, mm and degrees) to a core `Pose` (m, rad).

    Missing dict keys take the reference module's defaults (0, except `o_z` = 1).

    Args:
        pose: A `viam.proto.common.Pose` or a mapping with `x, y, z, o_x, o_y, o_z, theta`.
        where: Name used in error messages, e.g. "poses[3]".

    Returns:
        The pose `parent_T_child` in metres.

    Raises:
        InvalidInputError: If a value is not a finite number or the orientation axis is zero.

    Conventions:
        Orientation vector per `handeye.geometry.matrix_from_orientation_vector`.
    """
    if isinstance(pose, ViamPose):
        return pose_from_viam_dict(viam_pose_dict(pose), where=where)
    if isinstance(pose, Mapping):
        return pose_from_viam_dict(pose, where=where)
    msg = f"{where}: expected a pose {{x, y, z, o_x, o_y, o_z, theta}}, got {pose!r:.80}"
    raise InvalidInputError(msg)


def pose_to_viam(pose: Pose) -> ViamPose:
    """Convert a core `Pose` (m, rad) to a Viam pose proto (mm, orientation vector, degrees)."""
    return ViamPose(**pose_to_viam_dict(pose))


def joints_rad_from_viam(
    positions: JointPositions, *, where: str = "joint positions"
) -> tuple[float, ...]:
    """Joint positions as an arm reports them (degrees) in radians.

    Raises:
        InvalidInputError: If a value is not a finite number.
    """
    values = [_number(v, f"{where}[{i}]") for i, v in enumerate(positions.values)]
    return tuple(rad_from_deg(v) for v in values)


def joints_to_viam(joints_rad: Sequence[float] | FloatArray) -> JointPositions:
    """Joint positions in radians as the `JointPositions` an arm takes (degrees)."""
    values = np.asarray(joints_rad, dtype=np.float64).reshape(-1)
    return JointPositions(values=[deg_from_rad(float(v)) for v in values])


# ---- intrinsics ---------------------------------------------------------------------------


def dist_from_opencv5(k1: float, k2: float, p1: float, p2: float, k3: float) -> FloatArray:
    """The five standard terms in OpenCV order (a helper for named dicts)."""
    return np.array([k1, k2, p1, p2, k3], dtype=np.float64)


def distortion_candidates(model: str, parameters: Sequence[float]) -> tuple[FloatArray, ...]:
    """Plausible OpenCV-order distortion vectors for a Viam `DistortionParameters` block.

    The first entry is the name-based interpretation; the others are orderings a camera
    module may really use (verified against an image by `choose_distortion`).

    Args:
        model: The Viam distortion model name, e.g. "brown_conrady".
        parameters: The coefficients in the model's order.

    Returns:
        One or more vectors in OpenCV order (length 5 or 8, or as given for unknown models).

    Raises:
        InvalidInputError: If the model is unknown and the length is not one OpenCV accepts,
            or a coefficient is not finite.
    """
    values = np.array([float(v) for v in parameters], dtype=np.float64)
    if not np.all(np.isfinite(values)):
        msg = f"distortion parameters: expected finite numbers, got {values.tolist()}"
        raise InvalidInputError(msg)
    name = str(model).strip().lower()
    if values.size == 0 or name in ("no_distortion", "none"):
        return (np.zeros(5),)
    raw_ok = values.size in DIST_LENGTHS
    if name == "brown_conrady" and values.size == 5:
        named = values[list(BROWN_CONRADY_ORDER)]
        return (named, values) if not np.array_equal(named, values) else (named,)
    if name == "brown_conrady_k6" and values.size == 8:
        named = values[list(BROWN_CONRADY_K6_ORDER)]
        return (named, values) if not np.array_equal(named, values) else (named,)
    if not raw_ok:
        msg = (
            f"distortion model {model!r}: expected {sorted(set(DIST_LENGTHS) - {0})} "
            f"coefficients in OpenCV order, got {values.size}"
        )
        raise InvalidInputError(msg)
    if values.size == 5:
        alternative = values[list(BROWN_CONRADY_ORDER)]
        if not np.array_equal(alternative, values):
            return (values, alternative)
    return (values,)


def camera_from_properties(
    properties: Any, image_size: tuple[int, int]
) -> tuple[CameraModel, ...] | None:
    """Camera models (one per plausible distortion order) from a camera's `get_properties`.

    Intrinsics reported for another resolution are rescaled to `image_size`
    (`CameraModel.rescaled`, which refuses aspect-ratio changes beyond 2 %).

    Args:
        properties: A `Camera.Properties` (GetPropertiesResponse).
        image_size: (width, height) of the images the camera delivers, pixels.

    Returns:
        The candidates, name-based first, or None when the camera reports no focal length.

    Raises:
        InvalidInputError: If the distortion block or the rescaling is invalid.
    """
    intr = properties.intrinsic_parameters
    fx, fy = float(intr.focal_x_px), float(intr.focal_y_px)
    if not (fx > 0.0 and fy > 0.0):
        return None
    width, height = int(intr.width_px), int(intr.height_px)
    if width <= 0 or height <= 0:
        width, height = image_size
    dist_block = properties.distortion_parameters
    dists = distortion_candidates(str(dist_block.model), list(dist_block.parameters))
    out = []
    for dist in dists:
        model = CameraModel.from_focal(
            width, height, fx, fy, float(intr.center_x_px), float(intr.center_y_px), dist=dist
        )
        out.append(model if (width, height) == image_size else model.rescaled(*image_size))
    return tuple(out)


def camera_from_legacy_params(reply: Mapping[str, Any], image_size: tuple[int, int]) -> CameraModel:
    """Camera model from the `do_command({"get_camera_params": None})` camera-module reply.

    Args:
        reply: `{"Color": {"intrinsics": {fx, fy, cx, cy}, "distortion": {k1, k2, p1, p2, k3}}}`.
        image_size: (width, height) of the images, pixels (the reply has no size).

    Raises:
        InvalidInputError: If a key is missing or a value is not a number.
    """
    color = reply.get("Color") if isinstance(reply, Mapping) else None
    intr = color.get("intrinsics") if isinstance(color, Mapping) else None
    dist = color.get("distortion") if isinstance(color, Mapping) else None
    if not isinstance(intr, Mapping) or not isinstance(dist, Mapping):
        msg = (
            "get_camera_params: expected {'Color': {'intrinsics': {fx, fy, cx, cy}, "
            f"'distortion': {{k1, k2, p1, p2, k3}}}}, got {dict(reply)!r:.120}"
        )
        raise InvalidInputError(msg)
    k = {key: _number(intr.get(key), f"get_camera_params.intrinsics.{key}") for key in KEYS_K}
    d = {
        key: _number(dist.get(key, 0.0), f"get_camera_params.distortion.{key}") for key in KEYS_DIST
    }
    return CameraModel.from_focal(
        image_size[0],
        image_size[1],
        k["fx"],
        k["fy"],
        k["cx"],
        k["cy"],
        dist=dist_from_opencv5(d["k1"], d["k2"], d["p1"], d["p2"], d["k3"]),
    )


KEYS_K = ("fx", "fy", "cx", "cy")
"""Keys of the `K` block of `camera_intrinsics` (pixels)."""

KEYS_DIST = ("k1", "k2", "k3", "p1", "p2")
"""Keys of the `dist` block of `camera_intrinsics`."""


# ---- images -------------------------------------------------------------------------------


def decode_image_bytes(data: bytes, mime_type: str) -> Image:
    """Decode camera image bytes (JPEG, PNG or Viam RGBA) to an 8-bit BGR or grey array.

    Raises:
        InvalidInputError: If the bytes are not a decodable image of a supported type.
    """
    mime = str(mime_type)
    if mime.endswith("+lazy"):
        mime = mime[: -len("+lazy")]
    if mime == "image/vnd.viam.rgba":
        from viam.media.utils.pil import viam_to_pil_image
        from viam.media.video import CameraMimeType, ViamImage

        pil = viam_to_pil_image(ViamImage(data, CameraMimeType.VIAM_RGBA))
        rgb = np.asarray(pil.convert("RGB"), dtype=np.uint8)
        return np.ascontiguousarray(rgb[:, :, ::-1])
    if mime not in ("image/jpeg", "image/png", ""):
        msg = f"image: expected image/jpeg, image/png or image/vnd.viam.rgba, got {mime!r}"
        raise InvalidInputError(msg)
    buffer = np.frombuffer(data, dtype=np.uint8)
    image = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED) if buffer.size else None
    if image is None:
        msg = f"image: could not decode {len(data)} bytes of {mime or 'image data'}"
        raise InvalidInputError(msg)
    if image.dtype != np.uint8:
        image = cv2.convertScaleAbs(image, alpha=255.0 / max(float(image.max()), 1.0))
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return np.asarray(image, dtype=np.uint8)


def decode_base64_image(text: str) -> Image:
    """Decode a base64 image string; a `data:...;base64,` prefix is accepted.

    Raises:
        InvalidInputError: If the text is not base64 of a JPEG or PNG image.
    """
    if not isinstance(text, str):
        msg = f"image: expected a base64 string, got {type(text).__name__}"
        raise InvalidInputError(msg)
    payload = text.split(",", 1)[1] if text.startswith("data:") and "," in text else text
    try:
        data = base64.b64decode(payload, validate=False)
    except (binascii.Error, ValueError) as err:
        msg = f"image: expected base64 data, got undecodable text ({err})"
        raise InvalidInputError(msg) from None
    return decode_image_bytes(data, "")


def encode_png_base64(image: Image) -> str:
    """Encode an 8-bit image as base64 PNG (no data-URL prefix)."""
    ok, buffer = cv2.imencode(".png", np.asarray(image))
    if not ok:  # pragma: no cover - OpenCV always encodes uint8 arrays
        msg = "image: PNG encoding failed"
        raise InvalidInputError(msg)
    return base64.b64encode(buffer.tobytes()).decode("ascii")


__all__ = [
    "BROWN_CONRADY_K6_ORDER",
    "BROWN_CONRADY_ORDER",
    "DIST_ORDER_BETTER_RATIO",
    "KEYS_DIST",
    "KEYS_K",
    "camera_from_legacy_params",
    "camera_from_properties",
    "decode_base64_image",
    "decode_image_bytes",
    "dist_from_opencv5",
    "distortion_candidates",
    "encode_png_base64",
    "joints_rad_from_viam",
    "joints_to_viam",
    "pose_from_viam",
    "pose_to_viam",
    "viam_pose_dict",
]
