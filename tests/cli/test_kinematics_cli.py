"""The arm's kinematic calibration at the command line: solve, the result JSON, the export."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.data import load_dataset
from handeye.geometry import Pose, matrix_from_rpy
from handeye.io.exporters.kinematics import UR_JOINT_NAMES
from handeye.kinematics import RobotDescription
from handeye.kinematics.corrections import KinematicSet, RobotCalibration


def _main(argv: Sequence[str]) -> int:
    return cli_main.main(["-q", *argv])


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("kin") / "demo"
    assert _main(["demo", "--n-poses", "14", "--seed", "2", "--out", str(out)]) == 0
    return out


def test_solve_reports_the_kinematic_corrections_and_export_writes_joint_origins(
    demo_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    result_path = tmp_path / "result.json"
    assert _main(["solve", str(demo_folder), "--out", str(result_path)]) == 0
    text = capsys.readouterr().out
    assert "kinematics (ur5e): " in text
    doc = json.loads(result_path.read_text())
    block = doc["robot_calibration"]
    assert block["model"] == "ur5e"
    assert block["kinematics"] in ("joint-offsets", "dh")
    assert len(block["joint_offsets_rad"]) == len(block["std_rad"]) == 6
    assert block["std_rad"][0] is None  # the first joint's zero is the target's gauge
    assert {c["kinematics"] for c in block["candidates"]} >= {"none", "joint-offsets"}
    assert doc["options"]["kinematics"] == "auto"

    assert _main(["export", str(result_path), "--format", "urdf-calibration"]) == 0
    yaml_text = capsys.readouterr().out
    origins: dict[str, dict[str, float]] = {}
    current = ""
    for line in yaml_text.splitlines():
        if line.startswith("  ") and not line.startswith("    ") and line.strip().endswith(":"):
            current = line.strip()[:-1]
            origins[current] = {}
        elif line.startswith("    ") and current:
            key, value = line.strip().split(": ")
            origins[current][key] = float(value)
    assert tuple(origins) == UR_JOINT_NAMES
    # The joint origins compose to the corrected arm of the result.
    nominal = RobotDescription(model="ur5e").arm()
    names = [p["name"] for p in block["parameters"]]
    every = [
        f"joint{j + 1}.{k}"
        for k in ("theta_offset_rad", "d_m", "a_m", "alpha_rad")
        for j in range(6)
    ]
    corrected = RobotCalibration(
        model=nominal,
        kind=KinematicSet(block["kinematics"]),
        parameters=tuple(every.index(n) for n in names),
        values=np.array([p["value"] for p in block["parameters"]]),
        covariance=np.eye(len(names)),
    ).corrected_model()
    q = np.array(load_dataset(demo_folder).frames[0].joints_rad)
    pose = Pose.identity()
    for name, angle in zip(UR_JOINT_NAMES, q, strict=True):
        o = origins[name]
        origin = Pose(matrix_from_rpy([o["roll"], o["pitch"], o["yaw"]]), [o["x"], o["y"], o["z"]])
        pose = pose @ origin @ Pose.from_rotvec([0.0, 0.0, angle], [0.0, 0.0, 0.0])
    assert pose.is_close(corrected.flange_pose(q), rot_tol_rad=1e-9, trans_tol_m=1e-9)


def test_kinematics_none_keeps_the_nominal_arm_and_export_explains_a_missing_calibration(
    demo_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result_path = tmp_path / "nominal.json"
    assert (
        _main(["solve", str(demo_folder), "--kinematics", "none", "--out", str(result_path)]) == 0
    )
    doc = json.loads(result_path.read_text())
    assert "robot_calibration" not in doc
    capsys.readouterr()
    assert _main(["export", str(result_path), "--format", "urdf-calibration"]) == 1
    assert "no robot_calibration" in capsys.readouterr().err
