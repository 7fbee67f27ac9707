"""The doctor on the mistakes users make: every mistake named, no clean set FAILed.

Run: .venv/bin/python benchmarks/bench_doctor.py [--clean-seeds N]
Writes benchmarks/results/bench_doctor.md.

Clean sets: the simulated demo cell at seeds 0, 1, 2 (rendered images, UR5e with DH error),
Tabb DS1 (88 real images, eye-in-hand), the industrial_calibration ChArUco set (16 real
images, eye-to-hand) and the ETH ASL real arm's pose streams (tracker poses, no images), plus
corner-level cells of two generators written apart from the doctor
(`independent_scenes.py`, seeds from 13000: no test uses them, and the doctor was not
fixed on them). Each mistake is made on a copy of each set's dataset.json, which is then
solved as a user would: `handeye solve SET --json` (in-process, default solver), recording the
exit status, the verdict level and the diagnosis codes. A mistake counts as detected when the
expected code is among them (and the exit status is 3 for FAIL codes). Finally N more clean
demo cells (seeds 100..) and the clean sets themselves must get no FAIL.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import independent_scenes
import numpy as np
from scipy.spatial.transform import Rotation
from stamp import commit

from handeye.cli.main import main as cli_main

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_doctor.md"
DATA = ROOT.parent / "shared" / "data"

Doc = dict[str, Any]


def _frames_poses(doc: Doc, change: Callable[[np.ndarray], np.ndarray]) -> Doc:
    out = copy.deepcopy(doc)
    for frame in out["frames"]:
        frame["base_T_flange"] = change(np.asarray(frame["base_T_flange"])).tolist()
    return out


def _transposed(m: np.ndarray) -> np.ndarray:
    out = m.copy()
    out[:3, :3] = m[:3, :3].T
    return out


def _requat(m: np.ndarray) -> np.ndarray:
    out = m.copy()
    q = Rotation.from_matrix(m[:3, :3]).as_quat()  # x, y, z, w read as w, x, y, z
    out[:3, :3] = Rotation.from_quat(np.roll(q, 1)).as_matrix()
    return out


def _scaled(m: np.ndarray, factor: float) -> np.ndarray:
    out = m.copy()
    out[:3, 3] *= factor
    return out


def _square_25_for_30(doc: Doc) -> Doc | None:
    if not doc.get("target"):
        return None  # pose-only: no target size to get wrong
    out = copy.deepcopy(doc)
    target = out["target"]
    for key in ("square_size_m", "marker_size_m", "tag_size_m", "tag_spacing_m"):
        if key in target:
            target[key] *= 25.0 / 30.0
    return out


def _shifted(doc: Doc) -> Doc:
    out = copy.deepcopy(doc)
    frames = out["frames"]
    payload = [{k: f[k] for k in ("image", "corners", "camera_T_target") if k in f} for f in frames]
    for frame, new in zip(frames[:-1], payload[1:], strict=True):
        for k in ("image", "corners", "camera_T_target"):
            frame.pop(k, None)
        frame.update(new)
    out["frames"] = frames[:-1]
    return out


def _doubled(doc: Doc) -> Doc:
    out = copy.deepcopy(doc)
    out["frames"] = out["frames"] + copy.deepcopy(out["frames"])
    return out


def _other_setup(doc: Doc) -> Doc:
    out = copy.deepcopy(doc)
    out["setup"] = "eye-to-hand" if doc["setup"] == "eye-in-hand" else "eye-in-hand"
    return out


def _smaller_board(doc: Doc) -> Doc | None:
    if (doc.get("target") or {}).get("type") != "chessboard":
        return None
    out = copy.deepcopy(doc)
    cols, rows = out["target"]["inner_corners"]
    out["target"]["inner_corners"] = [cols - 1, rows - 1]
    return out


def _one_column_short(doc: Doc) -> Doc | None:
    if (doc.get("target") or {}).get("type") != "chessboard":
        return None
    out = copy.deepcopy(doc)
    out["target"]["inner_corners"][0] -= 1  # the given board is then a part of the printed one
    return out


def _charuco(doc: Doc, change: Callable[[dict[str, Any]], None]) -> Doc | None:
    if (doc.get("target") or {}).get("type") != "charuco":
        return None
    out = copy.deepcopy(doc)
    change(out["target"])
    return out


def _squares_swapped(target: dict[str, Any]) -> None:
    target["squares"] = target["squares"][::-1]


def _other_dictionary(target: dict[str, Any]) -> None:
    target["dictionary"] = "DICT_4X4_1000" if "4X4" not in target["dictionary"] else "DICT_5X5_1000"


def _euler_mixed(m: np.ndarray) -> np.ndarray:
    """Rotations written as extrinsic x-y-z angles and read back as intrinsic X-Y-Z ones."""
    out = m.copy()
    angles = Rotation.from_matrix(m[:3, :3]).as_euler("xyz")
    out[:3, :3] = Rotation.from_euler("XYZ", angles).as_matrix()
    return out


def _tracker_inverted(doc: Doc) -> Doc | None:
    """Pose-only frames' tracker poses given as target_T_camera."""
    if not any("camera_T_target" in f for f in doc["frames"]):
        return None
    out = copy.deepcopy(doc)
    for frame in out["frames"]:
        if "camera_T_target" in frame:
            frame["camera_T_target"] = np.linalg.inv(np.asarray(frame["camera_T_target"])).tolist()
    return out


