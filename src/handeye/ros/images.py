"""ROS image and camera_info messages: decoding to arrays and PNG, intrinsics to CameraModel.

Works on any object with the message's fields (rosbags' deserialised messages and rclpy's
alike), so the bag reader and the live capture node share it.

Conventions:
    `sensor_msgs/Image` raw encodings: mono8 / 8UC1, mono16 / 16UC1 (either byte order, as
    `is_bigendian` says), rgb8, bgr8, rgba8, bgra8. Colour images are returned in OpenCV's BGR
    order. `sensor_msgs/CompressedImage` holds a JPEG or PNG file. `sensor_msgs/CameraInfo`:
    `K` (row-major 3x3), `D` in the order of `distortion_model`: plumb_bob (k1, k2, p1, p2,
    k3) and rational_polynomial (k1, k2, p1, p2, k3, k4, k5, k6) are OpenCV's own order. ROS 1
    names the fields `K`/`D`, ROS 2 `k`/`d`.
"""

from __future__ import annotations

import logging
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from handeye.camera import CameraModel
from handeye.errors import InvalidInputError

logger = logging.getLogger(__name__)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

RAW_ENCODINGS: dict[str, tuple[int, Any]] = {
    "mono8": (1, np.uint8),
    "8uc1": (1, np.uint8),
    "mono16": (1, np.uint16),
    "16uc1": (1, np.uint16),
    "rgb8": (3, np.uint8),
    "bgr8": (3, np.uint8),
    "8uc3": (3, np.uint8),
    "rgba8": (4, np.uint8),
    "bgra8": (4, np.uint8),
    "8uc4": (4, np.uint8),
}
"""Raw encodings decoded: channels and sample type."""

DISTORTION_MODELS = ("plumb_bob", "rational_polynomial")
"""`camera_info.distortion_model` values understood (both already in OpenCV order)."""


def _field(msg: Any, *names: str) -> Any:
    for name in names:
        if hasattr(msg, name):
            return getattr(msg, name)
    msg_text = f"message: expected a field named {' or '.join(names)}, got {type(msg).__name__}"
    raise InvalidInputError(msg_text)


def is_compressed(msg: Any) -> bool:
    """True for a `sensor_msgs/CompressedImage` (it has `format`, no `encoding`)."""
    return hasattr(msg, "format") and not hasattr(msg, "encoding")


def image_from_message(msg: Any) -> NDArray[Any]:
    """Decode a `sensor_msgs/Image` or `CompressedImage` into an array.

    Returns:
        (H, W) uint8 or uint16 for mono images, (H, W, 3) uint8 BGR for colour ones.

    Raises:
        InvalidInputError: If the encoding is not supported or the data does not fit the size.
    """
    if is_compressed(msg):
        data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
        if image is None:
            msg_text = f"compressed image: cannot decode {data.size} bytes of format {msg.format!r}"
            raise InvalidInputError(msg_text)
        if image.ndim == 3 and image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
        return np.asarray(image)
    encoding = str(msg.encoding).lower()
    if encoding not in RAW_ENCODINGS:
        names = ", ".join(RAW_ENCODINGS)
        msg_text = f"image encoding: expected one of {names}, got {msg.encoding!r}"
        raise InvalidInputError(msg_text)
    channels, dtype = RAW_ENCODINGS[encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    itemsize = np.dtype(dtype).itemsize
    row_bytes = width * channels * itemsize
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if height <= 0 or width <= 0 or step < row_bytes or raw.size < step * height:
        msg_text = (
            f"image {width}x{height} {encoding}: expected step >= {row_bytes} and "
            f">= {step * height} data bytes, got step {step} and {raw.size} bytes"
        )
        raise InvalidInputError(msg_text)
    rows = raw[: step * height].reshape(height, step)[:, :row_bytes]
    order = ">" if int(getattr(msg, "is_bigendian", 0)) else "<"
    sample = np.dtype(dtype).newbyteorder(order) if itemsize > 1 else np.dtype(dtype)
    pixels = np.ascontiguousarray(rows).view(sample).reshape(height, width, channels)
    pixels = pixels.astype(dtype, copy=False)
    if channels == 1:
        return np.ascontiguousarray(pixels[:, :, 0])
    if encoding == "rgb8":
        return np.ascontiguousarray(pixels[:, :, ::-1])
    if encoding == "rgba8":
        return np.ascontiguousarray(pixels[:, :, 2::-1])
    return np.ascontiguousarray(pixels[:, :, :3])


def png_from_message(msg: Any) -> bytes:
    """Return the image of a message as PNG file bytes (a PNG CompressedImage unchanged).

    Raises:
        InvalidInputError: If the image cannot be decoded or encoded.
    """
    if is_compressed(msg):
        data = bytes(msg.data)
        if data.startswith(PNG_SIGNATURE):
            return data
    image = image_from_message(msg)
    ok, encoded = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - OpenCV encodes every array image_from_message returns
        msg_text = f"image: cannot encode a {image.shape} {image.dtype} array as PNG"
        raise InvalidInputError(msg_text)
    return bytes(encoded.tobytes())


def camera_from_info(msg: Any, *, where: str = "camera_info") -> CameraModel | None:
    """Build the camera model of a `sensor_msgs/CameraInfo` message.

    Returns:
        The model, or None when the camera is uncalibrated (K all zero).

    Raises:
        InvalidInputError: If the distortion model is not supported or K, D are malformed.
    """
    k = np.asarray(_field(msg, "k", "K"), dtype=np.float64).reshape(-1)
    d = np.asarray(_field(msg, "d", "D"), dtype=np.float64).reshape(-1)
    width, height = int(msg.width), int(msg.height)
    if k.size != 9:
        msg_text = f"{where}.K: expected 9 values (row-major 3x3), got {k.size}"
        raise InvalidInputError(msg_text)
    if not np.any(k):
        return None
    model = str(msg.distortion_model)
    if d.size and not np.any(d):
        d = np.zeros(0)
    if d.size and model not in DISTORTION_MODELS:
        names = ", ".join(DISTORTION_MODELS)
        msg_text = f"{where}.distortion_model: expected one of {names}, got {model!r}"
        raise InvalidInputError(msg_text)
    if model == "rational_polynomial" and d.size not in (0, 8):
        msg_text = f"{where}.D: expected 8 rational_polynomial coefficients, got {d.size}"
        raise InvalidInputError(msg_text)
    if model == "plumb_bob" and d.size not in (0, 4, 5):
        msg_text = f"{where}.D: expected 5 plumb_bob coefficients, got {d.size}"
        raise InvalidInputError(msg_text)
    binning = (int(getattr(msg, "binning_x", 0) or 0), int(getattr(msg, "binning_y", 0) or 0))
    if max(binning) > 1:
        logger.warning(
            "%s: binning %dx%d is not applied; the intrinsics are for the full sensor",
            where,
            *binning,
        )
    try:
        return CameraModel(width, height, k.reshape(3, 3), d)
    except InvalidInputError as err:
        msg_text = f"{where}: {err}"
        raise InvalidInputError(msg_text) from None


__all__ = [
    "DISTORTION_MODELS",
    "RAW_ENCODINGS",
    "camera_from_info",
    "image_from_message",
    "is_compressed",
    "png_from_message",
]
