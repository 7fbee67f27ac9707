"""`handeye export`: URDF, Viam frame and JSON, parsed back."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from handeye.cli.main import main
from handeye.geometry import Pose, matrix_from_orientation_vector, matrix_from_rpy
from handeye.io.exporters.urdf import optical_to_body
from handeye.io.results import RESULT_FORMAT, pose_to_list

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


OPEN_Z = {
    "parameter": "flange_T_camera.translation_z",
    "why": "every rotation is about one axis",
    "fix": "--prior base_T_target.translation_z=VALUE+-STD",
    "moves_with": ["base_T_target.translation_z"],
    "held_at": 0.0,
}


@pytest.mark.parametrize(
    ("fmt", "mark"),
    [
        ("urdf", "<!-- flange_T_camera.translation_z was NOT DETERMINED"),
        ("ros-static-tf", "# flange_T_camera.translation_z was NOT DETERMINED"),
        ("easy-handeye-yaml", "# flange_T_camera.translation_z was NOT DETERMINED"),
        ("json", '"undetermined": [\n    "flange_T_camera.translation_z"'),
        ("viam-frame", None),
    ],
)
def test_export_refuses_an_undetermined_mount_unless_allowed_and_marks_it(
    tmp_path, capsys, fmt, mark
):
    path = write_result(tmp_path)
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({**doc, "unobservable": [OPEN_Z]}))
    assert main(["export", str(path), "--format", fmt]) == 3
    refused = capsys.readouterr()
    assert refused.out == ""
    assert "flange_T_camera.translation_z was NOT DETERMINED" in refused.err
    assert "fix: --prior base_T_target.translation_z=VALUE+-STD" in refused.err
    assert main(["export", str(path), "--format", fmt, "--allow-undetermined"]) == 0
    allowed = capsys.readouterr()
    if mark is None:  # a Viam frame has no comment: the warning goes to stderr
        assert "warning: flange_T_camera.translation_z was NOT DETERMINED" in allowed.err
    else:
        assert mark in allowed.out
    # A target-pose parameter left open does not block the mount's export.
    target_z = {**OPEN_Z, "parameter": "base_T_target.translation_z"}
    path.write_text(json.dumps({**doc, "unobservable": [target_z]}))
    assert main(["export", str(path), "--format", fmt]) == 0
    assert "NOT DETERMINED" not in capsys.readouterr().out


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


# ---- ROS formats ------------------------------------------------------------------------------


def _pose_from_flags(tokens: list[str]) -> tuple[Pose, dict[str, str]]:
    flags = {tokens[i].lstrip("-"): tokens[i + 1] for i in range(0, len(tokens), 2)}
    quat = [float(flags[k]) for k in ("qx", "qy", "qz", "qw")]
    return Pose.from_quat_xyzw(quat, [float(flags[k]) for k in "xyz"]), flags


def test_export_ros_static_tf_command_and_arguments_parse_back(tmp_path, capsys):
    import shlex

    assert main(["export", str(write_result(tmp_path)), "--format", "ros-static-tf"]) == 0
    lines = capsys.readouterr().out.splitlines()
    command = next(line for line in lines if line.startswith("ros2 run "))
    tokens = shlex.split(command)
    assert tokens[:4] == ["ros2", "run", "tf2_ros", "static_transform_publisher"]
    pose, flags = _pose_from_flags(tokens[4:])
    assert pose.is_close(MOUNT, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert (flags["frame-id"], flags["child-frame-id"]) == ("tool0", "camera_optical_frame")
    positional = lines[lines.index(next(x for x in lines if "(x y z qx qy qz qw" in x)) + 1]
    values = positional.lstrip("# ").split()
    assert values[7:] == ["tool0", "camera_optical_frame"]
    x, y, z, qx, qy, qz, qw = (float(v) for v in values[:7])
    assert Pose.from_quat_xyzw([qx, qy, qz, qw], [x, y, z]).is_close(
        MOUNT, rot_tol_rad=1e-8, trans_tol_m=1e-8
    )


def test_export_ros2_launch_file_runs_with_stub_launch_modules(tmp_path, capsys, monkeypatch):
    import sys
    import types

    launch_file = tmp_path / "camera_tf.launch.py"
    path = write_result(tmp_path, "eye-to-hand")
    code = main(
        [
            "export",
            str(path),
            "--format",
            "ros-static-tf",
            "--optical-to-body",
            "--launch-file",
            str(launch_file),
        ]
    )
    assert code == 0
    assert "wrote the ROS 2 launch file" in capsys.readouterr().err
    nodes: list[dict] = []
    launch = types.ModuleType("launch")
    launch.LaunchDescription = lambda actions: list(actions)
    actions = types.ModuleType("launch_ros.actions")
    actions.Node = lambda **kwargs: nodes.append(kwargs) or kwargs
    monkeypatch.setitem(sys.modules, "launch", launch)
    monkeypatch.setitem(sys.modules, "launch_ros", types.ModuleType("launch_ros"))
    monkeypatch.setitem(sys.modules, "launch_ros.actions", actions)
    namespace: dict = {}
    exec(compile(launch_file.read_text(), str(launch_file), "exec"), namespace)
    description = namespace["generate_launch_description"]()
    assert len(description) == 1
    node = nodes[0]
    assert (node["package"], node["executable"]) == ("tf2_ros", "static_transform_publisher")
    pose, flags = _pose_from_flags(node["arguments"])
    assert pose.is_close(optical_to_body(MOUNT), rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert (flags["frame-id"], flags["child-frame-id"]) == ("base_link", "camera_link")


@pytest.mark.parametrize(
    ("flags", "fmt", "named"),
    [
        (
            ["--launch-file", "x.launch.py"],
            "urdf",
            "--launch-file applies to --format ros-static-tf",
        ),
        (
            ["--namespace", "ns"],
            "ros-static-tf",
            "--namespace applies to --format easy-handeye-yaml",
        ),
        (["--parent", "my-arm"], "urdf", "--parent applies to --format viam-frame"),
        (["--dataset", "d/"], "json", "--dataset applies to --format moveit-samples"),
    ],
)
def test_export_refuses_a_flag_its_format_does_not_read(tmp_path, capsys, flags, fmt, named):
    path = write_result(tmp_path, "eye-in-hand")
    code = main(["export", str(path), "--format", fmt, *flags])
    captured = capsys.readouterr()
    assert code != 0
    assert named in captured.err
    assert captured.out == ""
    assert not (tmp_path / "x.launch.py").exists()


@pytest.mark.parametrize("setup", ["eye-in-hand", "eye-to-hand"])
def test_export_easy_handeye_yaml_parses_back(tmp_path, capsys, setup):
    import yaml

    path = write_result(tmp_path, setup)
    code = main(
        ["export", str(path), "--format", "easy-handeye-yaml", "--tracking-marker-frame", "tag_20"]
    )
    assert code == 0
    doc = yaml.safe_load(capsys.readouterr().out)
    params = doc["parameters"]
    assert params["eye_on_hand"] is (setup == "eye-in-hand")
    assert (params["robot_base_frame"], params["robot_effector_frame"]) == ("base_link", "tool0")
    assert params["tracking_base_frame"] == "camera_optical_frame"
    assert params["tracking_marker_frame"] == "tag_20"
    assert params["namespace"].startswith("/easy_handeye_eye_on_")
    t = doc["transformation"]
    pose = Pose.from_quat_xyzw([t["qx"], t["qy"], t["qz"], t["qw"]], [t["x"], t["y"], t["z"]])
    assert pose.is_close(MOUNT, rot_tol_rad=1e-12, trans_tol_m=1e-12)


def _pose_only_set(tmp_path, rng_seed: int = 3):
    rng = np.random.default_rng(rng_seed)
    poses = [Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(8)]
    npz = tmp_path / "calib_samples.npz"
    np.savez(
        npz,
        arm_rotations=np.array([p.rotation for p in poses[:4]]),
        arm_translations=np.array([p.translation for p in poses[:4]]),
        tag_rotations=np.array([p.rotation for p in poses[4:]]),
        tag_translations=np.array([p.translation for p in poses[4:]]),
    )
    assert main(["import", "npz", str(npz), str(tmp_path / "set")]) == 0
    return tmp_path / "set", poses[:4], poses[4:]


def test_export_moveit_samples_parse_back_from_a_set_and_a_result(tmp_path, capsys):
    import yaml

    folder, robot, tracked = _pose_only_set(tmp_path)
    capsys.readouterr()
    assert main(["export", str(folder), "--format", "moveit-samples"]) == 0
    samples = yaml.safe_load(capsys.readouterr().out)
    assert len(samples) == 4
    for sample, g, c in zip(samples, robot, tracked, strict=True):
        assert sorted(sample) == ["effector_wrt_world", "object_wrt_sensor"]
        row_major = [g.as_matrix().reshape(-1), c.as_matrix().reshape(-1)]
        np.testing.assert_allclose(sample["effector_wrt_world"], row_major[0], atol=1e-12)
        np.testing.assert_allclose(sample["object_wrt_sensor"], row_major[1], atol=1e-12)
    result = tmp_path / "result.json"
    result.write_text(
        json.dumps(
            {
                "format": RESULT_FORMAT,
                "setup": "eye-in-hand",
                "flange_T_camera": pose_to_list(MOUNT),
                "dataset": str(folder),
            }
        )
    )
    assert main(["export", str(result), "--format", "moveit-samples"]) == 0
    assert yaml.safe_load(capsys.readouterr().out) == samples
    (tmp_path / "bare").mkdir()
    bare = write_result(tmp_path / "bare")
    assert main(["export", str(bare), "--format", "moveit-samples"]) == 1
    assert "no 'dataset' path recorded; pass --dataset DIR" in capsys.readouterr().err
