"""The chessboard and ChArUco pose trackers on a simulated camera (SDK-typed fakes)."""

from __future__ import annotations

import asyncio
import base64
import json
from typing import Any

import cv2
import numpy as np
import pytest

from handeye.errors import ConfigError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.sim import make_sim_scene
from handeye.targets import Charuco
from handeye.units import m_from_mm
from handeye.viam.convert import decode_base64_image, pose_from_viam
from handeye.viam.module.service import CharucoTracker, ChessboardTracker
from helpers import assert_pose_close
from helpers.viam_sim import CAMERA, TRACKER, component_config, make_cell, tracker_attributes

API = "rdk:component:pose_tracker"


def _tracker(cell: Any, **attrs: Any) -> ChessboardTracker:
    config = component_config(
        TRACKER, API, "handeye:calibration:chessboard", tracker_attributes(**attrs)
    )
    return ChessboardTracker.new(config, cell.dependencies())


def _truth(cell: Any) -> Pose:
    return cell.scene.camera.true_camera_T_target()


def _plain_json(value: Any) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            assert isinstance(k, str)
            _plain_json(v)
    elif isinstance(value, list):
        for v in value:
            _plain_json(v)
    else:
        assert value is None or type(value) in (str, int, float, bool), type(value)
    json.dumps(value, allow_nan=False)


@pytest.fixture(scope="module")
def cell() -> Any:
    cell = make_cell(seed=5, n_views=3)
    cell.scene.robot.move_to_pose(cell.views[0])
    return cell


def test_tracker_get_poses_reports_every_corner_in_the_camera_frame(cell):
    poses = asyncio.run(_tracker(cell).get_poses([]))
    assert sorted(poses, key=lambda n: int(n.split("_")[1])) == [f"corner_{k}" for k in range(54)]
    truth = _truth(cell)
    corner_0 = poses["corner_0"]
    assert corner_0.reference_frame == CAMERA
    # The board pose is at corner 0 (origin of the board frame), in mm and degrees.
    assert_pose_close(pose_from_viam(corner_0.pose), truth, rot_tol_rad=2e-3, trans_tol_m=1e-3)
    # corner 10 = column 1, row 1 of the 9x6 grid, 30 mm squares.
    corner_10 = pose_from_viam(poses["corner_10"].pose)
    expected = truth.apply(np.array([[0.03, 0.03, 0.0]]))[0]
    assert np.linalg.norm(corner_10.translation - expected) < 1e-3
    assert corner_10.rotation_angle_to(truth) < 2e-3


def test_tracker_get_poses_filters_and_rejects_unknown_bodies(cell):
    tracker = _tracker(cell)
    poses = asyncio.run(tracker.get_poses(["corner_3", "corner_0"]))
    assert list(poses) == ["corner_3", "corner_0"]
    with pytest.raises(
        TargetNotFoundError, match=r"requested body name 'corner_99' not found in detected corners"
    ):
        asyncio.run(tracker.get_poses(["corner_99"]))


def test_tracker_observation_keeps_the_reference_keys_and_units(cell):
    reply = asyncio.run(_tracker(cell).do_command({"get_chessboard_observation": True, "bogus": 1}))
    assert reply["bogus"] == "unsupported key"
    obs = reply["get_chessboard_observation"]
    _plain_json(reply)
    for key in (
        "corners_2d",
        "corners_3d",
        "K",
        "dist",
        "rvec",
        "tvec",
        "pattern_size",
        "square_size_mm",
    ):
        assert key in obs
    assert np.asarray(obs["corners_2d"]).shape == (54, 2)
    assert np.asarray(obs["corners_3d"])[10].tolist() == pytest.approx([30.0, 30.0, 0.0])
    assert obs["pattern_size"] == [9, 6]
    assert obs["square_size_mm"] == 30.0
    assert obs["ids"] == list(range(54))
    truth = _truth(cell)
    rotation, _ = cv2.Rodrigues(np.array(obs["rvec"]))
    estimate = Pose(rotation, np.array(obs["tvec"]) / 1000.0)
    assert_pose_close(estimate, truth, rot_tol_rad=2e-3, trans_tol_m=1e-3)
    assert len(obs["rvec_candidates"]) == len(obs["reproj_err_candidates"]) >= 1
    np.testing.assert_allclose(obs["K"], cell.scene.camera_model.K)


def test_tracker_capture_image_and_get_target(cell):
    tracker = _tracker(cell)
    reply = asyncio.run(tracker.do_command({"capture_image": True, "get_target": True}))
    shot = reply["capture_image"]
    assert shot["mime_type"] == "image/png"
    assert (shot["width"], shot["height"]) == (1280, 720)
    assert decode_base64_image(shot["image"]).shape[:2] == (720, 1280)
    target = reply["get_target"]
    assert target["target"] == {
        "type": "chessboard",
        "inner_corners": [9, 6],
        "square_size_m": 0.03,
    }
    np.testing.assert_allclose(target["camera"]["K"], cell.scene.camera_model.K)
    assert target["camera_name"] == CAMERA


def test_tracker_intrinsics_from_config_override_the_camera(cell):
    override = {
        "K": {"fx": 850.0, "fy": 851.0, "cx": 640.0, "cy": 360.0},
        "dist": {"k1": 0.0, "k2": 0.0, "k3": 0.0, "p1": 0.0, "p2": 0.0},
    }
    reply = asyncio.run(
        _tracker(cell, camera_intrinsics=override).do_command({"get_chessboard_observation": 0})
    )
    assert reply["get_chessboard_observation"]["K"][0][0] == 850.0
    assert reply["get_chessboard_observation"]["dist"] == [0.0] * 5


