"""`handeye import`: sub-subcommands, summary output, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from conftest import shared_data
from handeye.dataset import load_dataset
from handeye.geometry import Pose


@pytest.fixture(autouse=True)
def _register_import(monkeypatch: pytest.MonkeyPatch) -> None:
    # The lead lists subcommands in main.COMMANDS; make sure `import` is there for these tests.
    if "import_" not in cli_main.COMMANDS:
        monkeypatch.setattr(cli_main, "COMMANDS", (*cli_main.COMMANDS, "import_"))


def _npz(path: Path, rng: np.random.Generator, n: int = 4) -> Path:
    poses = [
        Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(2 * n)
    ]
    np.savez(
        path,
        arm_rotations=np.array([p.rotation for p in poses[:n]]),
        arm_translations=np.array([p.translation for p in poses[:n]])[:, :, None],
        tag_rotations=np.array([p.rotation for p in poses[n:]]),
        tag_translations=np.array([p.translation for p in poses[n:]])[:, :, None],
    )
    return path


def test_import_cli_npz_summary(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    source = _npz(tmp_path / "calib_samples.npz", rng)
    code = cli_main.main(
        ["import", "npz", str(source), str(tmp_path / "out"), "--setup", "eye-to-hand"]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("Imported 4 frames (4 pose) from npz source")
    assert "eye-to-hand" in out
    assert "no target (pose-only frames)" in out
    assert str(tmp_path / "out" / "dataset.json") in out
    assert out.count("\n") == 1
    assert load_dataset(tmp_path / "out").setup.value == "eye-to-hand"


def test_import_cli_json(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    source = _npz(tmp_path / "s.npz", rng, n=3)
    assert cli_main.main(["import", "npz", str(source), str(tmp_path / "out"), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["n_frames"] == 3
    assert document["frame_kinds"] == {"pose": 3}
    assert document["setup"] == "eye-in-hand"
    assert document["target"] is None


def test_import_cli_error_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli_main.main(["import", "npz", str(tmp_path / "missing.npz"), str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("handeye: error: npz: ")
    assert "missing.npz not found" in err
    assert err.count("\n") == 1


def test_import_cli_rwhe_requires_target(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        cli_main.main(["import", "rwhe", str(tmp_path), str(tmp_path / "out")])
    assert info.value.code == 2
    assert "--target" in capsys.readouterr().err


def test_import_cli_rwhe_with_target(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    from PIL import Image

    source = tmp_path / "kuka"
    source.mkdir()
    poses = [Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(3)]
    (source / "RobotPosesVec.txt").write_text(
        "\n".join(" ".join(map(repr, p.as_matrix().reshape(-1).tolist())) for p in poses)
    )
    for k in range(3):
        Image.fromarray(np.zeros((4, 4), dtype=np.uint8)).save(source / f"{k + 1:02d}.png")
    argv = [
        "import",
        "rwhe",
        str(source),
        str(tmp_path / "out"),
        "--target",
        "chessboard:9x6:0.02",
        "--copy-images",
    ]
    assert cli_main.main(argv) == 0
    out = capsys.readouterr().out
    assert "Imported 3 frames (3 image)" in out
    assert "chessboard" in out
    assert (tmp_path / "out" / "images" / "02.png").is_file()


def test_import_cli_tabb_real(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = shared_data("tabb_rwhec_ds1")
    assert cli_main.main(["import", "tabb", str(source), str(tmp_path / "ds1")]) == 0
    out = capsys.readouterr().out
    assert "Imported 88 frames (88 image) from tabb source" in out
    assert "eye-in-hand" in out
    assert "no camera model" in out


def test_import_cli_industrial_warns_about_intrinsics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    source = shared_data("industrial_calibration_charuco_eye_to_hand")
    assert (
        cli_main.main(["import", "industrial-calibration", str(source), str(tmp_path / "ic")]) == 0
    )
    captured = capsys.readouterr()
    assert "Imported 16 frames (16 image)" in captured.out
    assert "eye-to-hand" in captured.out
    assert "intrinsics are not used" in caplog.text  # a WARNING log record: stderr in a shell
    argv = [
        "import",
        "industrial-calibration",
        str(source),
        str(tmp_path / "ic2"),
        "--use-given-intrinsics",
        "--json",
    ]
    assert cli_main.main(argv) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["camera"]["width"] == 1600
    assert document["camera"]["dist"] == [0.0] * 5


def test_import_cli_help_ends_with_examples(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        cli_main.main(["import", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out.rstrip()
    assert "examples:" in text
    assert text.splitlines()[-1].strip() == "handeye solve my-set/"


def test_import_cli_moveit_samples_round_trip(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    from handeye.io.export_ros import moveit_samples_yaml

    robot = [Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(5)]
    tracked = [Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(5)]
    source = tmp_path / "samples.yaml"
    source.write_text(moveit_samples_yaml(robot, tracked))
    code = cli_main.main(["import", "moveit-samples", str(source), str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("Imported 5 frames (5 pose) from moveit-samples source")
    dataset = load_dataset(tmp_path / "out")
    for frame, g, c in zip(dataset.frames, robot, tracked, strict=True):
        assert frame.base_T_flange.is_close(g, rot_tol_rad=1e-12, trans_tol_m=1e-12)
        assert frame.camera_T_target is not None
        assert frame.camera_T_target.is_close(c, rot_tol_rad=1e-12, trans_tol_m=1e-12)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (
            "- effector_wrt_world: [1, 0, 0]\n  object_wrt_sensor: []\n",
            "expected a row-major list of 16 numbers, got 3 entries",
        ),
        ("- object_wrt_sensor: []\n", r"samples.yaml\[0\].effector_wrt_world: missing"),
        ("{}", "expected a non-empty list of samples"),
        ("- [", "invalid YAML"),
    ],
)
def test_import_cli_moveit_samples_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, match: str
) -> None:
    source = tmp_path / "samples.yaml"
    source.write_text(content)
    code = cli_main.main(["import", "moveit-samples", str(source), str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("handeye: error: moveit-samples: ") or err.startswith(
        "handeye: error: samples.yaml"
    )
    assert err.count("\n") == 1
    assert __import__("re").search(match, err)