def _poses_shuffled(doc: Doc) -> Doc:
    """The robot poses paired with the images at random (a fixed permutation, no shift)."""
    out = copy.deepcopy(doc)
    poses = [f["base_T_flange"] for f in out["frames"]]
    order = np.random.default_rng(0).permutation(len(poses))
    for frame, k in zip(out["frames"], order, strict=True):
        frame["base_T_flange"] = poses[k]
    return out


MISTAKES: list[tuple[str, str, Callable[[Doc], Doc | None]]] = [
    ("square size 25 mm for a 30 mm board", "target_scale", _square_25_for_30),
    (
        "robot poses inverted (flange_T_base)",
        "poses_inverted",
        lambda d: _frames_poses(d, np.linalg.inv),
    ),
    ("solved as the other setup", "setup_swapped", _other_setup),
    ("rotations transposed", "rotation_transposed", lambda d: _frames_poses(d, _transposed)),
    ("quaternion read w-last as w-first", "quaternion_order", lambda d: _frames_poses(d, _requat)),
    (
        "robot translations in mm as metres",
        "units_mm_as_m",
        lambda d: _frames_poses(d, lambda m: _scaled(m, 1000.0)),
    ),
    (
        "robot translations in m where mm expected",
        "units_m_as_mm",
        lambda d: _frames_poses(d, lambda m: _scaled(m, 0.001)),
    ),
    ("images paired with the next pose", "pairing_shifted", _shifted),
    ("every frame twice", "duplicate_frames", _doubled),
    ("chessboard one corner smaller each way", "pattern_size", _smaller_board),
    ("chessboard one column short", "pattern_size", _one_column_short),
    ("robot poses paired with the images at random", "unexplained_fit", _poses_shuffled),
    (
        "robot rotations from Euler angles in the other convention (x-y-z read as X-Y-Z)",
        "unexplained_fit",
        lambda d: _frames_poses(d, _euler_mixed),
    ),
    (
        "ChArUco squares given the other way round",
        "pattern_size",
        lambda d: _charuco(d, _squares_swapped),
    ),
    ("tracker poses inverted (target_T_camera)", "camera_poses_inverted", _tracker_inverted),
    (
        "ChArUco with another dictionary",
        "target_dictionary",
        lambda d: _charuco(d, _other_dictionary),
    ),
]

FAIL_CODES = {code for _, code, _ in MISTAKES} - {"duplicate_frames"}

