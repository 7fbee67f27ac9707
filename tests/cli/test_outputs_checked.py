"""Outputs check what they hand on: a refused solve still prints its JSON, FAIL is not exported,
and a folder for a file or swapped arguments get one line, not a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from handeye.cli.main import main
from handeye.data import Dataset, Frame, save_dataset
from handeye.errors import SolverError
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.targets import Chessboard

BOARD = Chessboard((9, 6), 0.03)


def _clean_set(folder: Path, *, seed: int) -> tuple[Path, dict]:
    """A clean 10-frame corner data set saved to `folder`, and its dataset.json to edit."""
    import numpy as np

    scene = make_scene(
        SceneConfig(n_frames=10, pixel_noise_px=0.2), rng=np.random.default_rng(seed)
    )
    frames = tuple(
        Frame(base_T_flange=g, corners=d)
        for g, d in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    save_dataset(
        Dataset(setup="eye-in-hand", target=BOARD, camera=scene.camera, frames=frames), folder
    )
    return folder, json.loads((folder / "dataset.json").read_text())


@pytest.fixture
def inverted_set(tmp_path: Path) -> Path:
    """A data set whose robot poses are inverted (the doctor FAILs it: `poses_inverted`)."""
    import numpy as np

    scene = make_scene(SceneConfig(n_frames=12, pixel_noise_px=0.2), rng=np.random.default_rng(71))
    frames = tuple(
        Frame(base_T_flange=g.inverse(), corners=d)
        for g, d in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    folder = tmp_path / "inverted"
    save_dataset(
        Dataset(setup="eye-in-hand", target=BOARD, camera=scene.camera, frames=frames), folder
    )
    return folder


def test_json_prints_the_refused_solve_with_its_verdict_and_diagnosis(
    inverted_set: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import handeye.calibration.run as run

    def fails(*_: object, **__: object) -> object:
        msg = "the reduced normal matrix is not positive definite"
        raise SolverError(msg)

    monkeypatch.setattr(run, "fit_prepared", fails)  # the fit fails on the doctor's FAIL data
    assert main(["solve", str(inverted_set), "--json"]) == 3
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["format"] == "handeye.result/1"
    assert doc["verdict"]["level"] == "FAIL"
    assert [d["code"] for d in doc["diagnosis"]] == ["poses_inverted"]
    assert "positive definite" in doc["refused"]
    assert doc["dataset"] == str(inverted_set.resolve())
    assert "FAIL poses_inverted" in captured.err  # the table's lines still go to stderr
    # Handing the refused document on is refused too, naming why.
    path = tmp_path / "refused.json"
    path.write_text(captured.out)
    assert main(["export", str(path), "--format", "urdf"]) == 1
    err = capsys.readouterr().err
    assert "holds no calibration: the solve was refused" in err


def test_export_refuses_a_fail_result_unless_forced(
    inverted_set: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "result.json"
    assert main(["-q", "solve", str(inverted_set), "--out", str(out)]) == 3
    capsys.readouterr()
    assert json.loads(out.read_text())["verdict"]["level"] == "FAIL"
    for fmt in ("urdf", "viam-frame", "json", "ros-static-tf"):
        assert main(["export", str(out), "--format", fmt]) == 3
        refused = capsys.readouterr()
        assert refused.out == ""
        assert "export refused: the result's verdict is FAIL" in refused.err
        assert "--force" in refused.err
    assert main(["export", str(out), "--format", "urdf", "--force"]) == 0
    assert "<origin xyz=" in capsys.readouterr().out


def test_a_folder_for_the_result_and_swapped_arguments_get_one_line(
    inverted_set: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["export", str(inverted_set), "--format", "urdf"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "is a folder, expected a result JSON file" in err
    assert main(["verify", str(inverted_set), str(inverted_set / "result.json")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "the arguments may be swapped" in err
    assert main(["verify", str(inverted_set / "dataset.json"), str(inverted_set)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "is a data set (handeye.dataset/1), expected a result" in err


def test_a_misspelt_key_is_warned_about_at_the_default_level_with_the_nearest_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, doc = _clean_set(tmp_path / "typo", seed=72)
    doc["camra"] = doc["camera"]  # the user's typo: the camera block is not read
    doc["frames"][3]["joint_rad"] = [0.0] * 6
    (folder / "dataset.json").write_text(json.dumps(doc))
    main(["solve", str(folder)])
    out = capsys.readouterr().out
    assert (
        "warning: data set: unknown top-level key 'camra' is not read (did you mean 'camera'?)"
        in out
    )
    assert (
        "warning: data set: unknown frame key 'joint_rad' (frames 3) is not read (did you mean "
        "'joints_rad'?)" in out
    )


def test_a_size_or_prior_off_by_1000_is_refused_naming_the_units(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    page = tmp_path / "board.pdf"
    flags = ["--cols", "9", "--rows", "6", "--square-size-mm", "0.025", "--out", str(page)]
    assert main(["target", "chessboard", *flags]) == 1
    err = capsys.readouterr().err
    assert "--square-size-mm: expected millimetres" in err
    assert "if that is metres, it is 25 mm" in err
    assert not page.exists()
    from handeye.data.priors import ParameterPrior
    from handeye.errors import InvalidInputError

    with pytest.raises(
        InvalidInputError, match=r"-15.92 m; if that is millimetres, it is -0.01592 m"
    ):
        ParameterPrior(parameter="base_T_target.translation_z", value=-15.92, std=5e-4)
    # A cell-sized prior, and any rotation, are as given.
    assert ParameterPrior(parameter="base_T_camera.translation_x", value=2.5, std=0.01).value == 2.5
    assert ParameterPrior(parameter="base_T_target.rotation_z", value=3.0, std=0.1).value == 3.0


def test_quiet_and_verbose_work_after_the_subcommand_too() -> None:
    from handeye.cli.main import build_parser

    parser = build_parser()
    assert parser.parse_args(["solve", "set", "-q"]).quiet is True
    assert parser.parse_args(["-q", "solve", "set"]).quiet is True  # kept when not repeated
    assert parser.parse_args(["solve", "set"]).quiet is False
    assert parser.parse_args(["import", "tabb", "a", "b", "-vv"]).verbose == 2
    assert parser.parse_args(["calibrate", "--sim", "-q"]).quiet is True


def test_agreement_is_not_a_spread_when_one_method_produced_a_result() -> None:
    from handeye.io.results import agreement_words

    failed = ["TSAI", "HORAUD", "ANDREFF", "DANIILIDIS", "SHAH", "LI"]
    block = {"max_rotation_spread_deg": 0.0, "max_translation_spread_mm": 0.0, "failed": failed}
    words = agreement_words({**block, "n_methods": 1})
    assert (
        words
        == f"only 1 method produced a result (6 failed: {', '.join(failed)}): no agreement to measure"
    )
    assert "0.000" not in words
    two = {"max_rotation_spread_deg": 0.25, "max_translation_spread_mm": 1.5, "n_methods": 7}
    assert agreement_words({**two, "failed": []}) == "methods within 0.250 deg and 1.50 mm"


def test_the_report_states_the_estimated_time_offset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import numpy as np

    from handeye.io.importers.streams import import_streams
    from helpers.streams_sim import make_streams, write_streams

    sim = make_streams(rng=np.random.default_rng(73), offset_s=0.025, duration_s=8.0)
    robot, camera = write_streams(sim, tmp_path / "src")
    folder = tmp_path / "set"
    import_streams(
        robot, camera, folder, camera_stream="camera_T_target", estimate_time_offset=True
    )
    result = tmp_path / "result.json"
    assert main(["-q", "solve", str(folder), "--out", str(result)]) == 0
    seconds = json.loads(result.read_text())["time_offset"]["seconds"]
    page = tmp_path / "report.html"
    assert main(["-q", "report", str(result), "--out", str(page)]) == 0
    capsys.readouterr()
    text = page.read_text()
    assert f"time offset (camera clock minus robot clock)</th><td>{1000 * seconds:.2f} ± " in text
    assert abs(seconds - 0.025) < 1e-3


def test_stream_rows_out_of_time_order_are_refused_not_read_as_motion(tmp_path: Path) -> None:
    import numpy as np

    from handeye.data.streams import read_pose_stream
    from handeye.errors import InvalidInputError

    times = np.arange(40) * 0.1
    rows = [f"{t:.1f}, {0.1 * t}, 0, 0, 0, 0, 0, 1" for t in times]
    path = tmp_path / "robot.csv"
    shuffled = [rows[k] for k in np.random.default_rng(74).permutation(40)]
    path.write_text("\n".join(shuffled) + "\n")
    with pytest.raises(
        InvalidInputError, match=r"rows go back in time .*sort the file by its first"
    ):
        read_pose_stream(path)
    # A late sample and a repeated stamp (a logger's) are dropped, not refused.
    path.write_text("\n".join([*rows[:5], rows[3], rows[5], rows[5], *rows[6:]]) + "\n")
    stream = read_pose_stream(path)
    assert stream.n_dropped == 2
    assert len(stream.times_s) == 40


def test_normalised_intrinsics_are_named_not_blamed_on_the_square_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import numpy as np

    folder, doc = _clean_set(tmp_path / "normalised", seed=75)
    k = np.array(doc["camera"]["K"])
    k[0] /= doc["camera"]["width"]
    k[1] /= doc["camera"]["height"]
    doc["camera"]["K"] = k.tolist()
    (folder / "dataset.json").write_text(json.dumps(doc))
    assert main(["solve", str(folder)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "camera.K: expected pixels" in err
    assert "normalised intrinsics" in err
    assert "multiply fx and cx by 1280, fy and cy by 1024" in err


def test_a_robot_stream_in_millimetres_is_named_not_the_camera_stream(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import dataclasses

    import numpy as np

    from handeye.data.streams import write_pose_stream
    from helpers.streams_sim import make_streams, write_streams

    sim = make_streams(rng=np.random.default_rng(76), offset_s=0.0, duration_s=5.0)
    robot, camera = write_streams(sim, tmp_path / "src")
    in_mm = dataclasses.replace(sim.robot, translations=sim.robot.translations * 1000.0)
    write_pose_stream(in_mm, robot)
    argv = ["import", "streams", str(robot), str(camera), str(tmp_path / "set")]
    argv += ["--camera-stream", "camera_T_target"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert f"{robot}: row at t = " in err
    assert "this file looks like millimetres" in err
    assert str(camera) not in err
