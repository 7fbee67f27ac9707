"""`handeye import`: sub-subcommands, summary output, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.data import load_dataset
from handeye.geometry import Pose
from helpers import shared_data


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
    assert out.startswith("Imported 4 frames (4 pose-only) from npz source")
    assert "eye-to-hand" in out
    assert "no target (pose-only frames)" in out
    assert "no camera model (none needed: the frames are pose-only)" in out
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
    assert "Imported 3 frames (3 images)" in out
    assert "chessboard" in out
    assert (tmp_path / "out" / "images" / "02.png").is_file()


def test_import_cli_tabb_real(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = shared_data("tabb_rwhec_ds1")
    assert cli_main.main(["import", "tabb", str(source), str(tmp_path / "ds1")]) == 0
    out = capsys.readouterr().out
    assert "Imported 88 frames (88 images) from tabb source" in out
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
    assert "Imported 16 frames (16 images)" in captured.out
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
    from handeye.io.exporters.ros import moveit_samples_yaml

    robot = [Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(5)]
    tracked = [Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(5)]
    source = tmp_path / "samples.yaml"
    source.write_text(moveit_samples_yaml(robot, tracked))
    code = cli_main.main(["import", "moveit-samples", str(source), str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("Imported 5 frames (5 pose-only) from moveit-samples source")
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


# ---- an existing data set, and where the images are -------------------------------------------


def _tabb_source(folder: Path, rng: np.random.Generator, n: int = 3) -> Path:
    from PIL import Image

    folder.mkdir(parents=True)
    blocks = []
    for k in range(n):
        b = Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)).as_matrix()
        b[:3, 3] *= 1000.0
        blocks.append("\n".join(" ".join(f"{v:.9f}" for v in row) for row in b))
        Image.fromarray(np.full((6, 8), 10 * k, dtype=np.uint8)).save(folder / f"image{k}.png")
    (folder / "robot_cali.txt").write_text(f"{n}\n" + "\n\n".join(blocks) + "\n")
    (folder / "calibration_object.txt").write_text("tile size: 30 mm\n7x5 chessboard\n")
    return folder


def _images_resolve(folder: Path) -> list[Path]:
    dataset = load_dataset(folder)
    paths = [dataset.image_path(i) for i in range(len(dataset.frames))]
    assert all(p.is_file() for p in paths)
    return paths


def test_import_cli_refuses_an_existing_data_set_unless_force(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    source = _npz(tmp_path / "calib_samples.npz", rng)
    out = tmp_path / "set"
    assert cli_main.main(["import", "npz", str(source), str(out)]) == 0
    before = (out / "dataset.json").read_bytes()
    capsys.readouterr()

    again = ["import", "npz", str(source), str(out), "--setup", "eye-to-hand"]
    assert cli_main.main(again) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (
        f"handeye: error: OUT_DIR {out}: expected a new or empty folder, got one holding a data "
        "set (dataset.json); give --force to replace it\n"
    )
    assert (out / "dataset.json").read_bytes() == before

    assert cli_main.main([*again, "--force"]) == 0
    assert load_dataset(out).setup.value == "eye-to-hand"


def test_import_cli_refuses_a_non_empty_folder_unless_force(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    source = _npz(tmp_path / "calib_samples.npz", rng)
    out = tmp_path / "notes"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert cli_main.main(["import", "npz", str(source), str(out)]) == 1
    err = capsys.readouterr().err
    assert err == (
        f"handeye: error: OUT_DIR {out}: expected a new or empty folder, got one holding 1 "
        "entries; give --force to write the data set into it\n"
    )
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert cli_main.main(["import", "npz", str(source), str(out), "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["dataset.json", "notes.txt"]
    assert (out / "notes.txt").read_text() == "mine"


def test_import_cli_empty_folder_needs_no_force(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    source = _npz(tmp_path / "calib_samples.npz", rng)
    (tmp_path / "empty").mkdir()
    assert cli_main.main(["import", "npz", str(source), str(tmp_path / "empty")]) == 0


def test_import_cli_tabb_real_survives_moving_the_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = shared_data("tabb_rwhec_ds1")
    out = tmp_path / "a" / "b" / "ds1"
    assert cli_main.main(["import", "tabb", str(source), str(out)]) == 0
    moved = tmp_path / "elsewhere" / "ds1"
    moved.parent.mkdir()
    out.rename(moved)
    paths = _images_resolve(moved)
    assert len(paths) == 88
    assert paths[5].resolve() == (source / "image05.png").resolve()


def test_import_cli_copy_images_makes_a_self_contained_data_set(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    import shutil

    source = _tabb_source(tmp_path / "src", rng)
    out = tmp_path / "set"
    assert cli_main.main(["import", "tabb", str(source), str(out), "--copy-images"]) == 0
    stored = [f["image"] for f in json.loads((out / "dataset.json").read_text())["frames"]]
    assert stored == ["images/image0.png", "images/image1.png", "images/image2.png"]
    copy = tmp_path / "far" / "away" / "copy"
    shutil.copytree(out, copy)
    shutil.rmtree(source)
    shutil.rmtree(out)
    assert _images_resolve(copy) == [copy / s for s in stored]


def test_import_cli_images_inside_out_dir_are_stored_relative(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    source = _tabb_source(tmp_path / "src", rng)
    # Importing into the source folder itself: it is not empty, so --force.
    assert cli_main.main(["import", "tabb", str(source), str(source), "--force"]) == 0
    stored = [f["image"] for f in json.loads((source / "dataset.json").read_text())["frames"]]
    assert stored == ["image0.png", "image1.png", "image2.png"]
    moved = tmp_path / "moved"
    source.rename(moved)
    assert _images_resolve(moved) == [moved / s for s in stored]


def test_import_cli_missing_image_error_names_copy_images(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    source = _tabb_source(tmp_path / "src", rng)
    out = tmp_path / "set"
    assert cli_main.main(["import", "tabb", str(source), str(out)]) == 0
    (source / "image1.png").unlink()
    capsys.readouterr()
    assert cli_main.main(["solve", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("handeye: error: ")
    assert f"frame 1: image '{source / 'image1.png'}' not found" in err
    assert "--copy-images" in err
    assert err.count("\n") == 1
