"""`handeye demo`: the simulated end-to-end run (files, truth, table) and `--synthetic`."""

from __future__ import annotations

import importlib.util
import json
import re
from collections.abc import Sequence
from pathlib import Path

import pytest

import handeye.cli.main as cli_main
from handeye.calibration import Solver
from handeye.choices import Method, Setup
from handeye.cli.demo import NOMINAL_ROW
from handeye.data import load_dataset
from handeye.geometry import Pose
from handeye.kinematics.corrections import determined_split
from handeye.sim.backend import SimBackend, SimSettings

BUNDLE_MAX_TRANS_MM = 0.15
"""The demo's kinematically calibrated bundle, against the determined mount (measured 0.046 mm;
the seven closed forms and the bundle with nominal kinematics are at 0.16-0.27 mm)."""

BUNDLE_MAX_ROT_DEG = 0.005
"""The same for rotation (measured 0.0015 deg; closed forms 0.011-0.015 deg)."""


def _main(argv: Sequence[str]) -> int:
    return cli_main.main(["-q", *argv])


def _table(stdout: str) -> dict[str, list[str]]:
    """Rows of the comparison table by method name (cells split on runs of 2+ spaces)."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("method "))
    rows: dict[str, list[str]] = {}
    for line in lines[start + 2 :]:
        if not line.strip() or line.startswith("("):
            break
        cells = [c for c in line.split("  ") if c.strip()]
        rows[cells[0].strip()] = [c.strip() for c in cells[1:]]
    return rows


@pytest.mark.slow
def test_demo_simulated_run_writes_a_data_set_truth_and_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "handeye-demo"
    assert _main(["demo", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out

    dataset = load_dataset(out)
    assert dataset.setup is Setup.EYE_IN_HAND
    assert len(dataset.frames) == 20
    assert len(list((out / "images").glob("*.png"))) == 20
    truth_doc = json.loads((out / "truth.json").read_text())
    assert set(truth_doc) == {"setup", "flange_T_camera", "determined"}
    truth = Pose.from_matrix(truth_doc["flange_T_camera"])
    scene = SimBackend(SimSettings(setup=Setup.EYE_IN_HAND, robot="ur5e", seed=0)).scene
    assert truth.is_close(scene.mount, rot_tol_rad=1e-12, trans_tol_m=1e-12)
    # The determined mount folds in the last link's DH error: E @ physical mount.
    _, after, _ = determined_split(scene.robot.model, scene.robot.true_model)
    determined = Pose.from_matrix(truth_doc["determined"]["flange_T_camera"])
    assert determined.is_close(after @ scene.mount, rot_tol_rad=1e-12, trans_tol_m=1e-12)
    assert set(truth_doc["determined"]) == {"flange_T_camera", "base_T_target"}
    result = json.loads((out / "result.json").read_text())
    assert result["format"] == "handeye.result/1"
    assert len(result["frames"]) == 20
    if importlib.util.find_spec("handeye.report") is not None:
        assert (out / "report.html").read_text().lstrip().lower().startswith("<!doctype html")

    rows = _table(stdout)
    solvers = [s.value for s in Solver if s is not Solver.REPROJECTION]  # alias of hybrid
    for name in [*(m.value for m in Method), *solvers]:
        assert name in rows, f"{name} missing from the table"
    for method in Method:
        rot_deg, trans_mm = (float(v) for v in rows[method.value][:2])
        assert rot_deg < 0.2
        assert trans_mm < 2.0
    rot_deg, trans_mm, std, kind = rows["bundle"][:4]
    assert float(rot_deg) <= BUNDLE_MAX_ROT_DEG
    assert float(trans_mm) <= BUNDLE_MAX_TRANS_MM
    assert "calibrated (" in kind
    # The reported 1-sigma covers the error of the kinematically calibrated bundle.
    std_deg, std_mm = (float(v) for v in std.split(" / "))
    assert float(trans_mm) <= 2.0 * std_mm
    assert float(rot_deg) <= 2.0 * std_deg
    # Without the joints the same bundle is several times further off.
    nominal_mm = float(rows[NOMINAL_ROW][1])
    assert nominal_mm > 3.0 * float(trans_mm)
    assert result["robot_calibration"]["kinematics"] in ("joint-offsets", "dh")
    # No good frame is rejected.
    assert all(f["bundle"]["used"] for f in result["frames"])
    assert "next, on your own robot:" in stdout
    assert f"handeye solve {out}" in stdout

    # The folder is a real data set: `handeye solve` re-solves it.
    assert _main(["solve", str(out), "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["frames"]) == 20


def test_demo_eye_to_hand_small_run_and_rerun_in_place(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    argv = ["demo", "--setup", "eye-to-hand", "--n-poses", "5", "--seed", "1", "--out", str(out)]
    assert _main(argv) == 0
    assert "base_T_camera" in json.loads((out / "truth.json").read_text())
    capsys.readouterr()
    # A second run replaces the previous demo's files instead of refusing the folder.
    assert _main([*argv[:-4], "--n-poses", "4", "--seed", "1", "--out", str(out)]) == 0
    assert len(load_dataset(out).frames) == 4
    assert len(list((out / "images").glob("*.png"))) == 4


def test_demo_refuses_a_folder_it_did_not_write(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    assert _main(["demo", "--n-poses", "4", "--out", str(tmp_path)]) == 1
    assert "expected a new or empty folder" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_demo_synthetic_prints_the_truth_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert _main(["demo", "--synthetic"]) == 0
    stdout = capsys.readouterr().out
    assert stdout.startswith("synthetic eye-in-hand scene: 15 robot poses")
    assert "true flange_T_camera: translation (" in stdout
    rows = _table(stdout)
    assert set(rows) == {m.value for m in Method} | {"bundle"}
    assert rows["bundle"][2] == "<- result"
    assert sum(1 for cells in rows.values() if cells[2:] == ["start"]) == 1
    for cells in rows.values():
        assert float(cells[0]) < 0.5
        assert float(cells[1]) < 5.0
    # The bundle refines: its translation error is below every closed form's (its start among
    # them, so one that returned its start fails) and, like its rotation error, within 3 of the
    # RSS 1-sigma its verdict reports (measured 0.140 mm against 0.11 mm, 0.0072 deg against
    # 0.023 deg; the closed forms 0.99-2.85 mm).
    closed = [float(cells[1]) for name, cells in rows.items() if name != "bundle"]
    assert float(rows["bundle"][1]) < min(closed)
    known = re.search(r"mount known to ([\d.]+) mm / ([\d.]+) deg \(1 sigma\)", stdout)
    assert known is not None, stdout
    assert float(rows["bundle"][1]) <= 3.0 * float(known[1])
    assert float(rows["bundle"][0]) <= 3.0 * float(known[2])
    assert "verdict of the bundle result: " in stdout
    assert not any(tmp_path.iterdir())  # the synthetic variant writes nothing
