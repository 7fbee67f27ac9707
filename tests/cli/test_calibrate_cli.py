"""`handeye calibrate --sim` and `--resume`, in-process through `handeye.cli.main.main`."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.cli.calibrate import PlanKind, SimBackend, SimSettings
from handeye.dataset import load_dataset
from handeye.geometry import Pose
from handeye.session import load_session
from handeye.setup import Setup
from handeye.sim.adapters import SimCameraAdapter


@pytest.fixture(autouse=True)
def _registered(monkeypatch: pytest.MonkeyPatch) -> None:
    # Until the lead lists `calibrate` in main.COMMANDS.
    if "calibrate" not in cli_main.COMMANDS:
        monkeypatch.setattr(cli_main, "COMMANDS", (*cli_main.COMMANDS, "calibrate"))


def _main(argv: Sequence[str]) -> int:
    return cli_main.main(["-q", *argv])


def _plan_indices(folder: Path) -> list[int]:
    return [f.meta["plan_index"] for f in load_dataset(folder).frames]


def _truth(seed: int, setup: Setup = Setup.EYE_IN_HAND) -> Pose:
    return SimBackend(SimSettings(setup=setup, robot="ur5e", seed=seed)).scene.mount


def test_calibrate_sim_captures_solves_and_writes_the_result(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert _main(["calibrate", "--sim", "--n-poses", "6", "--seed", "1", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "session: 6/6 frames kept" in stdout
    assert "flange_T_camera per method" in stdout
    assert "verdict:" in stdout
    assert len(load_dataset(out).frames) == 6
    document = json.loads((out / "result.json").read_text())
    assert document["format"] == "handeye.result/1"
    assert document["dataset"] == str(out.resolve())
    mount = Pose.from_matrix(document["flange_T_camera"])
    truth = _truth(1)
    assert mount.translation_distance_to(truth) < 2e-3
    assert mount.rotation_angle_to(truth) < np.deg2rad(0.2)
    meta = load_session(out).meta
    assert meta["backend"] == "sim"
    assert meta["sim"]["seed"] == 1


def test_calibrate_resume_continues_an_interrupted_session(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    real_capture = SimCameraAdapter.capture
    calls = {"n": 0}

    def interrupted(self: SimCameraAdapter) -> np.ndarray:
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real_capture(self)

    monkeypatch.setattr(SimCameraAdapter, "capture", interrupted)
    argv = ["calibrate", "--sim", "--n-poses", "5", "--seed", "2", "--out", str(out)]
    assert _main(argv) == 130
    assert "interrupted" in capsys.readouterr().err
    kept_before = _plan_indices(out)
    assert len(kept_before) == 3
    assert not (out / "result.json").exists()

    monkeypatch.setattr(SimCameraAdapter, "capture", real_capture)
    assert _main(["calibrate", "--resume", str(out), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    indices = _plan_indices(out)
    assert indices[:3] == kept_before
    assert len(indices) == 5
    assert len(set(indices)) == 5
    assert sum(f["used"] for f in document["frames"]) == 5
    assert (out / "result.json").is_file()
    # The re-created simulator is the same cell: the result matches its truth.
    mount = Pose.from_matrix(document["flange_T_camera"])
    assert mount.translation_distance_to(_truth(2)) < 2e-3


def test_calibrate_resume_extends_a_finished_session(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert _main(["calibrate", "--sim", "--n-poses", "4", "--seed", "3", "--out", str(out)]) == 0
    first = _plan_indices(out)
    assert _main(["calibrate", "--resume", str(out), "--n-poses", "6"]) == 0
    assert "session: 6/6 frames kept" in capsys.readouterr().out
    indices = _plan_indices(out)
    assert indices[:4] == first
    assert len(set(indices)) == 6


def test_calibrate_sim_eye_to_hand_with_the_best_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "e2h"
    argv = ["calibrate", "--sim", "--setup", "eye-to-hand", "--plan", "best", "--n-poses", "8"]
    assert _main([*argv, "--seed", "4", "--out", str(out)]) == 0
    assert "base_T_camera per method" in capsys.readouterr().out
    assert load_session(out).meta["sim"]["plan"] == PlanKind.BEST.value
    document = json.loads((out / "result.json").read_text())
    truth = _truth(4, Setup.EYE_TO_HAND)
    assert Pose.from_matrix(document["base_T_camera"]).translation_distance_to(truth) < 3e-3


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["calibrate", "--sim"], "--out: expected the session folder"),
        (["calibrate", "--resume", "{tmp}/none"], "no session.json"),
        (["calibrate", "--resume", "{tmp}", "--out", "{tmp}/x"], "--out: the resumed session"),
    ],
)
def test_calibrate_reports_user_errors_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert _main([a.format(tmp=tmp_path) for a in argv]) == 1
    err = capsys.readouterr().err
    assert err.startswith("handeye: error: ")
    assert message in err


def test_calibrate_needs_a_source(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _main(["calibrate", "--out", "x"])
    assert exit_info.value.code == 2
    assert "one of the arguments --sim --resume is required" in capsys.readouterr().err


def test_calibrate_refuses_an_existing_session_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert _main(["calibrate", "--sim", "--n-poses", "3", "--out", str(out)]) == 0
    assert _main(["calibrate", "--sim", "--n-poses", "3", "--out", str(out)]) == 1
    assert "already holds session.json" in capsys.readouterr().err
