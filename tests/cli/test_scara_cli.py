"""`handeye demo --robot scara|gantry`, `calibrate --sim --robot scara` and `solve --prior`.

Rendered images, the capture session and the default solve, end to end. The SCARA demo at seed
0 measured: determined translations 0.013 mm and rotation 0.006 deg from the truth; with the
prior on the target height, the full mount 0.015 mm (1-sigma 0.055 mm).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.geometry import Pose


def _main(argv: Sequence[str]) -> int:
    return cli_main.main(["-q", *argv])


def _truth(out: Path, name: str) -> Pose:
    return Pose.from_matrix(json.loads((out / "truth.json").read_text())["determined"][name])


def test_scara_demo_names_the_open_height_and_a_prior_fixes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "scara"
    assert _main(["demo", "--robot", "scara", "--n-poses", "12", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "scara arm" in stdout
    assert "motion class one-axis: the data do not determine" in stdout
    assert "flange_T_camera.translation_z" in stdout
    assert "--prior base_T_target.translation_z=VALUE+-STD" in stdout
    result = json.loads((out / "result.json").read_text())
    assert result["motion_class"] == "one-axis"
    assert [u["parameter"] for u in result["unobservable"]] == ["flange_T_camera.translation_z"]
    assert result["std"]["translation_mm"][2] is None
    truth = _truth(out, "flange_T_camera")
    mount = Pose.from_matrix(result["flange_T_camera"])
    assert np.all(np.abs(mount.translation[:2] - truth.translation[:2]) < 0.1e-3)
    assert np.degrees(mount.rotation_angle_to(truth)) < 0.05
    # The open height is not handed on as a number: export refuses it (exit 3) with the fix.
    assert _main(["export", str(out / "result.json"), "--format", "urdf"]) == 3
    refused = capsys.readouterr()
    assert refused.out == ""
    assert "flange_T_camera.translation_z was NOT DETERMINED" in refused.err
    assert "--prior base_T_target.translation_z=VALUE+-STD" in refused.err
    # The report shows it as not determined, not as a millimetre value.
    page = tmp_path / "report.html"
    assert _main(["report", str(out / "result.json"), "--out", str(page)]) == 0
    capsys.readouterr()
    text = page.read_text()
    assert 'id="mount-tz">not determined' in text
    assert 'id="mount-tx">not determined' not in text

    # The target's height, measured to 0.05 mm, fixes the mount's: solve the same folder.
    height = float(_truth(out, "base_T_target").translation[2])
    prior = f"base_T_target.translation_z={height + 2e-5:.6f}+-0.00005"
    assert _main(["solve", str(out), "--prior", prior, "--json"]) == 0
    solved = json.loads(capsys.readouterr().out)
    assert solved["unobservable"] == []
    assert solved["options"]["priors"][0]["parameter"] == "base_T_target.translation_z"
    full = Pose.from_matrix(solved["flange_T_camera"])
    assert np.linalg.norm(full.translation - truth.translation) < 0.1e-3
    assert 0.04 < solved["std"]["translation_mm"][2] < 0.15


def test_gantry_demo_and_scara_capture(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "gantry"
    assert _main(["demo", "--robot", "gantry", "--n-poses", "10", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "motion class translation-only" in stdout
    result = json.loads((out / "result.json").read_text())
    assert [u["parameter"] for u in result["unobservable"]] == [
        f"flange_T_camera.translation_{a}" for a in "xyz"
    ]
    truth = _truth(out, "flange_T_camera")
    assert np.degrees(Pose.from_matrix(result["flange_T_camera"]).rotation_angle_to(truth)) < 0.05
    sim = tmp_path / "sim"
    args = ["calibrate", "--sim", "--robot", "scara", "--setup", "eye-to-hand", "--out", str(sim)]
    assert _main(args) == 0
    assert "base_T_camera.translation_z" in capsys.readouterr().out
    dataset = json.loads((sim / "dataset.json").read_text())
    assert "robot" not in dataset  # no DH model: kinematic calibration does not apply


def test_scara_capture_with_a_goal_ends_without_it_and_says_why(tmp_path, capsys) -> None:
    # The SCARA leaves flange_T_camera.translation_z open: its 1-sigma is not finite, so a
    # translation goal cannot be met; the session must still run to its cap and keep every
    # frame (session.json holds the open axis as null).
    import json

    from handeye.cli.main import main
    from handeye.session import load_session

    out = tmp_path / "scara-goal"
    argv = ["-q", "calibrate", "--sim", "--robot", "scara", "--until-sigma-mm", "1"]
    main([*argv, "--n-poses", "6", "--out", str(out)])
    state = load_session(out)
    assert state.status.value == "complete"
    assert state.n_kept == 6
    assert state.goal_check is not None
    assert not state.goal_check.reached
    assert "leave a mount parameter open" in state.goal_check.summary
    assert None in state.goal_check.values["translation_sigma_m"]
    goal = json.loads((out / "result.json").read_text())["goal"]
    assert goal["reached"] is False
    assert any("flange_T_camera.translation_z" in line for line in goal["advice"])