@pytest.mark.parametrize("mode", ["half_res", "none"])
def test_tracker_intrinsics_rescaled_or_from_the_legacy_command(mode):
    cell = make_cell(seed=5, n_views=1, properties=mode)
    cell.scene.robot.move_to_pose(cell.views[0])
    reply = asyncio.run(_tracker(cell).do_command({"get_chessboard_observation": True}))
    obs = reply["get_chessboard_observation"]
    np.testing.assert_allclose(obs["K"], cell.scene.camera_model.K)
    assert obs["dist"] == pytest.approx(cell.scene.camera_model.dist5.tolist())


def test_tracker_distortion_order_is_checked_against_the_view():
    rng = np.random.default_rng(0)
    from handeye.camera import CameraModel

    # Strong distortion with p1/p2 != k3, reported by a camera module in OpenCV order under the
    # brown_conrady name: the view reveals the real order.
    camera = CameraModel.from_focal(
        1280, 720, 900.0, 900.0, 639.5, 359.5, dist=[-0.25, 0.1, 0.004, -0.003, 0.03]
    )
    cell = make_cell(seed=5, n_views=1)
    scene = make_sim_scene(rng=rng, camera=camera, robot_noise=cell.scene.robot.noise)
    from handeye.sim import sample_views
    from helpers.viam_sim import SimArm, SimCameraResource, SimCell, SimMotion

    views = sample_views(scene, 1, rng=rng)
    scene.robot.move_to_pose(views[0])
    cam = SimCameraResource(CAMERA, scene)

    async def opencv_order(*, timeout: Any = None, **kwargs: Any) -> Any:
        props = await SimCameraResource.get_properties(cam)
        props.distortion_parameters.parameters[:] = [float(v) for v in camera.dist5[:5]]
        return props

    cam.get_properties = opencv_order  # type: ignore[method-assign]
    sim_cell = SimCell(
        scene=scene,
        arm=SimArm("arm", scene),
        camera=cam,
        motion=SimMotion("motion", scene),
        views=views,
    )
    obs = asyncio.run(_tracker(sim_cell).do_command({"get_chessboard_observation": True}))
    assert obs["get_chessboard_observation"]["dist"] == pytest.approx(camera.dist5.tolist())


def test_tracker_reports_the_reference_not_found_message():
    cell = make_cell(seed=5, n_views=1)
    cell.scene.robot.move_to_pose(
        cell.views[0] @ Pose.from_rotvec([0.0, 2.5, 0.0], [0.0, 0.0, 0.0])
    )
    with pytest.raises(TargetNotFoundError, match=r"Could not find chessboard pattern in image"):
        asyncio.run(_tracker(cell).get_poses([]))


def test_tracker_get_geometries_is_not_implemented(cell):
    with pytest.raises(NotImplementedError, match=r"get_geometries is not implemented"):
        asyncio.run(_tracker(cell).get_geometries())


def test_tracker_needs_its_camera_among_the_dependencies(cell):
    config = component_config(
        TRACKER, API, "handeye:calibration:chessboard", tracker_attributes(camera_name="other")
    )
    with pytest.raises(ConfigError, match=r"Could not find camera resource other"):
        ChessboardTracker.new(config, cell.dependencies())


def test_tracker_charuco_partial_view_keeps_board_ids():
    rng = np.random.default_rng(4)
    board = Charuco((8, 6), m_from_mm(30.0), m_from_mm(22.0), dictionary="DICT_4X4_50")
    scene = make_sim_scene(
        rng=rng, target=board, robot_noise=make_cell(n_views=1).scene.robot.noise
    )
    from helpers.viam_sim import SimArm, SimCameraResource, SimCell, SimMotion

    # Shift the camera sideways so that part of the board leaves the image.
    pose = scene.nominal_flange_pose @ Pose(np.eye(3), [0.3, 0.0, 0.0])
    scene.robot.move_to_pose(pose)
    cell = SimCell(
        scene=scene,
        arm=SimArm("arm", scene),
        camera=SimCameraResource(CAMERA, scene),
        motion=SimMotion("motion", scene),
        views=(pose,),
    )
    attrs = {
        "camera_name": CAMERA,
        "squares_x": 8,
        "squares_y": 6,
        "square_size_mm": 30,
        "marker_size_mm": 22,
    }
    tracker = CharucoTracker.new(
        component_config(TRACKER, API, "handeye:calibration:charuco", attrs), cell.dependencies()
    )
    reply = asyncio.run(
        tracker.do_command({"get_charuco_observation": True, "get_chessboard_observation": True})
    )
    assert reply["get_chessboard_observation"] == "unsupported key"
    obs = reply["get_charuco_observation"]
    ids = obs["ids"]
    assert 6 <= len(ids) < board.n_corners
    assert obs["squares_x"] == 8
    assert obs["marker_size_mm"] == 22.0
    assert obs["dictionary"] == "DICT_4X4_50"
    expected = board.object_points(np.array(ids)) * 1000.0
    np.testing.assert_allclose(obs["corners_3d"], expected, atol=1e-9)
    poses = asyncio.run(tracker.get_poses([]))
    assert set(poses) == {f"corner_{i}" for i in ids}
    truth = scene.camera.true_camera_T_target()
    k = ids[0]
    point = truth.apply(board.object_points(np.array([k])))[0]
    assert np.linalg.norm(pose_from_viam(poses[f"corner_{k}"].pose).translation - point) < 1.5e-3


def test_tracker_capture_image_passes_the_camera_encoding(cell):
    shot = asyncio.run(_tracker(cell).capture_reply())
    data = base64.b64decode(shot["image"])
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
