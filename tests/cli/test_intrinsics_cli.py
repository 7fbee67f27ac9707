"""Tests of `handeye intrinsics`, in-process through the module's add_parser/run."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.cli import intrinsics as intrinsics_cli
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.targets.base import Detection
from helpers import shared_data

TRUE_CAMERA = CameraModel.from_focal(
    640, 480, 800.0, 805.0, 322.0, 241.0, dist=[-0.2, 0.05, 0.001, -0.0005, 0.0]
)
OPENCV_LEFT_K = np.array([[532.80992189, 0.0, 342.4952186], [0.0, 532.93346422, 233.8879292]])
LEFT_INDICES = (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14)


def _run(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="handeye")
    parser.add_argument("-q", "--quiet", action="store_true")
    subparsers = parser.add_subparsers(dest="command")
    intrinsics_cli.add_parser(subparsers)
    args = parser.parse_args(list(argv))
    return int(args.func(args))


# ---- with a stand-in detector (exercises this module only) ----------------------------------
@dataclass(frozen=True)
class _Outcome:
    index: int
    detection: Detection | None
    reason: str | None
    image_size: tuple[int, int]


def _synthetic_detection(rng: np.random.Generator) -> Detection:
    ids = np.arange(54)
    points = np.column_stack([(ids % 9) * 0.03, (ids // 9) * 0.03, np.zeros(54)])
    rotation = Pose.from_rotvec([*rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.3, 0.3)], np.zeros(3))
    offset = np.array([*rng.uniform(-0.03, 0.03, 2), rng.uniform(0.45, 0.65)])
    pose = Pose(rotation.rotation, offset - rotation.rotation @ points.mean(axis=0))
    pixels = TRUE_CAMERA.project_target(pose, points) + rng.normal(0.0, 0.2, (54, 2))
    return Detection(ids, pixels, points)


@pytest.fixture
def fake_detector(monkeypatch: pytest.MonkeyPatch, rng: np.random.Generator):
    """Replace parse_target/detect_images: image names containing 'blank' have no target."""
    calls: dict[str, object] = {}

    @dataclass(frozen=True)
    class _Target:
        spec: str
        min_corners: int = 4

    def parse_target(text: str) -> _Target:
        calls["target"] = text
        return _Target(text)

    def detect_images(target, images, *, workers=2, progress=None):
        calls.update(parsed=target, workers=workers, n_images=len(images))
        outcomes = []
        for index, path in enumerate(images):
            if progress is not None:
                progress(index + 1, len(images))
            if "blank" in Path(path).name:
                outcomes.append(_Outcome(index, None, "no chessboard corners", (640, 480)))
            elif "tiny" in Path(path).name:
                d = _synthetic_detection(rng)
                partial = Detection(d.ids[:3], d.pixels[:3], d.object_points[:3])
                outcomes.append(_Outcome(index, partial, None, (640, 480)))
            elif "big" in Path(path).name:
                outcomes.append(_Outcome(index, _synthetic_detection(rng), None, (1280, 960)))
            else:
                outcomes.append(_Outcome(index, _synthetic_detection(rng), None, (640, 480)))
        return tuple(outcomes)

    monkeypatch.setattr("handeye.targets.parse_target", parse_target, raising=False)
    monkeypatch.setattr("handeye.targets.detect_images", detect_images, raising=False)
    return calls


def _files(tmp_path: Path, names: Sequence[str]) -> list[str]:
    paths = []
    for name in names:
        path = tmp_path / name
        path.write_bytes(b"")
        paths.append(str(path))
    return paths


def test_intrinsics_cli_json_document_with_skipped_images(
    tmp_path: Path, fake_detector: dict[str, object], capsys: pytest.CaptureFixture[str]
):
    names = [f"view{i:02d}.png" for i in range(10)] + ["blank.png", "tiny.png"]
    images = _files(tmp_path, names)

    code = _run(["intrinsics", *images, "--target", "chessboard:9x6:0.03", "--json"])

    out, err = capsys.readouterr()
    assert code == 0
    assert fake_detector["target"] == "chessboard:9x6:0.03"
    assert fake_detector["parsed"].spec == "chessboard:9x6:0.03"  # type: ignore[attr-defined]
    assert fake_detector["workers"] == 2
    doc = json.loads(out)
    assert {"width", "height", "K", "dist", "rms_px", "per_image_rms_px", "images", "std"} <= set(
        doc
    )
    camera = CameraModel.from_dict(doc)
    assert (camera.width, camera.height) == (640, 480)
    assert abs(camera.fx - TRUE_CAMERA.fx) < 5.0
    assert abs(camera.cy - TRUE_CAMERA.cy) < 5.0
    assert len(doc["dist"]) == 5
    assert doc["images"] == images[:10]
    assert len(doc["per_image_rms_px"]) == 10
    assert 0.1 < doc["rms_px"] < 0.5
    assert set(doc["std"]) == {"fx", "fy", "cx", "cy", "dist"}
    assert len(doc["std"]["dist"]) == 5
    assert doc["std"]["fx"] > 0.0
    assert "skipped " + images[10] + ": no chessboard corners" in err
    assert "skipped " + images[11] + ": only 3 corners, need >= 4" in err
    assert [s["image"] for s in doc["skipped"]] == images[10:]


def test_intrinsics_cli_table_flags_worst_image(
    tmp_path: Path, fake_detector: dict[str, object], capsys: pytest.CaptureFixture[str]
):
    images = _files(tmp_path, [f"view{i:02d}.png" for i in range(6)])

    code = _run(["intrinsics", *images, "--target", "chessboard:9x6:0.03", "--n-dist", "4"])

    out, _ = capsys.readouterr()
    assert code == 0
    assert "camera 640x480: 6 images, 324 corners, RMS" in out
    for name in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"):
        assert any(line.split()[0] == name for line in out.splitlines() if line.strip())
    assert not any(line.startswith("k3") for line in out.splitlines())
    worst_lines = [line for line in out.splitlines() if line.rstrip().endswith("worst")]
    assert len(worst_lines) == 1
    rms_by_image = {
        line.split()[0]: float(line.split()[1])
        for line in out.splitlines()
        if line.split() and line.split()[0] in images
    }
    assert len(rms_by_image) == 6
    assert worst_lines[0].split()[0] == max(rms_by_image, key=rms_by_image.__getitem__)


def test_intrinsics_cli_too_few_found_raises(
    tmp_path: Path, fake_detector: dict[str, object], capsys: pytest.CaptureFixture[str]
):
    images = _files(tmp_path, ["a.png", "b.png", "blank1.png", "blank2.png"])

    with pytest.raises(InvalidInputError, match=r"at least 3 images, found it in 2 of 4"):
        _run(["intrinsics", *images, "--target", "chessboard:9x6:0.03"])

    assert capsys.readouterr().out == ""


def test_intrinsics_cli_skips_images_of_another_size(
    tmp_path: Path, fake_detector: dict[str, object], capsys: pytest.CaptureFixture[str]
):
    # The data path's rule (intrinsics.select_views): the most common size wins.
    images = _files(tmp_path, ["a.png", "big.png", "b.png", "c.png"])

    code = _run(["intrinsics", *images, "--target", "chessboard:9x6:0.03", "--json"])

    out, err = capsys.readouterr()
    assert code == 0
    doc = json.loads(out)
    assert (doc["width"], doc["height"]) == (640, 480)
    assert doc["images"] == [images[0], images[2], images[3]]
    assert doc["skipped"] == [
        {"image": images[1], "reason": "image size 1280x960 differs from 640x480"}
    ]
    assert f"skipped {images[1]}: image size 1280x960 differs from 640x480" in err


def test_intrinsics_cli_too_few_of_one_size_raises(
    tmp_path: Path, fake_detector: dict[str, object], capsys: pytest.CaptureFixture[str]
):
    images = _files(tmp_path, ["a.png", "b.png", "big1.png", "big2.png"])

    with pytest.raises(InvalidInputError, match=r"at least 3 images, found it in 2 of 4"):
        _run(["intrinsics", *images, "--target", "chessboard:9x6:0.03"])

    out, err = capsys.readouterr()
    assert out == ""
    assert "differs from 640x480" in err


def test_intrinsics_cli_missing_file_raises(tmp_path: Path, fake_detector: dict[str, object]):
    images = _files(tmp_path, ["a.png", "b.png", "c.png"])

    with pytest.raises(InvalidInputError, match=r"missing .*nope\.png"):
        _run(["intrinsics", *images, str(tmp_path / "nope.png"), "--target", "chessboard:9x6:1"])


def test_intrinsics_cli_requires_target(capsys: pytest.CaptureFixture[str]):
    with pytest.raises(SystemExit) as exit_info:
        _run(["intrinsics", "a.png"])

    assert exit_info.value.code == 2
    assert "--target" in capsys.readouterr().err


def test_intrinsics_cli_help_ends_with_examples(capsys: pytest.CaptureFixture[str]):
    with pytest.raises(SystemExit):
        _run(["intrinsics", "--help"])

    out = capsys.readouterr().out
    assert "examples:" in out
    assert out.rstrip().splitlines()[-1].strip().startswith("handeye intrinsics")


# ---- end to end with the real detector and OpenCV's sample images ---------------------------
def test_intrinsics_cli_opencv_left_images_end_to_end(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    targets = pytest.importorskip("handeye.targets")
    if not hasattr(targets, "detect_images") or not hasattr(targets, "parse_target"):
        pytest.skip("handeye.targets.detect_images/parse_target not available yet")
    root = shared_data("opencv_left_right_chessboard")
    images = [str(root / f"left{i:02d}.jpg") for i in LEFT_INDICES]
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))

    code = _run(["intrinsics", *images, str(blank), "--target", "chessboard:9x6:1.0", "--json"])

    out, err = capsys.readouterr()
    assert code == 0
    doc = json.loads(out)
    assert doc["images"] == images
    assert doc["rms_px"] <= 0.21
    k = np.asarray(doc["K"])
    assert np.abs(k[:2] - OPENCV_LEFT_K).sum() <= 4.0
    assert "blank.png" in err
