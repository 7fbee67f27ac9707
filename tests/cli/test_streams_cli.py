"""`handeye import streams` and `solve` on it: the time_offset JSON key and the printed line."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.data.streams import write_pose_stream
from helpers.streams_sim import make_streams, write_streams

SHIFT_S = 0.05


@pytest.fixture(autouse=True)
def _register_import(monkeypatch: pytest.MonkeyPatch) -> None:
    if "import_" not in cli_main.COMMANDS:
        monkeypatch.setattr(cli_main, "COMMANDS", (*cli_main.COMMANDS, "import_"))


def _import_and_solve(
    robot: Path, camera: Path, out: Path, capsys: pytest.CaptureFixture[str]
) -> dict[str, Any]:
    code = cli_main.main(
        [
            "import", "streams", str(robot), str(camera), str(out),
            "--camera-stream", "camera_T_target", "--estimate-time-offset",
        ]
    )  # fmt: skip
    assert code == 0
    capsys.readouterr()
    assert cli_main.main(["solve", str(out), "--json"]) == 0
    doc: dict[str, Any] = json.loads(capsys.readouterr().out)
    return doc


@pytest.mark.slow
def test_streams_cli_time_offset_key_and_line(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = make_streams(rng=rng, offset_s=0.02, duration_s=10.0)
    robot, camera = write_streams(sim, tmp_path / "src")
    later = tmp_path / "src" / "camera_later.csv"
    shifted = dataclasses.replace(sim.camera, times_s=sim.camera.times_s + SHIFT_S)
    write_pose_stream(shifted, later)
    first = _import_and_solve(robot, camera, tmp_path / "a", capsys)
    second = _import_and_solve(robot, later, tmp_path / "b", capsys)
    assert set(first["time_offset"]) == {"seconds", "std_seconds"}
    assert abs(first["time_offset"]["seconds"] - 0.02) < 1e-3
    # Camera stamps 50 ms later: camera clock minus robot clock grows by 50 ms.
    assert abs(second["time_offset"]["seconds"] - first["time_offset"]["seconds"] - SHIFT_S) < 1e-3
    assert 0 < first["time_offset"]["std_seconds"] < 1e-3
    cli_main.main(["solve", str(tmp_path / "a")])
    text = capsys.readouterr().out
    seconds, std = first["time_offset"]["seconds"], first["time_offset"]["std_seconds"]
    assert (
        f"time offset (camera clock minus robot clock): {1e3 * seconds:+.2f} ± {1e3 * std:.2f} ms"
        in text
    )


def test_streams_cli_import_summary_and_bad_csv(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    robot, camera = write_streams(make_streams(rng=rng, offset_s=0.0), tmp_path / "src")
    code = cli_main.main(["import", "streams", str(robot), str(camera), str(tmp_path / "a")])
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("Imported 194 frames (194 pose-only) from streams source")
    assert "Camera rows: kept 194 of 194: 0 outside the robot stream's time span" in out
    assert "no time offset estimated" in out
    bad = tmp_path / "bad.csv"
    bad.write_text("0.0, 0, 0, 0, 0, 0, 0, 1\n1.0, 0, 0, x, 0, 0, 0, 1\n")
    code = cli_main.main(["import", "streams", str(robot), str(bad), str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 1
    assert "bad.csv: row 2, column z: expected a finite number, got 'x'" in err


def test_streams_cli_exposure_needs_the_offset_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("rosbags")
    code = cli_main.main(
        [
            "import", "rosbag", str(tmp_path), str(tmp_path / "out"), "--base-frame", "b",
            "--flange-frame", "f", "--image-topic", "/i", "--exposure-ms", "8",
        ]
    )  # fmt: skip
    assert code == 1
    assert "exposure_s: only applies with estimate_time_offset" in capsys.readouterr().err
