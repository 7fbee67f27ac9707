"""Images and intrinsics from a Viam camera (the trackers, `calibrate --viam`, capture-intrinsics).

Intrinsics come, in this order, from the configured `camera_intrinsics`, the camera's
`get_properties` (distortion reordered by model name, then checked against a view of the
target, intrinsics rescaled to the delivered image size), or the camera-module convention
`do_command({"get_camera_params": None})`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from viam.media.video import CameraMimeType

from handeye._types import Image
from handeye.camera import CameraModel
from handeye.errors import HandEyeError, InvalidInputError
from handeye.solvers import pnp_candidates
from handeye.targets import Detection
from handeye.viam.convert import (
    DIST_ORDER_BETTER_RATIO,
    camera_from_legacy_params,
    camera_from_properties,
    decode_image_bytes,
)

logger = logging.getLogger(__name__)

IMAGE_MIME_TYPES = (CameraMimeType.JPEG, CameraMimeType.PNG, CameraMimeType.VIAM_RGBA)
"""Image types taken from `get_images`, in the order the camera lists them."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class CapturedImage:
    """One camera image: the bytes as delivered and the decoded array.

    Attributes:
        data: Encoded bytes as the camera sent them.
        mime_type: Their MIME type.
        image: Decoded 8-bit BGR (H, W, 3) or grey (H, W) array.
    """

    data: bytes
    mime_type: str
    image: Image

    @property
    def size(self) -> tuple[int, int]:
        """(width, height), pixels."""
        return int(self.image.shape[1]), int(self.image.shape[0])


async def capture_image(camera: Any) -> CapturedImage:
    """Grab the first JPEG, PNG or RGBA image of `camera.get_images()`.

    Raises:
        InvalidInputError: If the camera returns no image of a supported type.
    """
    images, _ = await camera.get_images()
    for named in images:
        mime = str(named.mime_type)
        base = mime[: -len("+lazy")] if mime.endswith("+lazy") else mime
        if base in [str(m) for m in IMAGE_MIME_TYPES]:
            data = bytes(named.data)
            return CapturedImage(data=data, mime_type=base, image=decode_image_bytes(data, base))
    kinds = [str(n.mime_type) for n in images]
    msg = f"Could not get latest image from camera: expected a JPEG, PNG or RGBA image, got {kinds}"
    raise InvalidInputError(msg)


def choose_distortion(
    candidates: Sequence[CameraModel], detection: Detection | None
) -> tuple[CameraModel, bool]:
    """Pick the distortion ordering that explains a view of the target best.

    The first (name-based) candidate stays unless another's single-view PnP RMS is more than
    `DIST_ORDER_BETTER_RATIO` times lower.

    Returns:
        (the chosen model, whether the choice was checked against the detection).
    """
    if len(candidates) == 1 or detection is None:
        return candidates[0], len(candidates) == 1
    rms = []
    for model in candidates:
        try:
            rms.append(pnp_candidates(model, detection).rms_px[0])
        except HandEyeError:
            rms.append(float("inf"))
    best = min(range(len(candidates)), key=lambda i: rms[i])
    if best != 0 and rms[best] * DIST_ORDER_BETTER_RATIO < rms[0]:
        logger.warning(
            "camera distortion: the reported order fits the target at %.3f px, another order "
            "at %.3f px; using %s",
            rms[0],
            rms[best],
            [round(float(v), 6) for v in candidates[best].dist],
        )
        return candidates[best], True
    return candidates[0], True


async def camera_model_from_camera(
    camera: Any, image_size: tuple[int, int]
) -> tuple[CameraModel, ...]:
    """Ask a Viam camera for its intrinsics (`get_properties`, else `get_camera_params`).

    Returns:
        Candidate models at `image_size` (several when the distortion order is uncertain).

    Raises:
        InvalidInputError: If neither source gives intrinsics.
    """
    reasons: list[str] = []
    try:
        properties = await camera.get_properties()
    except Exception as err:  # the camera may not implement it; any failure falls through
        reasons.append(f"get_properties failed: {err}")
    else:
        models = camera_from_properties(properties, image_size)
        if models is not None:
            return models
        reasons.append("get_properties reports no focal length")
    try:
        reply = await camera.do_command({"get_camera_params": None})
        return (camera_from_legacy_params(reply, image_size),)
    except Exception as err:  # a foreign camera module may answer anything
        reasons.append(f"do_command get_camera_params failed: {err}")
    msg = (
        "camera intrinsics: expected them from get_properties or "
        f"do_command({{'get_camera_params': None}}), got none ({'; '.join(reasons)}); "
        "configure 'camera_intrinsics'"
    )
    raise InvalidInputError(msg)


__all__ = [
    "IMAGE_MIME_TYPES",
    "CapturedImage",
    "camera_model_from_camera",
    "capture_image",
    "choose_distortion",
]