ETH_FILES = ("base_link_sr300_hinge", "target_ir")
"""The ETH ASL real arm's robot and tracker streams."""

INDEPENDENT_SEED0 = 15000
"""First seed of the independent cells. No test uses seeds from here, and no change to the doctor
was made after its first run on them. Seeds 7000-7004, 9000-9004, 11000-11004 and 13000-13004,
where its misses on these generators were found and fixed, are development seeds now."""


def _solve(folder: Path) -> tuple[int, str, list[str], float, list[str]]:
    """Exit status, verdict level, diagnosis codes, wall time and the codes found at FAIL."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli_main(["-q", "solve", str(folder), "--json"])
    elapsed = time.perf_counter() - t0
    try:
        doc = json.loads(out.getvalue())
    except json.JSONDecodeError:  # no document at all: read the diagnosis lines on stderr
        found = [
            line.split()[1:3]
            for line in err.getvalue().splitlines()
            if line.startswith(("handeye: FAIL ", "handeye: CHECK "))
        ]
        codes = [c.rstrip(":") for _, c in found]
        fails = [c.rstrip(":") for lv, c in found if lv == "FAIL"]
        return code, "FAIL" if code == 3 else "ERROR", codes, elapsed, fails
    diagnosis = doc.get("diagnosis") or []
    return (
        code,
        doc["verdict"]["level"],
        [d["code"] for d in diagnosis],
        elapsed,
        [d["code"] for d in diagnosis if d.get("level") == "FAIL"],
    )


def _with_doc(source: Path, doc: Doc, work: Path) -> Path:
    folder = work / "set"
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(source, folder)
    (folder / "dataset.json").write_text(json.dumps(doc), encoding="utf-8")
    return folder


def clean_sets(work: Path) -> dict[str, Path]:
    sets: dict[str, Path] = {}
    for seed in (0, 1, 2):
        out = work / f"demo{seed}"
        with contextlib.redirect_stdout(io.StringIO()):
            cli_main(["-q", "demo", "--seed", str(seed), "--out", str(out)])
        sets[f"demo seed {seed}"] = out
    for name, kind, source in (
        ("Tabb DS1", "tabb", DATA / "tabb_rwhec_ds1"),
        (
            "industrial ChArUco (eye-to-hand)",
            "industrial-calibration",
            DATA / "industrial_calibration_charuco_eye_to_hand",
        ),
    ):
        if source.is_dir():
            out = work / kind
            with contextlib.redirect_stdout(io.StringIO()):
                cli_main(["-q", "import", kind, str(source), str(out), "--copy-images"])
            sets[name] = out
    eth = DATA / "eth_asl_streams" / "robot_arm_real"
    if eth.is_dir():
        out = work / "eth"
        robot, camera = (eth / f"robot_arm_complete_bag_color_and_ir_{n}.csv" for n in ETH_FILES)
        with contextlib.redirect_stdout(io.StringIO()):
            cli_main(["-q", "import", "streams", str(robot), str(camera), str(out)])
        sets["ETH ASL real arm (pose-only streams)"] = out
    return sets


EDGE_CASES: list[tuple[str, list[str], Callable[[Path], None]]] = [
    (
        "generate-poses workspace bounds in metres",
        ["generate-poses", "--bounds", "0.2,0.6,-0.3,0.3,0.2,0.5", "--look-at", "0.4,0,0"],
        lambda work: None,
    ),
    (
        "diagnose Viam poses in metres",
        ["diagnose", "POSES"],
        lambda work: (work / "poses.json").write_text(
            json.dumps(
                [
                    {"x": 0.4 + 0.01 * k, "y": 0.1, "z": 0.3, "o_z": 1, "theta": 15 * k}
                    for k in range(5)
                ]
            )
        ),
    ),
]


def independent_cells(work: Path, seeds: range) -> dict[str, tuple[str, Path]]:
    """Clean corner-level cells of the two generators the doctor was not written against."""
    cells: dict[str, tuple[str, Path]] = {}
    for generator in independent_scenes.GENERATORS:
        for setup in ("eye_in_hand", "eye_to_hand"):
            for seed in seeds:
                folder = work / f"{generator}-{setup}-{seed}"
                independent_scenes.write(folder, independent_scenes.scene(generator, seed, setup))
                cells[f"{generator} {setup.replace('_', '-')} seed {seed}"] = (
                    f"{generator} {setup.replace('_', '-')}",
                    folder,
                )
    return cells


def _judge(folder: Path, doc: Doc, expected: str, work: Path) -> tuple[bool, str, str]:
    """Solve the mistaken copy: (named with no wrong FAIL code, cell text, miss text)."""
    code, level, codes, t, fails = _solve(_with_doc(folder, doc, work))
    wrong = [c for c in fails if c != expected]
    ok = expected in codes and not wrong and (code == 3) == (expected in FAIL_CODES)
    return ok, f"{'yes' if ok else 'NO'} ({level}, exit {code}, {t:.1f} s)", f"{codes} exit {code}"


def independent_rows(work: Path, seeds: range) -> tuple[list[str], list[str], list[str]]:
    """Per mistake, how many cells of each generator and setup named it; clean verdicts."""
    cells = independent_cells(work, seeds)
    groups = list(dict.fromkeys(group for group, _ in cells.values()))
    misses: list[str] = []
    clean: dict[str, list[str]] = {g: [] for g in groups}
    for name, (group, folder) in cells.items():
        _, level, codes, _, _ = _solve(folder)
        clean[group].append(level)
        if level == "FAIL":
            misses.append(f"false FAIL on clean {name}: {codes}")
    rows = []
    for label, expected, make in MISTAKES:
        named = {g: [0, 0] for g in groups}
        for name, (group, folder) in cells.items():
            mutated = make(json.loads((folder / "dataset.json").read_text(encoding="utf-8")))
            if mutated is None:
                continue
            ok, _, miss = _judge(folder, mutated, expected, work)
            named[group][0] += ok
            named[group][1] += 1
            if not ok:
                misses.append(f"{label} on {name}: got {miss}")
        if any(n for _, n in named.values()):
            rows.append(
                f"| {label} | `{expected}` | "
                + " | ".join(f"{k}/{n}" if n else "n/a" for k, n in named.values())
                + " |"
            )
    header = ["| mistake | code | " + " | ".join(groups) + " |", "|---|---|" + "---|" * len(groups)]
    verdicts = [
        f"| {g} | {len(v)} | "
        + ", ".join(f"{lv} {v.count(lv)}" for lv in ("GOOD", "CHECK", "FAIL") if v.count(lv))
        + " |"
        for g, v in clean.items()
    ]
    return [*header, *rows], verdicts, misses


def _edge_rows(work: Path) -> tuple[list[str], list[str]]:
    rows, misses = [], []
    for label, argv, prepare in EDGE_CASES:
        prepare(work)
        argv = [str(work / "poses.json") if a == "POSES" else a for a in argv]
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            code = cli_main(["-q", *argv])
        ok = code == 3 and "units_m_as_mm" in err.getvalue()
        rows.append(f"| {label} | `units_m_as_mm` | {'yes' if ok else 'NO'} (exit {code}) |")
        if not ok:
            misses.append(f"{label}: exit {code}")
    return rows, misses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--clean-seeds", type=int, default=20)
    parser.add_argument(
        "--independent-seeds", type=int, default=5, help="cells per generator and setup"
    )
    parser.add_argument(
        "--independent-seed0",
        type=int,
        default=INDEPENDENT_SEED0,
        help="first seed of the independent cells (default: the table's fresh seeds)",
    )
    args = parser.parse_args()
    seeds = range(args.independent_seed0, args.independent_seed0 + args.independent_seeds)
    rows: list[str] = []
    misses: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        sets = clean_sets(work)
        clean_rows = []
        for name, folder in sets.items():
            code, level, codes, t, _ = _solve(folder)
            clean_rows.append(
                f"| {name} | {code} | {level} | {', '.join(codes) or '-'} | {t:.1f} |"
            )
            if level == "FAIL":
                misses.append(f"false FAIL on clean {name}")
        for label, expected, make in MISTAKES:
            cells = []
            for name, folder in sets.items():
                doc = json.loads((folder / "dataset.json").read_text(encoding="utf-8"))
                mutated = make(doc)
                if mutated is None:
                    cells.append("n/a")
                    continue
                ok, cell, miss = _judge(folder, mutated, expected, work)
                cells.append(cell)
                if not ok:
                    misses.append(f"{label} on {name}: got {miss}")
            rows.append(f"| {label} | `{expected}` | " + " | ".join(cells) + " |")
        extra = []
        for seed in range(100, 100 + args.clean_seeds):
            out = work / f"clean{seed}"
            setup = "eye-in-hand" if seed % 2 == 0 else "eye-to-hand"
            with contextlib.redirect_stdout(io.StringIO()):
                cli_main(["-q", "demo", "--seed", str(seed), "--setup", setup, "--out", str(out)])
            code, level, codes, _, _ = _solve(out)
            extra.append(level)
            if level == "FAIL":
                misses.append(f"false FAIL on clean demo seed {seed} ({setup}): {codes}")
            shutil.rmtree(out)
        independent, independent_clean, independent_misses = independent_rows(work, seeds)
        misses.extend(independent_misses)
        edge_rows, edge_misses = _edge_rows(work)
        misses.extend(edge_misses)
    names = list(sets)
    lines = [
        "## bench_doctor: the doctor on users' mistakes",
        "",
        f"Command: `.venv/bin/python benchmarks/bench_doctor.py --clean-seeds {args.clean_seeds}"
        f" --independent-seeds {args.independent_seeds}`"
        f" at commit {commit()}",
        "",
        "Each mistake is made on each clean set's dataset.json and solved with `handeye solve "
        "SET --json` (default solver). A cell reads: named with the right code and no other FAIL "
        "code (and exit 3 for a FAIL code), the verdict level, the exit status, the wall time of "
        "the solve.",
        "",
        "| mistake | code | " + " | ".join(names) + " |",
        "|---|---|" + "---|" * len(names),
        *rows,
        "",
        f"On corner-level cells of two generators written apart from the doctor and never "
        f"tuned on (`benchmarks/independent_scenes.py`: `sphere`, views on a spherical cap "
        f"with random lenses, boards and noise; `arm`, joint-space poses of another 6-axis arm "
        f"with a systematic DH error, wide lenses, every fourth cell a low-motion one near the "
        f"thresholds), seeds {seeds.start}-{seeds.stop - 1} (no test uses them): cells named "
        f"with the right code and no other FAIL code, of those the mistake applies to.",
        "",
        *independent,
        "",
        "The same cells as generated (clean):",
        "",
        "| generator, setup | cells | verdicts |",
        "|---|---|---|",
        *independent_clean,
        "",
        "Units at the millimetre edges (the commands that take Viam's mm):",
        "",
        "| mistake | code | named (exit) |",
        "|---|---|---|",
        *edge_rows,
        "",
        "Clean sets as given:",
        "",
        "| set | exit | verdict | diagnosis | time (s) |",
        "|---|---|---|---|---|",
        *clean_rows,
        "",
        f"{len(extra)} more clean simulated cells (demo seeds 100-{99 + len(extra)}, alternating "
        f"eye-in-hand / eye-to-hand, rendered images, DH error): verdicts "
        + ", ".join(
            f"{lv} {extra.count(lv)}" for lv in ("GOOD", "CHECK", "FAIL") if extra.count(lv)
        )
        + ".",
        "",
        "Missed or false: " + ("; ".join(misses) if misses else "none."),
        "",
    ]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("\n".join(lines), encoding="utf-8")
    sys.stdout.write("\n".join(lines))


if __name__ == "__main__":
    main()
