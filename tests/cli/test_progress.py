"""Progress of long steps on stderr: a bar on a terminal, timed lines on a pipe, none with -q."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from handeye.cli.progress import ProgressBar


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_progress_off_a_terminal_prints_timed_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HANDEYE_PROGRESS_INTERVAL_S", raising=False)
    stream, clock = io.StringIO(), _Clock()  # StringIO is not a terminal
    bar = ProgressBar("detecting", stream=stream, clock=clock)
    bar(0, 10)
    clock.now += 1.0
    bar(2, 10)
    assert stream.getvalue() == ""  # a short step prints nothing
    clock.now += 1.5
    bar(4, 10)
    clock.now += 1.0
    bar(5, 10)  # within the interval: no line
    clock.now += 5.0
    bar(8, 10)
    clock.now += 1.0
    bar(10, 10)
    assert stream.getvalue().splitlines() == [
        "handeye: detecting 4/10 (2 s, about 4 s left)",
        "handeye: detecting 8/10 (8 s, about 2 s left)",
        "handeye: detecting 10/10 done in 10 s",
    ]


def test_progress_quiet_and_short_steps_print_nothing() -> None:
    stream, clock = io.StringIO(), _Clock()
    quiet = ProgressBar("fitting", stream=stream, clock=clock, enabled=False)
    for done in range(5):
        clock.now += 10.0
        quiet(done, 4)
    short = ProgressBar("fitting", stream=stream, clock=clock)
    short(0, 2)
    short(2, 2)
    assert stream.getvalue() == ""


@pytest.mark.slow
def test_progress_lines_reach_stderr_when_stdout_is_a_pipe(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "HANDEYE_PROGRESS_INTERVAL_S": "0", "PYTHONPATH": str(root / "src")}
    run = [sys.executable, "-m", "handeye"]
    subprocess.run(
        [*run, "-q", "demo", "--n-poses", "8", "--out", str(tmp_path / "d")],
        check=True,
        env=env,
        capture_output=True,
    )
    done = subprocess.run(
        [*run, "evaluate", str(tmp_path / "d"), "--folds", "3", "--solvers", "PARK,bundle"],
        env=env,
        capture_output=True,  # stdout and stderr are pipes, as under `| tee` or in CI
        text=True,
        check=True,
    )
    lines = done.stderr.splitlines()
    assert "handeye: fitting 6/6 done in" in "\n".join(lines)
    assert any(line.startswith("handeye: fitting 1/6 (") for line in lines)
    assert "handeye:" not in done.stdout  # results only on stdout
    quiet = subprocess.run(
        [*run, "-q", "evaluate", str(tmp_path / "d"), "--folds", "3", "--solvers", "PARK"],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert "fitting" not in quiet.stderr


def test_cli_help_starts_without_numpy_opencv_or_scipy() -> None:
    # `handeye --help` must be instant: building the parser loads no heavy library.
    code = (
        "import sys, handeye.cli.main as m; m.build_parser(); "
        "print(sorted(n for n in ('numpy', 'cv2', 'scipy') if n in sys.modules))"
    )
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root / "src")}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"
