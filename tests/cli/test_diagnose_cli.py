"""`handeye diagnose` on Viam pose lists and data sets."""

from __future__ import annotations

import json

from handeye.cli.main import main


def viam_poses_about_z(angles_deg):
    return [{"x": 0, "y": 0, "z": 0, "o_x": 0, "o_y": 0, "o_z": 1, "theta": a} for a in angles_deg]


def test_diagnose_single_axis_set_is_flagged(tmp_path, capsys):
    path = tmp_path / "poses.json"
    path.write_text(json.dumps(viam_poses_about_z([0, 20, 40, 60, 80, 100])))
    assert main(["diagnose", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    # Contract reference: rotations about z only -> c_t = inf (None in JSON), direction z.
    assert report["n_poses"] == 6
    assert report["translation_condition_number"] is None
    assert abs(abs(report["clustered_axis_direction"][2]) - 1.0) < 1e-9
    assert abs(report["mean_rotation_angle_deg"] - 46.67) < 0.01
    assert "clustered" in report["feedback"]


def test_diagnose_accepts_poses_object_and_prints_table(tmp_path, capsys):
    poses = [
        {"x": 0, "y": 0, "z": 300, "o_x": 0, "o_y": 0, "o_z": 1, "theta": 0},
        {"x": 0, "y": 0, "z": 300, "o_x": 0.7, "o_y": 0, "o_z": 0.7, "theta": 30},
        {"x": 0, "y": 0, "z": 300, "o_x": 0, "o_y": 0.7, "o_z": 0.7, "theta": -40},
        {"x": 0, "y": 0, "z": 300, "o_x": -0.5, "o_y": -0.5, "o_z": 0.7, "theta": 90},
    ]
    path = tmp_path / "poses.json"
    path.write_text(json.dumps({"poses": poses}))
    assert main(["diagnose", str(path)]) == 0
    out = capsys.readouterr().out
    assert "translation_condition_number" in out
    assert "feedback:" in out


def test_diagnose_bad_pose_names_the_pose(tmp_path, capsys):
    path = tmp_path / "poses.json"
    path.write_text(json.dumps([{"x": 1, "q": 2}]))
    assert main(["diagnose", str(path)]) == 1
    err = capsys.readouterr().err
    assert "poses[0]" in err
    assert "unknown keys" in err


def test_diagnose_poses_in_metres_fail_with_the_code(tmp_path, capsys):
    from handeye.cli.main import main as cli_main

    poses = [
        {"x": 0.4 + 0.01 * k, "y": 0.1, "z": 0.3, "o_x": 0, "o_y": 0, "o_z": 1, "theta": 10 * k}
        for k in range(4)
    ]
    path = tmp_path / "poses.json"
    path.write_text(json.dumps(poses))
    assert cli_main(["diagnose", str(path)]) == 3
    err = capsys.readouterr().err
    assert "handeye: FAIL units_m_as_mm: " in err
    assert "look like metres where millimetres are expected" in err
