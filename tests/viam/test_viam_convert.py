"""Viam <-> core conversions: poses (mm/deg vs m/rad), distortion orders, images, replies."""

from __future__ import annotations

import base64
import math

import cv2
import numpy as np
import pytest
from viam.components.camera import Camera
from viam.proto.common import Pose as ViamPose
from viam.proto.component.arm import JointPositions
from viam.proto.component.camera import DistortionParameters, IntrinsicParameters

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.viam.convert import (
    camera_from_legacy_params,
    camera_from_properties,
    decode_base64_image,
    decode_image_bytes,
    distortion_candidates,
    joints_rad_from_viam,
    joints_to_viam,
    pose_from_viam,
    pose_to_viam,
    viam_pose_dict,
)
from helpers import assert_pose_close

SQRT_HALF = math.sqrt(0.5)


def test_convert_pose_from_viam_matches_rdk_golden_vector():
    # rdk spatialmath test: OV (0, -sqrt(1/2), sqrt(1/2)), theta 90 deg == 45 deg about +X.
    pose = pose_from_viam(
        {
            "x": 100.0,
            "y": -20.0,
            "z": 5.0,
            "o_x": 0.0,
            "o_y": -SQRT_HALF,
            "o_z": SQRT_HALF,
            "theta": 90.0,
        }
    )
    expected = Pose.from_rotvec([math.radians(45.0), 0.0, 0.0], [0.1, -0.02, 0.005])
    assert_pose_close(pose, expected, rot_tol_rad=1e-12, trans_tol_m=1e-12)


def test_convert_pose_to_viam_uses_millimetres_and_degrees():
    pose = Pose.from_rotvec([math.radians(45.0), 0.0, 0.0], [0.1, -0.02, 0.005])
    viam = pose_to_viam(pose)
    assert (viam.x, viam.y, viam.z) == pytest.approx((100.0, -20.0, 5.0))
    assert (viam.o_x, viam.o_y, viam.o_z) == pytest.approx((0.0, -SQRT_HALF, SQRT_HALF))
    assert viam.theta == pytest.approx(90.0)


def test_convert_pose_round_trip_proto(rng):
    for _ in range(50):
        axis = rng.normal(size=3)
        pose = Pose.from_rotvec(
            axis / np.linalg.norm(axis) * rng.uniform(0, 3.1), rng.uniform(-1, 1, 3)
        )
        back = pose_from_viam(pose_to_viam(pose))
        assert_pose_close(back, pose, rot_tol_rad=1e-10, trans_tol_m=1e-12)
        assert_pose_close(
            pose_from_viam(viam_pose_dict(pose_to_viam(pose))),
            pose,
            rot_tol_rad=1e-10,
            trans_tol_m=1e-12,
        )


def test_convert_pose_from_viam_fills_the_reference_defaults():
    pose = pose_from_viam({"x": 10})
    assert_pose_close(pose, Pose(np.eye(3), [0.01, 0.0, 0.0]), rot_tol_rad=1e-12, trans_tol_m=1e-12)
    proto = pose_from_viam(ViamPose(x=1, o_z=1))
    assert proto.translation[0] == pytest.approx(0.001)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ({"x": "a"}, r"poses\[2\]\.x: expected a number, got 'a'"),
        ({"theta": float("nan")}, r"poses\[2\]\.theta: expected a finite number"),
        ({"o_x": 0, "o_y": 0, "o_z": 0}, r"poses\[2\]: expected a non-zero orientation vector"),
        ([1, 2, 3], r"poses\[2\]: expected a pose \{x, y, z"),
        ({"y": True}, r"poses\[2\]\.y: expected a number, got True"),
    ],
)
def test_convert_pose_from_viam_rejects_bad_values(value, match):
    with pytest.raises(InvalidInputError, match=match):
        pose_from_viam(value, where="poses[2]")


def test_convert_distortion_brown_conrady_is_reordered_to_opencv():
    k1, k2, k3, p1, p2 = 0.1, -0.2, 0.03, 0.004, -0.005
    named, raw = distortion_candidates("brown_conrady", [k1, k2, k3, p1, p2])
    assert named.tolist() == [k1, k2, p1, p2, k3]
    assert raw.tolist() == [k1, k2, k3, p1, p2]


def test_convert_distortion_k6_and_empty_and_unknown():
    params = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]  # k1..k6, p1, p2
    assert distortion_candidates("brown_conrady_k6", params)[0].tolist() == [1, 2, 7, 8, 3, 4, 5, 6]
    (zeros,) = distortion_candidates("", [])
    assert zeros.tolist() == [0.0] * 5
    (four,) = distortion_candidates("opencv", [1.0, 2.0, 3.0, 4.0])
    assert four.tolist() == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(
        InvalidInputError, match=r"expected \[4, 5, 8, 12, 14\] coefficients.*got 3"
    ):
        distortion_candidates("mystery", [1.0, 2.0, 3.0])


