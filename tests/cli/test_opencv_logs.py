"""OpenCV's own log lines stay off a run's output (handeye reports unreadable images itself)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import handeye.cli.main as cli

ROOT = Path(__file__).resolve().parents[2]


def _read_corrupt_png(tmp_path: Path, verbose: int) -> str:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(40))  # a PNG signature, then no IHDR chunk
    code = (
        "from handeye.cli.main import quiet_opencv\n"
        f"quiet_opencv({verbose})\n"
        "from handeye.errors import InvalidInputError\n"
        "from handeye.targets.images import load_image\n"
        "try:\n"
        f"    load_image({str(bad)!r})\n"
        "except InvalidInputError as err:\n"
        "    print(err)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENCV_LOG_LEVEL"}
    env["PYTHONPATH"] = str(ROOT / "src")
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert "cannot be decoded" in done.stdout  # handeye's own report of the image
    return done.stderr


def test_opencv_codec_errors_are_silent_by_default_and_shown_with_verbose(
    tmp_path: Path,
) -> None:
    assert "[ERROR" not in _read_corrupt_png(tmp_path, verbose=0)
    assert "IHDR" in _read_corrupt_png(tmp_path, verbose=1)


def test_every_command_quiets_opencv_with_its_verbosity(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    monkeypatch.setattr(cli, "quiet_opencv", seen.append)
    cli.main(["export", "missing-result.json", "--format", "urdf"])
    cli.main(["export", "missing-result.json", "--format", "urdf", "-vv"])
    cli.main(["-q", "export", "missing-result.json", "--format", "urdf", "-v"])
    assert seen == [0, 2, 0]
