"""`handeye export`: URDF, Viam frame and JSON, parsed back."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from handeye.cli.main import main
from handeye.geometry import Pose, matrix_from_orientation_vector, matrix_from_rpy
from handeye.io.export import RESULT_FORMAT, optical_to_body, pose_to_list

MOUNT = Pose.from_rotvec([0.1, -0.2, 0.3], [0.032, -0.011, 0.048])


def write_result(tmp_path, setup: str = "eye-in-hand"):
    key = "flange_T_camera" if setup == "eye-in-hand" else "base_T_camera"
    path = tmp_path / "result.json"
    path.write_text(json.dumps({"format": RESULT_FORMAT, "setup": setup, key: pose_to_list(MOUNT)}))
    return path


def parse_origin(text: str) -> Pose:
    match = re.search(r'<origin xyz="([^"]+)" rpy="([^"]+)" />', text)
    assert match is not None
    xyz = [float(v) for v in match.group(1).split()]
    rpy = [float(v) for v in match.group(2).split()]
    return Pose(matrix_from_rpy(rpy), xyz)


def test_export_urdf_round_trips_the_mount(tmp_path, capsys):
    assert main(["export", str(write_result(tmp_path)), "--format", "urdf"]) == 0
    out = capsys.readouterr().out
    assert parse_origin(out).is_close(MOUNT, rot_tol_rad=2e-6, trans_tol_m=2e-6)
    assert '<parent link="tool0"/>' in out
    assert '<child link="camera_optical_frame"/>' in out


def test_export_optical_to_body_matches_hand_computed_case(tmp_path, capsys):
    # A camera whose optical axis (z) points along the flange x axis, image x along -y:
    # its body frame (x forward, y left, z up) is then aligned with the flange.
    flange_R_optical = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    optical = Pose(flange_R_optical, [0.1, 0.0, 0.05])
    body = optical_to_body(optical)
    assert body.is_close(Pose(np.eye(3), [0.1, 0.0, 0.05]), rot_tol_rad=1e-12, trans_tol_m=1e-12)
    path = tmp_path / "r.json"
    path.write_text(
        json.dumps(
            {
                "format": RESULT_FORMAT,
                "setup": "eye-in-hand",
                "flange_T_camera": pose_to_list(optical),
            }
        )
    )
    assert main(["export", str(path), "--format", "urdf", "--optical-to-body"]) == 0
    out = capsys.readouterr().out
    assert parse_origin(out).is_close(body, rot_tol_rad=2e-6, trans_tol_m=2e-6)
    assert '<child link="camera_link"/>' in out


def test_export_viam_frame_parses_back(tmp_path, capsys):
    assert main(["export", str(write_result(tmp_path)), "--format", "viam-frame"]) == 0
    frame = json.loads(capsys.readouterr().out)
    assert frame["parent"] == "arm"
    assert frame["orientation"]["type"] == "ov_degrees"
    value = frame["orientation"]["value"]
    rotation = matrix_from_orientation_vector(
        [value["x"], value["y"], value["z"]], math.radians(value["th"])
    )
    pose = Pose(rotation, [frame["translation"][k] / 1000.0 for k in "xyz"])
    assert pose.is_close(MOUNT, rot_tol_rad=1e-9, trans_tol_m=1e-12)


def test_export_eye_to_hand_defaults_and_json(tmp_path, capsys):
    path = write_result(tmp_path, "eye-to-hand")
    assert main(["export", str(path), "--format", "viam-frame"]) == 0
    assert json.loads(capsys.readouterr().out)["parent"] == "world"
    assert main(["export", str(path), "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    got = Pose.from_quat_wxyz(
        doc["base_T_camera"]["quat_wxyz"], doc["base_T_camera"]["translation_m"]
    )
    assert got.is_close(MOUNT, rot_tol_rad=1e-12, trans_tol_m=1e-12)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{", "invalid JSON"),
        ('{"format": "other"}', "format"),
        ('{"format": "handeye.result/1", "setup": "eye-in-hand"}', "flange_T_camera"),
    ],
)
def test_export_bad_result_is_one_line_error(tmp_path, capsys, content, match):
    path = tmp_path / "bad.json"
    path.write_text(content)
    assert main(["export", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("handeye: error:")
    assert match in err
