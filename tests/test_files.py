"""Core file helpers: the JSON converter and output paths checked before any work."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.files import check_output_file, check_output_folder, jsonable
from helpers.read_only import read_only_folder


def test_jsonable_gives_plain_json_types():
    value = {
        "a": np.float32(1.5),
        "b": np.arange(3),
        "c": (1, np.int64(2)),
        "d": float("inf"),
        "e": [float("nan"), np.bool_(True)],
        "f": None,
    }
    out = jsonable(value)
    assert out == {"a": 1.5, "b": [0, 1, 2], "c": [1, 2], "d": None, "e": [None, True], "f": None}
    assert type(out["a"]) is float
    assert type(out["b"][0]) is int
    assert type(out["e"][1]) is bool
    json.dumps(out, allow_nan=False)
    with pytest.raises(TypeError, match=r"object has no JSON form"):
        jsonable({"x": object()})


def test_check_output_file_refuses_a_folder(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match=r"^--out .*: cannot write there \(it is a folder"):
        check_output_file(tmp_path, name="--out")


def test_check_output_file_refuses_a_read_only_file_system() -> None:
    with pytest.raises(InvalidInputError, match=r"^--out /proc/result.json: cannot write there"):
        check_output_file("/proc/result.json", name="--out")


def test_check_output_file_refuses_a_read_only_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Writes below the folder fail with EACCES, as for a user in a read-only folder (and
    # also when the suite runs as root, whom chmod does not stop).
    folder = tmp_path / "ro"
    folder.mkdir()
    refused = read_only_folder(monkeypatch, folder)
    target = folder / "sub" / "x.json"
    with pytest.raises(
        InvalidInputError,
        match=rf"^--out {re.escape(str(target))}: cannot write there \(permission denied\)$",
    ):
        check_output_file(target, name="--out")
    assert refused
    assert list(folder.iterdir()) == []


def test_check_output_file_accepts_new_folders_and_leaves_nothing(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b" / "result.json"
    assert check_output_file(path, name="--out") == path
    assert list(tmp_path.iterdir()) == []


def test_check_output_folder_rules(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(InvalidInputError, match=r"^OUT .*file: cannot write there \(it is a file"):
        check_output_folder(tmp_path / "file", name="OUT")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "dataset.json").write_text("{}")
    with pytest.raises(InvalidInputError, match=r"already exists and is not empty"):
        check_output_folder(tmp_path / "full", name="OUT", must_be_new=True)
    assert check_output_folder(tmp_path / "full", name="OUT") == tmp_path / "full"
    assert check_output_folder(tmp_path / "new" / "deeper", name="OUT", must_be_new=True)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="no /proc on this system")
def test_check_output_names_a_folder_that_takes_no_files() -> None:
    with pytest.raises(
        InvalidInputError,
        match=r"^--out /proc/x\.json: cannot write there \(/proc does not accept new files\)$",
    ):
        check_output_file("/proc/x.json", name="--out")
    with pytest.raises(InvalidInputError, match=r"^OUT /proc/set: cannot write there \(/proc"):
        check_output_folder("/proc/set", name="OUT")
