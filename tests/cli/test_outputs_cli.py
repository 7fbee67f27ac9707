"""Every subcommand that writes files checks its outputs before any work (STYLE §10).

Each command gets an output it cannot write: a path in /proc (a folder that takes no files),
an existing folder where a file is expected (or a file where a folder is), and a path below an
existing file. It must exit 1 with one `handeye: error: FLAG PATH: cannot write there (...)`
line, print nothing on stdout and leave the file system as it was. Inputs that are missing or
expensive show that the check comes first: a check after loading or simulating would fail
with another message (or take seconds).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.geometry import Pose

PROC = Path("/proc")


def _npz(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    poses = [Pose.from_rotvec(rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(6)]
    path = tmp_path / "inputs" / "calib_samples.npz"
    path.parent.mkdir()
    np.savez(
        path,
        arm_rotations=np.array([p.rotation for p in poses[:3]]),
        arm_translations=np.array([p.translation for p in poses[:3]])[:, :, None],
        tag_rotations=np.array([p.rotation for p in poses[3:]]),
        tag_translations=np.array([p.translation for p in poses[3:]])[:, :, None],
    )
    return path


# name -> (flag shown in the error, output name, argv builder(tmp_path, output))
Argv = Callable[[Path, str], list[str]]
FILE_COMMANDS: dict[str, tuple[str, str, Argv]] = {
    "solve": ("--out", "result.json", lambda t, o: ["solve", str(t / "no-set"), "--out", o]),
    "report": ("--out", "report.html", lambda t, o: ["report", str(t / "no-set"), "--out", o]),
    "export": (
        "--launch-file",
        "tf.launch.py",
        lambda t, o: [
            "export",
            str(t / "no-result.json"),
            "--format",
            "ros-static-tf",
            "--launch-file",
            o,
        ],
    ),
    "target": (
        "--out",
        "board.pdf",
        lambda t, o: [
            "target",
            "chessboard",
            "--cols",
            "9",
            "--rows",
            "6",
            "--square-size-mm",
            "25",
            "--out",
            o,
        ],
    ),
}
FOLDER_COMMANDS: dict[str, tuple[str, str, Argv]] = {
    "import": ("OUT_DIR", "my-set", lambda t, o: ["import", "npz", str(_npz(t)), o]),
    "demo": ("--out", "demo", lambda t, o: ["demo", "--out", o, "--n-poses", "3"]),
    "capture-intrinsics": (
        "--out-dir",
        "shots",
        lambda t, o: [
            "capture-intrinsics",
            "--service-name",
            "camera-calibration",
            "--camera-name",
            "cam",
            "--yes",
            "--out-dir",
            o,
        ],
    ),
}


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _bad_output(kind: str, tmp_path: Path, name: str, *, folder: bool) -> tuple[str, str]:
    """The unwritable output of `kind`, and the reason the message must give."""
    (tmp_path / "taken").mkdir()
    (tmp_path / "plain.txt").write_text("x")
    if kind == "proc":
        if not PROC.is_dir():
            pytest.skip("no /proc on this system")
        return str(PROC / name), "/proc does not accept new files"
    if kind == "wrong-kind":
        if folder:
            return str(tmp_path / "plain.txt"), "it is a file, expected a folder"
        return str(tmp_path / "taken"), "it is a folder; give a file name"
    return str(tmp_path / "plain.txt" / name), f"{tmp_path / 'plain.txt'} is not a folder"


def _check(
    argv: list[str],
    flag: str,
    bad: str,
    reason: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    before = _tree(tmp_path)
    code = cli_main.main(argv)
    out, err = capsys.readouterr()
    assert code == 1
    assert out == ""
    assert err == f"handeye: error: {flag} {bad}: cannot write there ({reason})\n"
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("kind", ["proc", "wrong-kind", "below-a-file"])
@pytest.mark.parametrize("command", sorted(FILE_COMMANDS))
def test_cli_file_outputs_checked_before_work(
    command: str,
    kind: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)  # a stray default output would land here and be seen
    flag, name, argv = FILE_COMMANDS[command]
    bad, reason = _bad_output(kind, tmp_path, name, folder=False)
    _check(argv(tmp_path, bad), flag, bad, reason, tmp_path, capsys)


@pytest.mark.parametrize("kind", ["proc", "wrong-kind", "below-a-file"])
@pytest.mark.parametrize("command", sorted(FOLDER_COMMANDS))
def test_cli_folder_outputs_checked_before_work(
    command: str,
    kind: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    flag, name, argv = FOLDER_COMMANDS[command]
    bad, reason = _bad_output(kind, tmp_path, name, folder=True)
    built = argv(tmp_path, bad)  # builds its inputs first: they are not outputs
    _check(built, flag, bad, reason, tmp_path, capsys)


def test_cli_every_writing_command_is_covered() -> None:
    # A new subcommand with a file output should join the tables above.
    parser = cli_main.build_parser()
    text = parser.format_help()
    listed = set(re.findall(r"^    ([a-z-]+)\s", text, flags=re.MULTILINE))
    no_files = {"evaluate", "verify", "intrinsics", "diagnose", "generate-poses", "touch-test"}
    capture_engine = {"calibrate"}  # checks its own folder (the capture engine)
    assert listed == set(FILE_COMMANDS) | set(FOLDER_COMMANDS) | no_files | capture_engine