def _properties(width: int, height: int, fx: float, cx: float) -> Camera.Properties:
    return Camera.Properties(
        intrinsic_parameters=IntrinsicParameters(
            width_px=width,
            height_px=height,
            focal_x_px=fx,
            focal_y_px=fx,
            center_x_px=cx,
            center_y_px=cx * height / width,
        ),
        distortion_parameters=DistortionParameters(
            model="brown_conrady", parameters=[0.1, 0.0, 0.0, 0.0, 0.0]
        ),
    )


def test_convert_camera_from_properties_rescales_to_the_image_size():
    model = camera_from_properties(_properties(640, 360, 450.0, 319.5), (1280, 720))[0]
    assert (model.width, model.height) == (1280, 720)
    assert model.fx == pytest.approx(900.0)
    assert model.cx == pytest.approx(639.5)
    assert model.dist.tolist() == pytest.approx([0.1, 0.0, 0.0, 0.0, 0.0])


def test_convert_camera_from_properties_refuses_an_aspect_change():
    with pytest.raises(
        InvalidInputError, match=r"cannot rescale intrinsics from 640x480 to 1280x720"
    ):
        camera_from_properties(_properties(640, 480, 450.0, 319.5), (1280, 720))


def test_convert_camera_from_properties_without_focal_is_none():
    assert camera_from_properties(Camera.Properties(), (640, 480)) is None


def test_convert_camera_from_legacy_params_reads_the_color_block():
    reply = {
        "Color": {
            "intrinsics": {"fx": 600.0, "fy": 610.0, "cx": 320.0, "cy": 240.0},
            "distortion": {"k1": 0.1, "k2": 0.2, "p1": 0.3, "p2": 0.4, "k3": 0.5},
        }
    }
    model = camera_from_legacy_params(reply, (640, 480))
    assert (model.fx, model.fy, model.cx, model.cy) == (600.0, 610.0, 320.0, 240.0)
    assert model.dist.tolist() == [0.1, 0.2, 0.3, 0.4, 0.5]
    with pytest.raises(InvalidInputError, match=r"get_camera_params: expected \{'Color'"):
        camera_from_legacy_params({"Depth": {}}, (640, 480))


def _png(image: np.ndarray) -> bytes:
    ok, buffer = cv2.imencode(".png", image)
    assert ok
    return buffer.tobytes()


def test_convert_decode_images_png_jpeg_data_url_and_rgba():
    image = np.zeros((8, 12, 3), dtype=np.uint8)
    image[:, :, 2] = 200  # red in BGR
    assert np.array_equal(decode_image_bytes(_png(image), "image/png"), image)
    _ok, jpeg = cv2.imencode(".jpg", image)
    assert decode_image_bytes(jpeg.tobytes(), "image/jpeg").shape == (8, 12, 3)
    text = base64.b64encode(_png(image)).decode()
    assert np.array_equal(decode_base64_image("data:image/png;base64," + text), image)
    assert np.array_equal(decode_base64_image(text), image)
    rgba = b"RGBA" + (12).to_bytes(4, "big") + (8).to_bytes(4, "big") + bytes([200, 0, 0, 255]) * 96
    decoded = decode_image_bytes(rgba, "image/vnd.viam.rgba")
    assert decoded.shape == (8, 12, 3)
    assert decoded[0, 0].tolist() == [0, 0, 200]


def test_convert_decode_rejects_garbage_and_unknown_types():
    with pytest.raises(InvalidInputError, match=r"could not decode 3 bytes"):
        decode_image_bytes(b"abc", "image/png")
    with pytest.raises(
        InvalidInputError,
        match=r"expected image/jpeg, image/png or image/vnd.viam.rgba, got 'pointcloud/pcd'",
    ):
        decode_image_bytes(b"abc", "pointcloud/pcd")
    with pytest.raises(InvalidInputError, match=r"expected a base64 string, got int"):
        decode_base64_image(3)  # type: ignore[arg-type]


def test_convert_joint_positions_are_degrees_on_the_wire():
    assert joints_rad_from_viam(JointPositions(values=[90.0, -45.0, 0.0])) == pytest.approx(
        (math.pi / 2, -math.pi / 4, 0.0), abs=1e-15
    )
    assert list(joints_to_viam([math.pi, -math.pi / 6]).values) == pytest.approx([180.0, -30.0])
    with pytest.raises(InvalidInputError, match=r"arm\[1\]: expected a finite number"):
        joints_rad_from_viam(JointPositions(values=[1.0, float("nan")]), where="arm")
