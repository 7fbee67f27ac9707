"""`handeye calibrate --sim` and `--resume`, in-process through `handeye.cli.main.main`."""

from __future__ import annotations

import asyncio
import contextlib
import json
import shutil
import sys
import tempfile
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.geometry import Pose
from handeye.session import load_session
from handeye.sim.adapters import SimCameraAdapter
from handeye.sim.backend import PlanKind, SimBackend, SimSettings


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
    dataset = load_dataset(out)
    assert len(dataset.frames) == 6
    # What the robot reports: the flange pose and the encoder readings, and the arm's model.
    assert dataset.robot is not None
    assert dataset.robot.model == "ur5e"
    assert all(f.joints_rad is not None and len(f.joints_rad) == 6 for f in dataset.frames)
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
    # The session records its truth, as `handeye demo` does, so anyone can score it.
    truth_doc = json.loads((out / "truth.json").read_text())
    assert truth_doc["setup"] == "eye-in-hand"
    assert Pose.from_matrix(truth_doc["flange_T_camera"]).translation_distance_to(truth) < 1e-12
    determined = Pose.from_matrix(truth_doc["determined"]["flange_T_camera"])
    assert 0.0 < determined.translation_distance_to(truth) < 2e-3  # the DH error folded in
    assert "base_T_target" in truth_doc["determined"]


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
    err = capsys.readouterr().err
    assert f"interrupted; the frames taken so far are kept in {out}" in err
    assert f"`handeye calibrate --resume {out}`" in err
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


WORK_GOAL = ["calibrate", "--sim", "--out", "{tmp}/g", "--until-error-mm", "0.2"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["calibrate", "--sim"], "--out: expected the session folder"),
        (["calibrate", "--resume", "{tmp}/none"], "no session.json"),
        (["calibrate", "--resume", "{tmp}", "--out", "{tmp}/x"], "--out: the resumed session"),
        (
            ["calibrate", "--sim", "--out", "{tmp}/g", "--until-sigma-mm", "-1"],
            "--until-sigma-mm: expected a number > 0, got -1.0",
        ),
        (
            [
                "calibrate",
                "--sim",
                "--out",
                "{tmp}/g",
                "--until-sigma-deg",
                "0.01",
                "--solver",
                "opencv",
            ],
            "--until-sigma: expected a solver that reports a 1-sigma",
        ),
        (
            ["calibrate", "--sim", "--out", "{tmp}/g", "--plan", "adaptive"],
            "--plan adaptive: expected a goal to plan towards",
        ),
        (
            ["calibrate", "--sim", "--out", "{tmp}/g", "--until-error-mm", "0.2"],
            "--until-error-mm and --work-point-mm: expected both",
        ),
        (
            [*WORK_GOAL, "--work-point-mm", "0,400"],
            "--work-point-mm: expected X,Y,Z in millimetres (e.g. 0,0,400), got '0,400'",
        ),
        (
            [*WORK_GOAL, "--work-point-mm", "0,0,400", "--until-sigma-mm", "0.1"],
            "--until-error-mm: expected one kind of goal",
        ),
    ],
)
def test_calibrate_reports_user_errors_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert _main([a.format(tmp=tmp_path) for a in argv]) == 1
    err = capsys.readouterr().err
    assert err.startswith("handeye: error: ")
    assert message in err
    assert not (tmp_path / "g").exists()  # refused before anything was written


def test_calibrate_adaptive_plan_stops_on_the_work_point_error_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "wp"
    goal = ["--until-error-mm", "0.3", "--work-point-mm", "0,0,400"]
    real_capture = SimCameraAdapter.capture
    calls = {"n": 0}

    def interrupted(self: SimCameraAdapter) -> np.ndarray:
        calls["n"] += 1
        if calls["n"] == 8:  # after the first solves: the plan has adapted
            raise KeyboardInterrupt
        return real_capture(self)

    monkeypatch.setattr(SimCameraAdapter, "capture", interrupted)
    argv = ["calibrate", "--sim", "--plan", "adaptive", "--seed", "3", "--out", str(out), *goal]
    assert _main(argv) == 130
    assert len(load_dataset(out).frames) == 7
    assert (out / "truth.json").is_file()
    monkeypatch.setattr(SimCameraAdapter, "capture", real_capture)
    capsys.readouterr()
    assert _main(["calibrate", "--resume", str(out), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    state = load_session(out)
    assert state.meta["sim"]["plan"] == PlanKind.ADAPTIVE.value
    assert state.status.value == "goal-reached"
    assert document["goal"]["rule"] == "work_point"
    assert document["goal"]["point_m"] == pytest.approx([0.0, 0.0, 0.4])
    assert document["goal"]["reached"] is True
    # The point's RMS error from the reported covariance, computed here: at most the goal.
    cov = np.array(document["covariance"])
    assert document["covariance_order"][:4] == ["rx_rad", "ry_rad", "rz_rad", "tx_m"]
    p = Pose.from_matrix(document["flange_T_camera"]).rotation @ np.array([0.0, 0.0, 0.4])
    jac = np.hstack([-np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]]), np.eye(3)])
    assert float(np.sqrt(np.trace(jac @ cov[:6, :6] @ jac.T))) <= 3e-4
    indices = _plan_indices(out)
    assert len(set(indices)) == len(indices)  # the resumed plan did not repeat a pose
    # It is not the guess's fixed order: it left it once the solves came in.
    best = SimBackend(
        SimSettings(setup=Setup.EYE_IN_HAND, robot="ur5e", seed=3, plan=PlanKind.BEST)
    )
    order = list(best.plan(max_attempts=90))
    taken = [a.entry for a in state.attempts]
    assert any(
        not t.is_close(o, rot_tol_rad=1e-9, trans_tol_m=1e-9)
        for t, o in zip(taken, order, strict=False)
    )


