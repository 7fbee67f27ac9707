"""The detection cache: no image detected twice, stale entries never used."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

import handeye.targets.cache as cache
from handeye.calibration.prepare import prepare_dataset
from handeye.cli.main import main as cli_main
from handeye.data import load_dataset, save_dataset
from handeye.targets import Chessboard
from helpers.read_only import read_only_folder


@pytest.fixture(scope="module")
def demo_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("cache") / "demo"
    assert cli_main(["-q", "demo", "--n-poses", "6", "--out", str(folder)]) == 0
    return folder


def _copy(demo_set: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "set"
    shutil.copytree(demo_set, folder)
    shutil.rmtree(folder / cache.CACHE_DIR, ignore_errors=True)
    return folder


def _forbid_detection(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    real = cache.detect_images

    def counting(target, images, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(len(images))
        return real(target, images, **kwargs)

    monkeypatch.setattr(cache, "detect_images", counting)
    return calls


def test_cache_answers_a_second_run_exactly(
    demo_set: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = _copy(demo_set, tmp_path)
    calls = _forbid_detection(monkeypatch)
    first = prepare_dataset(load_dataset(folder))
    assert calls == [6]
    assert (folder / cache.CACHE_DIR / cache.CACHE_FILE).is_file()
    second = prepare_dataset(load_dataset(folder))
    assert calls == [6, 0]  # nothing detected again
    for a, b in zip(first.detections, second.detections, strict=True):
        assert a is not None
        assert b is not None
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.pixels, b.pixels)  # bit for bit
    assert [p.as_matrix().tolist() for p in first.camera_T_target] == [
        p.as_matrix().tolist() for p in second.camera_T_target
    ]


def test_cache_is_invalidated_by_a_changed_image_or_target(
    demo_set: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = _copy(demo_set, tmp_path)
    dataset = load_dataset(folder)
    prepare_dataset(dataset)
    calls = _forbid_detection(monkeypatch)
    image = cv2.imread(str(dataset.image_path(0)))
    image[0, 0] = 255 - image[0, 0]  # a changed file (one pixel)
    cv2.imwrite(str(dataset.image_path(0)), image)
    prepare_dataset(load_dataset(folder))
    assert calls == [1]
    shutil.copyfile(dataset.image_path(2), dataset.image_path(3))  # content seen before: a hit
    prepare_dataset(load_dataset(folder))
    assert calls == [1, 0]
    other = dataclasses.replace(dataset, target=Chessboard((9, 6), 0.031))
    save_dataset(other, folder)
    prepare_dataset(load_dataset(folder))
    assert calls == [1, 0, 6]
    entries = json.loads((folder / cache.CACHE_DIR / cache.CACHE_FILE).read_text())["entries"]
    assert len(entries) == 5  # entries of the old target are dropped (images 2 and 3 are alike)


def test_cache_goes_without_on_a_read_only_folder(
    demo_set: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The folder refuses writes as a read-only one does for a user (EACCES), also when the
    # suite runs as root (CI), whom chmod does not stop.
    folder = _copy(demo_set, tmp_path)
    dataset = load_dataset(folder)
    refused = read_only_folder(monkeypatch, folder)
    prepared = prepare_dataset(dataset)
    assert prepared.n_used == 6
    assert refused  # the cache was tried, and refused
    assert not (folder / cache.CACHE_DIR).exists()


def test_cache_remembers_failures(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((240, 320), 255, np.uint8))
    calls = _forbid_detection(monkeypatch)
    board = Chessboard((9, 6), 0.03)
    (first,) = cache.detect_images_cached(board, [blank], cache_folder=tmp_path)
    (again,) = cache.detect_images_cached(board, [blank], cache_folder=tmp_path)
    assert calls == [1, 0]
    assert first.detection is None
    assert again.detection is None
    assert again.reason == first.reason
    assert again.image_size == (320, 240)
