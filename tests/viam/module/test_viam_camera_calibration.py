"""The camera calibration service's `calibrate_camera` on rendered chessboard images."""

from __future__ import annotations

import asyncio
import base64
from typing import Any

import cv2
import numpy as np
import pytest

from handeye.viam.module.service import CameraCalibration
from helpers.viam_sim import component_config, make_cell

MODEL = "handeye:calibration:camera_calibration"


def _service(**attrs: Any) -> CameraCalibration:
    attributes = {"pattern_size": [9, 6], "square_size_mm": 30, **attrs}
    return CameraCalibration.new(
        component_config("camcal", "rdk:service:generic", MODEL, attributes), {}
    )


def _b64(image: np.ndarray, ext: str = ".png") -> str:
    ok, buffer = cv2.imencode(ext, image)
    assert ok
    return base64.b64encode(buffer.tobytes()).decode()


@pytest.fixture(scope="module")
def views() -> tuple[Any, list[str]]:
    cell = make_cell(seed=11, n_views=6)
    images = []
    for pose in cell.views:
        cell.scene.robot.move_to_pose(pose)
        images.append(_b64(cell.scene.camera.capture()))
    return cell.scene.camera_model, images


def _run(service: CameraCalibration, command: dict[str, Any]) -> dict[str, Any]:
    return dict(asyncio.run(service.do_command(command)))


def test_camera_calibration_recovers_the_intrinsics(views):
    truth, images = views
    blank = _b64(np.full((720, 1280), 128, dtype=np.uint8))
    batch = [images[0], blank, *["data:image/png;base64," + t for t in images[1:]]]
    reply = _run(_service(), {"calibrate_camera": {"images": batch}})
    assert reply["success"] is True
    assert reply["num_images"] == 6
    assert reply["image_size"] == {"width": 1280, "height": 720}
    assert set(reply["camera_matrix"]) == {"fx", "fy", "cx", "cy"}
    assert set(reply["distortion_coefficients"]) == {"k1", "k2", "p1", "p2", "k3"}
    assert reply["camera_matrix"]["fx"] == pytest.approx(truth.fx, rel=0.01)
    assert reply["camera_matrix"]["cx"] == pytest.approx(truth.cx, abs=5.0)
    assert reply["distortion_coefficients"]["k1"] == pytest.approx(truth.dist[0], abs=0.02)
    assert 0.0 < reply["rms_error"] < 0.5
    assert reply["reprojection_error"] == pytest.approx(reply["rms_error"], rel=1e-3)
    # 1-based indices of the original list; the blank image is reported as failed.
    assert [e["image_index"] for e in reply["per_image_errors"]] == [1, 3, 4, 5, 6, 7]
    assert all(e["rms_error"] > 0 for e in reply["per_image_errors"])
    assert reply["failed_images"][0]["image_index"] == 2
    assert "Could not find chessboard pattern" in reply["failed_images"][0]["error"]


def test_camera_calibration_needs_three_valid_images(views):
    _, images = views
    blank = _b64(np.zeros((720, 1280), dtype=np.uint8))
    reply = _run(_service(), {"calibrate_camera": {"images": [images[0], blank, images[1], "@@@"]}})
    assert reply["success"] is False
    assert reply["error"] == (
        "Only found chessboard pattern in 2/4 images. Need at least 3 valid images for calibration."
    )


@pytest.mark.parametrize(
    ("params", "error"),
    [
        (
            None,
            "Missing required 'images' parameter. Must be a list of base64 encoded image strings.",
        ),
        (
            {"images": "abc"},
            "Missing required 'images' parameter. Must be a list of base64 encoded image strings.",
        ),
        ({"images": []}, "At least one image is required for calibration."),
    ],
)
def test_camera_calibration_rejects_bad_parameters(params, error):
    reply = _run(_service(), {"calibrate_camera": params})
    assert reply["success"] is False
    assert reply["error"].startswith(error)


def test_camera_calibration_other_commands_are_not_supported():
    with pytest.raises(NotImplementedError, match=r"command not supported: \['calibrate'\]"):
        _run(_service(), {"calibrate": {}})