def test_calibrate_checks_the_out_folder_before_anything_moves(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert _main(["calibrate", "--sim", "--out", str(blocker)]) == 1
    err = capsys.readouterr().err
    assert (
        err
        == f"handeye: error: --out {blocker}: cannot write there (it is a file, expected a folder)\n"
    )
    # --viam: refused before connecting (no machine address is set here).
    for name in ("VIAM_MACHINE_ADDRESS", "VIAM_MACHINE_API_KEY_ID", "VIAM_MACHINE_API_KEY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.chdir(tmp_path)
    config = tmp_path / "cell.json"
    config.write_text(json.dumps({"arm_name": "arm"}))
    assert _main(["calibrate", "--viam", str(config), "--out", str(blocker)]) == 1
    assert "--out" in capsys.readouterr().err


def test_calibrate_needs_a_source(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _main(["calibrate", "--out", "x"])
    assert exit_info.value.code == 2
    assert "one of the arguments --sim --viam --resume is required" in capsys.readouterr().err


def test_calibrate_refuses_an_existing_session_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert _main(["calibrate", "--sim", "--n-poses", "3", "--out", str(out)]) == 0
    assert _main(["calibrate", "--sim", "--n-poses", "3", "--out", str(out)]) == 1
    assert "already holds session.json" in capsys.readouterr().err


# ---- --viam: a Viam machine (the simulated parent of tests/viam, served on a unix socket) ----

VIAM_HELPERS = Path(__file__).resolve().parents[1] / "viam"
KEY_ID = "0b8e1f1e-3c1d-4a5e-9f00-2f6b1b9c1a11"
SECRET = "not-a-real-key-3f9a"


def _chessboard_tracker(cell: Any) -> Any:
    from handeye.viam.module.service import ChessboardTracker
    from helpers.viam_sim import TRACKER, component_config, tracker_attributes

    return ChessboardTracker.new(
        component_config(
            TRACKER,
            "rdk:component:pose_tracker",
            "handeye:calibration:chessboard",
            tracker_attributes(),
        ),
        cell.dependencies(),
    )


@contextlib.contextmanager
def _served_cell(
    tmp_path: Path, *, foreign: bool = False, **cell_args: Any
) -> Iterator[tuple[Any, Path]]:
    """A simulated cell served by the SDK's gRPC services on a unix socket, in a thread.

    `foreign`: the pose tracker is one of another module (poses only, no images).
    """
    if str(VIAM_HELPERS) not in sys.path:
        sys.path.insert(0, str(VIAM_HELPERS))
    from helpers.viam_parent import SimParent
    from helpers.viam_sim import TRACKER, ForeignTracker, make_cell

    cell = make_cell(**cell_args)
    tracker = _chessboard_tracker(cell)
    if foreign:
        tracker = ForeignTracker(TRACKER, tracker)
    folder = Path(tempfile.mkdtemp(prefix="he-cli-", dir="/tmp"))
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()

    async def serve() -> SimParent:
        # grpclib binds a server to the event loop it is created on: create it in the thread.
        parent = SimParent([cell.arm, cell.camera, cell.motion, tracker], folder / "machine.sock")
        await parent.start()
        return parent

    parent = asyncio.run_coroutine_threadsafe(serve(), loop).result(10)
    try:
        yield cell, parent.path
    finally:
        asyncio.run_coroutine_threadsafe(parent.stop(), loop).result(10)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(5)
        shutil.rmtree(folder, ignore_errors=True)


def _viam_config(tmp_path: Path, cell: Any, **overrides: Any) -> Path:
    config: dict[str, Any] = {
        "arm_name": "arm",
        "calibration_type": cell.scene.setup.value,
        "poses": cell.pose_dicts,
        "motion": "motion",
        "camera_name": "cam",
        "pattern_size": [9, 6],
        "square_size_mm": 30,
        "sleep_seconds": 0,
        "camera_retry_sleep_seconds": 0,
        "solver": "bundle",
        "method": "CALIB_HAND_EYE_PARK",
    }
    config.update(overrides)
    config = {k: v for k, v in config.items() if v is not None}
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(config))
    return path


def _machine_env(monkeypatch: pytest.MonkeyPatch, address: Path) -> None:
    monkeypatch.setenv("VIAM_MACHINE_ADDRESS", str(address))
    monkeypatch.setenv("VIAM_MACHINE_API_KEY_ID", KEY_ID)
    monkeypatch.setenv("VIAM_MACHINE_API_KEY", SECRET)


def _no_secret_in(folder: Path, *texts: str) -> None:
    for text in texts:
        assert SECRET not in text
    for path in folder.rglob("*.json"):
        assert SECRET not in path.read_text()


@pytest.mark.slow
def test_calibrate_viam_captures_solves_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from helpers.viam_sim import interrupt_move

    with _served_cell(tmp_path, seed=3, n_views=6) as (cell, address):
        _machine_env(monkeypatch, address)
        config = _viam_config(tmp_path, cell)
        out = tmp_path / "viam-run"
        reconnect = interrupt_move(monkeypatch, 4, KeyboardInterrupt())
        assert cli_main.main(["calibrate", "--viam", str(config), "--out", str(out)]) == 130
        first = capsys.readouterr()
        assert _plan_indices(out) == [0, 1, 2]
        meta = load_session(out).meta
        assert meta["backend"] == "viam"
        assert meta["viam"]["config"]["arm_name"] == "arm"

        reconnect()
        assert cli_main.main(["calibrate", "--resume", str(out), "--json"]) == 0
        second = capsys.readouterr()
        document = json.loads(second.out)
        assert _plan_indices(out) == list(range(6))
        assert document["solver"] == "bundle"
        mount = Pose.from_matrix(document["flange_T_camera"])
        assert mount.translation_distance_to(cell.scene.mount) < 5e-4
        assert mount.rotation_angle_to(cell.scene.mount) < np.deg2rad(0.05)
        _no_secret_in(out, first.out, first.err, second.out, second.err)


@pytest.mark.slow
def test_calibrate_viam_with_a_pose_tracker_and_a_dotenv_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    with _served_cell(tmp_path, seed=4, n_views=5) as (cell, address):
        for name in ("VIAM_MACHINE_ADDRESS", "VIAM_MACHINE_API_KEY_ID", "VIAM_MACHINE_API_KEY"):
            monkeypatch.delenv(name, raising=False)
        work = tmp_path / "work"
        work.mkdir()
        (work / ".env").write_text(
            f"VIAM_MACHINE_ADDRESS={address}\nexport VIAM_MACHINE_API_KEY_ID='{KEY_ID}'\n"
            f'VIAM_MACHINE_API_KEY="{SECRET}"\n'
        )
        monkeypatch.chdir(work)
        config = _viam_config(
            tmp_path,
            cell,
            camera_name=None,
            pattern_size=None,
            square_size_mm=None,
            pose_tracker="tracker",
            motion=None,
            poses=None,
            joint_positions=cell.joint_positions,
            solver=None,
            method=None,
        )
        out = tmp_path / "tracker-run"
        argv = ["-v", "calibrate", "--viam", str(config), "--out", str(out), "--solver", "opencv"]
        assert cli_main.main(argv) == 0
        captured = capsys.readouterr()
        assert "session: 5/5 frames kept" in captured.out
        assert "pose tracker tracker" in captured.err
        document = json.loads((out / "result.json").read_text())
        mount = Pose.from_matrix(document["flange_T_camera"])
        assert mount.translation_distance_to(cell.scene.mount) < 1e-3
        _no_secret_in(out, captured.out, captured.err)


def test_calibrate_viam_needs_an_address(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    for name in ("VIAM_MACHINE_ADDRESS", "VIAM_MACHINE_API_KEY_ID", "VIAM_MACHINE_API_KEY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.chdir(tmp_path)
    config = tmp_path / "cell.json"
    config.write_text(
        json.dumps(
            {
                "arm_name": "arm",
                "calibration_type": "eye-in-hand",
                "joint_positions": [[0, 0, 0, 0, 0, 0]],
                "camera_name": "cam",
                "pattern_size": [9, 6],
                "square_size_mm": 30,
            }
        )
    )
    assert _main(["calibrate", "--viam", str(config), "--out", str(tmp_path / "o")]) == 1
    assert "VIAM_MACHINE_ADDRESS: expected the machine address" in capsys.readouterr().err
    config.write_text(json.dumps({"arm_name": "arm"}))
    assert _main(["calibrate", "--viam", str(config), "--out", str(tmp_path / "o")]) == 1
    assert "expected exactly one image source" in capsys.readouterr().err


@pytest.mark.slow
def test_calibrate_viam_with_a_pose_only_tracker_records_poses_and_joints(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    with _served_cell(tmp_path, foreign=True, seed=4, n_views=6) as (cell, address):
        _machine_env(monkeypatch, address)
        config = _viam_config(
            tmp_path,
            cell,
            camera_name=None,
            pattern_size=None,
            square_size_mm=None,
            pose_tracker="tracker",
            body_name="corner_0",
            solver=None,
        )
        moves = cell.motion.moves
        hybrid = ["calibrate", "--viam", str(config), "--out", str(tmp_path / "h")]
        assert _main([*hybrid, "--solver", "hybrid"]) == 1
        assert "--solver hybrid: expected images of the target" in capsys.readouterr().err
        assert cell.motion.moves == moves  # refused before the arm moved
        assert not (tmp_path / "h" / "session.json").exists()

        out = tmp_path / "poses-run"
        assert _main(["calibrate", "--viam", str(config), "--out", str(out), "--json"]) == 0
        document = json.loads(capsys.readouterr().out)
        dataset = load_dataset(out)
        assert dataset.target is None
        assert [f.kind.value for f in dataset.frames] == ["pose"] * 6
        model = cell.scene.robot.model
        for frame in dataset.frames:
            assert frame.joints_rad is not None
            fk = model.flange_pose(np.array(frame.joints_rad))
            assert fk.is_close(frame.base_T_flange, rot_tol_rad=1e-9, trans_tol_m=1e-9)
        assert document["solver"] == "bundle"
        mount = Pose.from_matrix(document["flange_T_camera"])
        assert mount.translation_distance_to(cell.scene.mount) < 1e-3
        assert mount.rotation_angle_to(cell.scene.mount) < np.deg2rad(0.1)


@pytest.mark.slow
def test_calibrate_resume_continues_a_session_the_viam_module_wrote(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from handeye.viam.module.service import HandEyeCalibration
    from helpers.viam_sim import (
        MOTION,
        component_config,
        hand_eye_attributes,
        interrupt_move,
    )

    monkeypatch.setenv("VIAM_MODULE_DATA", str(tmp_path / "module-data"))
    with _served_cell(tmp_path, seed=3, n_views=6) as (cell, address):
        attributes = hand_eye_attributes(cell, motion=MOTION, solver="bundle")
        config = component_config(
            "hand-eye",
            "rdk:service:generic",
            "handeye:calibration:hand_eye_calibration",
            attributes,
        )
        service = HandEyeCalibration.new(config, cell.dependencies(_chessboard_tracker(cell)))
        reconnect = interrupt_move(monkeypatch, 4)
        with pytest.raises(ConnectionError):
            asyncio.run(service.do_command({"run_calibration": True}))
        folder = Path(service.status_reply()["session_dir"])
        assert _plan_indices(folder) == [0, 1, 2]

        reconnect()
        _machine_env(monkeypatch, address)
        assert _main(["calibrate", "--resume", str(folder), "--json"]) == 0
        document = json.loads(capsys.readouterr().out)
        assert _plan_indices(folder) == list(range(6))
        assert document["solver"] == "bundle"
        mount = Pose.from_matrix(document["flange_T_camera"])
        assert mount.translation_distance_to(cell.scene.mount) < 5e-4
        assert all(f.joints_rad is not None for f in load_dataset(folder).frames)


def test_calibrate_goal_from_the_flags_else_from_the_resumed_session() -> None:
    import argparse
    import math

    from handeye.calibration import CalibrationOptions
    from handeye.cli.calibrate import stop_rule
    from handeye.planning.advice import SigmaGoal

    options = CalibrationOptions()
    stored = SigmaGoal(translation_m=2e-4).as_dict()
    none = argparse.Namespace(until_sigma_mm=None, until_sigma_deg=None)
    assert stop_rule(none, options) is None
    kept = stop_rule(none, options, stored=stored)
    assert kept is not None
    assert kept.goal == SigmaGoal(translation_m=2e-4)
    flags = argparse.Namespace(until_sigma_mm=0.1, until_sigma_deg=0.01)
    given = stop_rule(flags, options, stored=stored)
    assert given is not None
    assert given.goal.translation_m == pytest.approx(1e-4)
    assert given.goal.rotation_rad == pytest.approx(math.radians(0.01))
