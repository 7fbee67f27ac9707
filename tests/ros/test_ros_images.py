"""ROS image and camera_info messages: raw encodings, compressed images, intrinsics."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.ros.images import camera_from_info, image_from_message, png_from_message


def _raw(pixels: np.ndarray, encoding: str, *, big_endian: bool = False, pad: int = 0):
    height, width = pixels.shape[:2]
    dtype = pixels.dtype.newbyteorder(">" if big_endian else "<")
    rows = np.ascontiguousarray(pixels.astype(dtype)).view(np.uint8).reshape(height, -1)
    rows = np.pad(rows, ((0, 0), (0, pad)))
    return SimpleNamespace(
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=int(big_endian),
        step=rows.shape[1],
        data=rows.reshape(-1),
    )


@pytest.fixture
def grey(rng: np.random.Generator) -> np.ndarray:
    return rng.integers(0, 256, size=(6, 5), dtype=np.uint8)


def test_image_mono8_with_row_padding(grey: np.ndarray) -> None:
    out = image_from_message(_raw(grey, "mono8", pad=3))
    np.testing.assert_array_equal(out, grey)


@pytest.mark.parametrize("big_endian", [False, True])
def test_image_mono16_either_byte_order(rng: np.random.Generator, big_endian: bool) -> None:
    deep = rng.integers(0, 65536, size=(4, 7), dtype=np.uint16)
    out = image_from_message(_raw(deep, "mono16", big_endian=big_endian))
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out, deep)


def test_image_rgb8_becomes_bgr_and_bgr8_stays(rng: np.random.Generator) -> None:
    rgb = rng.integers(0, 256, size=(3, 4, 3), dtype=np.uint8)
    np.testing.assert_array_equal(image_from_message(_raw(rgb, "rgb8")), rgb[:, :, ::-1])
    np.testing.assert_array_equal(image_from_message(_raw(rgb, "bgr8")), rgb)


@pytest.mark.parametrize("fmt", ["png", "jpeg"])
def test_image_compressed_decodes_and_png_passes_through(grey: np.ndarray, fmt: str) -> None:
    ok, data = cv2.imencode(".png" if fmt == "png" else ".jpg", grey)
    assert ok
    msg = SimpleNamespace(format=fmt, data=np.frombuffer(data.tobytes(), dtype=np.uint8))
    out = image_from_message(msg)
    assert out.shape == grey.shape
    png = png_from_message(msg)
    if fmt == "png":
        assert png == data.tobytes()
        np.testing.assert_array_equal(out, grey)
    decoded = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(decoded, out)


def test_image_rejects_unknown_encoding_and_short_data(grey: np.ndarray) -> None:
    with pytest.raises(InvalidInputError, match=r"image encoding: expected one of .*got 'yuv422'"):
        image_from_message(_raw(grey, "yuv422"))
    short = _raw(grey, "mono8")
    short.data = short.data[:-1]
    with pytest.raises(InvalidInputError, match="data bytes"):
        image_from_message(short)
    with pytest.raises(InvalidInputError, match="cannot decode"):
        image_from_message(SimpleNamespace(format="jpeg", data=np.zeros(10, np.uint8)))


K = [500.0, 0.0, 320.0, 0.0, 510.0, 240.0, 0.0, 0.0, 1.0]


def test_camera_info_ros1_and_ros2_field_names() -> None:
    d = [-0.1, 0.05, 0.001, -0.002, 0.01]
    ros2 = SimpleNamespace(k=K, d=d, width=640, height=480, distortion_model="plumb_bob")
    ros1 = SimpleNamespace(K=K, D=d, width=640, height=480, distortion_model="plumb_bob")
    for msg in (ros1, ros2):
        camera = camera_from_info(msg)
        assert camera is not None
        assert (camera.width, camera.height) == (640, 480)
        np.testing.assert_array_equal(camera.K, np.reshape(K, (3, 3)))
        np.testing.assert_array_equal(camera.dist, d)  # plumb_bob is OpenCV's order


def test_camera_info_rational_polynomial_zero_k_and_fisheye() -> None:
    d8 = [0.1, -0.2, 0.001, 0.002, 0.03, 0.1, -0.1, 0.02]
    msg = SimpleNamespace(k=K, d=d8, width=640, height=480, distortion_model="rational_polynomial")
    camera = camera_from_info(msg)
    assert camera is not None
    np.testing.assert_array_equal(camera.dist, d8)
    uncalibrated = SimpleNamespace(k=[0.0] * 9, d=[], width=640, height=480, distortion_model="")
    assert camera_from_info(uncalibrated) is None
    fisheye = SimpleNamespace(
        k=K, d=[0.1, 0.0, 0.0, 0.0], width=640, height=480, distortion_model="equidistant"
    )
    with pytest.raises(
        InvalidInputError, match=r"distortion_model: expected one of .*'equidistant'"
    ):
        camera_from_info(fisheye, where="/cam/camera_info")
