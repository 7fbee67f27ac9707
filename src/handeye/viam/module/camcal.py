"""The camera calibration service's `calibrate_camera` command (the Viam class is in `service`).

Images arrive as base64 strings (a `data:...;base64,` prefix is accepted). Each is decoded
and searched for the chessboard; with at least 3 views the intrinsics are calibrated by
`handeye.camera.intrinsics.calibrate_intrinsics` (OpenCV, 5 distortion terms). The reply keeps the
reference module's keys (top level, not nested under the command name) and adds
`per_image_errors` and `failed_images`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from handeye.camera.intrinsics import calibrate_intrinsics
from handeye.errors import HandEyeError
from handeye.targets import Chessboard, Detection
from handeye.viam.convert import decode_base64_image

MIN_IMAGES = 3


def calibrate_from_base64(images: Sequence[Any], board: Chessboard, logger: Any) -> dict[str, Any]:
    """Calibrate intrinsics from base64 images of `board`.

    Returns:
        `{"success": true, "rms_error", "reprojection_error", "num_images", "image_size",
        "per_image_errors", "failed_images", "camera_matrix", "distortion_coefficients"}` or
        `{"success": false, "error": ...}` (fewer than 3 usable images, or OpenCV refused).
    """
    detections: list[Detection] = []
    used: list[int] = []
    failed: list[dict[str, Any]] = []
    size: tuple[int, int] | None = None
    for index, text in enumerate(images):
        try:
            image = decode_base64_image(text)
        except HandEyeError as err:
            failed.append({"image_index": index + 1, "error": f"Failed to decode image: {err}"})
            logger.warning("Image %d: failed to decode: %s", index + 1, err)
            continue
        image_size = (int(image.shape[1]), int(image.shape[0]))
        if size is None:
            size = image_size
        elif image_size != size:
            msg = f"image size {image_size[0]}x{image_size[1]} differs from {size[0]}x{size[1]}"
            failed.append({"image_index": index + 1, "error": msg})
            logger.warning("Image %d: %s", index + 1, msg)
            continue
        try:
            detections.append(board.detect(image))
        except HandEyeError as err:
            failed.append(
                {"image_index": index + 1, "error": f"Could not find chessboard pattern ({err})"}
            )
            logger.warning("Image %d: could not find chessboard pattern", index + 1)
            continue
        used.append(index)
    if len(detections) < MIN_IMAGES or size is None:
        return {
            "success": False,
            "error": (
                f"Only found chessboard pattern in {len(detections)}/{len(images)} images. "
                "Need at least 3 valid images for calibration."
            ),
            "failed_images": failed,
        }
    try:
        result = calibrate_intrinsics(detections, size)
    except HandEyeError as err:
        return {"success": False, "error": f"camera calibration failed: {err}"}
    counts = [len(d) for d in detections]
    total_sq = sum(r * r * n for r, n in zip(result.per_image_rms_px, counts, strict=True))
    camera = result.camera
    k1, k2, p1, p2, k3 = (float(v) for v in camera.dist5[:5])
    logger.info("camera calibration: %d images, RMS %.4f px", len(detections), result.rms_px)
    return {
        "success": True,
        "rms_error": float(result.rms_px),
        "reprojection_error": math.sqrt(total_sq / sum(counts)),
        "num_images": len(detections),
        "image_size": {"width": size[0], "height": size[1]},
        "per_image_errors": [
            {"image_index": i + 1, "rms_error": float(r)}
            for i, r in zip(used, result.per_image_rms_px, strict=True)
        ],
        "failed_images": failed,
        "camera_matrix": {"fx": camera.fx, "fy": camera.fy, "cx": camera.cx, "cy": camera.cy},
        "distortion_coefficients": {"k1": k1, "k2": k2, "p1": p1, "p2": p2, "k3": k3},
    }


def calibrate_command(params: Any, board: Chessboard, logger: Any) -> dict[str, Any]:
    """Validate the `calibrate_camera` parameters, then calibrate.

    Returns:
        The reply (errors as `{"success": false, "error": ...}`, as the reference module).
    """
    if params is None or not isinstance(params, dict):
        params = {}
    images = params.get("images")
    if images is None or not isinstance(images, list):
        return {
            "success": False,
            "error": (
                "Missing required 'images' parameter. Must be a list of base64 encoded image "
                f"strings. Got {type(images).__name__}."
            ),
        }
    if len(images) == 0:
        return {"success": False, "error": "At least one image is required for calibration."}
    return calibrate_from_base64(images, board, logger)


__all__ = ["MIN_IMAGES", "calibrate_command", "calibrate_from_base64"]
