"""Speed: every command on a real data set, `solve` from 50 to 1000 frames, the bundle alone.

Sections (all by default; `--sections commands,scaling,bundle` picks):

- commands: whole-process wall times (start-up included) of every `handeye` command on Tabb
  DS1 (88 images, eye-in-hand), beside the plain OpenCV pipeline on the same images
  (`plain_opencv_pipeline.py`: detect, `calibrateCamera`, `solvePnP`, `calibrateHandEye`, in
  its own process) and the peer `vision-calibration` on the same detections
  (`peer_vision_calibration.py`; it always calibrates the intrinsics, so it is set beside
  `--refine-intrinsics`).
- scaling: `handeye solve DIR` on corner-only data sets of 50 to 1000 frames (simulated,
  9x6 board, 0.5 px + robot 0.2 mm / 0.02 deg), whole process, with each stage's share
  measured in process (prepare: PnP and branch resolution; examine: the doctor; closed forms;
  bundle; assess: diagnostics and verdict).
- bundle: `solve_bundle` alone from a PARK start (the full default: noise estimation,
  outlier screening, robot-model cross-validation, covariance), the same without the
  robot-model selection, and one Levenberg-Marquardt iteration.

Wall-clock medians on the machine that ran it (the load average is printed: other work on the
machine slows the timings). Run: .venv/bin/python benchmarks/bench_speed.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import peer_vision_calibration as peer
from stamp import commit

from handeye.calibration import DEFAULT_OPTIONS
from handeye.calibration import fit as fit_module
from handeye.calibration.assess import assess
from handeye.calibration.doctor import examine
from handeye.calibration.prepare import prepare_dataset
from handeye.data import Dataset, Frame, load_dataset, save_dataset
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers.bundle import BundleOptions, NoiseLevels, _lm, pnp_pose, solve_bundle
from handeye.solvers.bundle import _model as bm
from handeye.solvers.classic import solve_classic

SIZES = (20, 25, 50, 88, 100, 200, 300, 500)
SCALING_SIZES = (50, 100, 200, 500, 1000)
ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("HANDEYE_SHARED_DATA", ROOT.parent / "shared" / "data"))
TABB = DATA / "tabb_rwhec_ds1"
HANDEYE = str(Path(sys.executable).with_name("handeye"))
PYTHON = sys.executable


def _scene(n: int, seed: int) -> object:
    return make_scene(
        SceneConfig(
            n_frames=n,
            pixel_noise_px=0.5,
            robot_trans_noise_m=2e-4,
            robot_rot_noise_rad=float(np.deg2rad(0.02)),
        ),
        rng=np.random.default_rng(seed),
    )


def _inputs(n: int, seed: int) -> dict[str, object]:
    scene: Any = _scene(n, seed)
    cams = [pnp_pose(scene.camera, d) for d in scene.detections]
    start = solve_classic(scene.base_T_flange, cams, setup=scene.setup, method="PARK")
    return {
        "setup": scene.setup,
        "base_T_flange": scene.base_T_flange,
        "observations": scene.detections,
        "camera": scene.camera,
        "init_mount": start.mount,
        "init_target": start.target_pose,
        "camera_T_target": cams,
        "_scene": scene,
    }


def _time(fn: object, repeat: int) -> tuple[float, object]:
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def bundle_section(repeat: int) -> list[str]:
    """The bundle adjustment alone, in process, 20 to 500 frames."""
    rows = []
    for n in SIZES:
        reps = repeat if n <= 100 else max(1, repeat // 2)
        kw = _inputs(n, 1000 + n)
        scene = kw.pop("_scene")
        full_t, full = _time(lambda kw=kw: solve_bundle(**kw), reps)  # type: ignore[arg-type]
        fast_t, fast = _time(
            lambda kw=kw: solve_bundle(options=BundleOptions(select_robot_model=False), **kw),  # type: ignore[arg-type]
            reps,
        )
        data = bm.build_data(scene.setup, scene.base_T_flange, scene.detections, scene.camera)  # type: ignore[attr-defined]
        state = bm.ModelState.from_poses(full.mount, full.target_pose, n)  # type: ignore[attr-defined]
        weights = NoiseLevels(
            pixel_noise_px=0.5, robot_trans_noise_m=2e-4, robot_rot_noise_rad=3.5e-4
        ).weights(1.345)

        def one_iteration(
            data: bm.ModelData = data, state: bm.ModelState = state, weights: object = weights
        ) -> None:
            lin = bm.linearize(data, state)
            neq = _lm.normal_equations(data, state, lin, weights)  # type: ignore[arg-type]
            _lm.solve_step(neq, 1e-4)

        it_t, _ = _time(one_iteration, max(3, reps))
        rows.append(
            (n, n * 54, full_t, full.iterations, fast_t, fast.iterations, it_t)  # type: ignore[attr-defined]
        )
        sys.stderr.write(f"bundle {n} frames: {1e3 * full_t:.0f} ms\n")
    lines = [
        "### The bundle adjustment alone (in process)",
        "",
        f"`solve_bundle` from a PARK start with the PnP poses given; median wall-clock of {repeat} "
        "runs (half as many above 100 frames).",
        "",
        "| frames | corners | full solve (ms) | LM its | without model CV (ms) | LM its | one LM iteration (ms) | full ms / frame |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n, c, full_t, full_it, fast_t, fast_it, it_t in rows:
        lines.append(
            f"| {n} | {c} | {1e3 * full_t:.0f} | {full_it} | {1e3 * fast_t:.0f} | {fast_it} | "
            f"{1e3 * it_t:.2f} | {1e3 * full_t / n:.2f} |"
        )
    sizes = np.array([r[0] for r in rows], dtype=float)
    its = np.array([r[6] for r in rows])
    slope, intercept = np.polyfit(sizes, its, 1)
    lines += [
        "",
        f"One iteration (linearise + normal equations + Schur solve) fits "
        f"{1e3 * intercept:.2f} ms + {1e3 * slope:.3f} ms/frame (linear in frames).",
        "Goals: 20 frames <= 100 ms, 88 frames <= 1 s (full solve with uncertainty).",
        "",
    ]
    return lines


def _process(argv: list[str], repeat: int = 1, before: Any = None) -> float:
    """Median wall time of running `argv` as a new process (start-up included), seconds."""
    times = []
    for _ in range(repeat):
        if before is not None:
            before()
        t0 = time.perf_counter()
        done = subprocess.run(argv, capture_output=True, text=True, check=False)
        times.append(time.perf_counter() - t0)
        if done.returncode != 0:
            msg = f"{' '.join(argv)}: exit {done.returncode}: {done.stderr[-400:]}"
            raise RuntimeError(msg)
    return float(np.median(times))


TABB_PUBLISHED_CAMERA_T_FLANGE = np.array(
    [
        [0.997365, -0.0725279, 0.00171889, 8.98549e-3],
        [0.072544, 0.997283, -0.0128158, 29.718e-3],
        [-0.000784715, 0.0129068, 0.999916, -2.96242e-3],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
"""Tabb's published AA_RPI "hand to camera" Z for DS1 (SOURCE.md there; mm -> m): it maps flange
points into the camera, so it is `camera_T_flange`, the inverse of our mount (as in
docs/estimator.md)."""


def _peer_row(folder: Path) -> tuple[float, float, str, str]:
    """Peer time on our detections; its mount and ours (intrinsics refined) vs the published."""
    from handeye.calibration import CalibrationOptions, calibrate_dataset
    from handeye.solvers.bundle import BundleOptions

    dataset = load_dataset(folder)
    prepared = prepare_dataset(dataset)
    dets = [d for d in prepared.detections if d is not None]
    camera = prepared.camera
    assert camera is not None
    result = peer.solve_on_detections(dataset.setup, prepared.base_T_flange, dets, camera)
    t0 = time.perf_counter()
    ours = calibrate_dataset(
        dataset, CalibrationOptions(bundle=BundleOptions(refine_intrinsics=True))
    )
    ours_s = time.perf_counter() - t0
    from handeye.geometry import Pose

    published = Pose.from_matrix(TABB_PUBLISHED_CAMERA_T_FLANGE).inverse()

    def off(mount: Pose) -> str:
        deg = np.degrees(mount.rotation_angle_to(published))
        return f"{1e3 * mount.translation_distance_to(published):.1f} mm / {deg:.2f} deg"

    theirs = Pose.from_matrix(result["mount"])
    default = calibrate_dataset(dataset)
    refused = next((w for w in ours.warnings if w.startswith("refine_intrinsics:")), None)
    kept = (
        f"refuses the refinement ({refused.split(';')[0].removeprefix('refine_intrinsics: ')})"
        if refused
        else f"moves the principal point to {ours.camera.cx:.0f}, {ours.camera.cy:.0f} px"
    )
    ours_text = f"{off(ours.mount)}: it {kept}; handeye's default {off(default.mount)}"
    return float(result["seconds"]), ours_s, off(theirs), ours_text


def _ratio_text(pairs: list[tuple[float, float]]) -> str:
    ratios = [a / b for a, b in pairs]
    return (
        f"{float(np.median(ratios)):.2f}x (median of {len(pairs)} alternating pairs, each "
        f"{min(ratios):.2f}-{max(ratios):.2f}x)"
    )


def commands_section(repeat: int, work: Path) -> list[str]:
    """Whole-process times of every command on Tabb DS1, the plain pipeline, the peer."""
    folder = work / "tabb"
    result = work / "result.json"

    def clean_import() -> None:
        shutil.rmtree(folder, ignore_errors=True)

    def drop_cache() -> None:
        shutil.rmtree(folder / ".handeye", ignore_errors=True)

    rows: list[tuple[str, float, str]] = []

    def row(label: str, seconds: float, goal: str = "") -> None:
        rows.append((label, seconds, goal))
        sys.stderr.write(f"{label}: {seconds:.2f} s\n")

    row("`handeye --help`", _process([HANDEYE, "--help"], repeat), "<= 0.5 s")
    imp = [HANDEYE, "import", "tabb", str(TABB), str(folder)]
    row("`handeye import tabb SRC DIR`", _process(imp, repeat, clean_import))
    plain_argv = [PYTHON, str(ROOT / "benchmarks" / "plain_opencv_pipeline.py"), str(folder)]
    # The first solve and the plain pipeline alternate, so that both see the same machine load;
    # the ratio is the median of the pairs. Both sides detect on the same number of threads.
    equal: dict[int, list[tuple[float, float]]] = {}
    for workers in (1, 2):
        equal[workers] = [
            (
                _process([HANDEYE, "solve", str(folder), "--workers", str(workers)], 1, drop_cache),
                _process([*plain_argv, "--workers", str(workers)], 1),
            )
            for _ in range(max(5, repeat))
        ]
    pairs = equal[2]
    first = float(np.median([a for a, _ in pairs]))
    plain = float(np.median([b for _, b in equal[1]]))
    row("`handeye solve DIR` (first: detects 88 images)", first, "<= 2x plain OpenCV")
    row(
        "`handeye solve DIR --workers 1` (first, one detection thread)",
        float(np.median([a for a, _ in equal[1]])),
        "<= 2x plain OpenCV on 1 thread",
    )
    row(
        "`handeye solve DIR --out result.json` (detections cached)",
        _process([HANDEYE, "solve", str(folder), "--out", str(result)], repeat),
    )
    row("`handeye diagnose DIR`", _process([HANDEYE, "diagnose", str(folder)], repeat))
    images = sorted(str(p) for p in TABB.glob("image*.png"))
    intrinsics = [HANDEYE, "intrinsics", "--target", "chessboard:8x6:0.0285", *images]
    row(
        "`handeye intrinsics --target chessboard:8x6:0.0285 IMAGES` (88 images)",
        _process(intrinsics, repeat),
    )
    row(
        "`handeye verify result.json DIR` (5 folds on its own set)",
        _process([HANDEYE, "verify", str(result), str(folder)]),
    )
    # evaluate and the plain pipeline alternate too: the ratio is the median of the pairs.
    evaluate_pairs = [
        (_process([HANDEYE, "evaluate", str(folder)]), _process([*plain_argv, "--workers", "2"]))
        for _ in range(3)
    ]
    evaluate_ratio = float(np.median([a / b for a, b in evaluate_pairs]))
    row(
        "`handeye evaluate DIR` (5 folds x 10 candidates)",
        float(np.median([a for a, _ in evaluate_pairs])),
        "<= 8x plain OpenCV",
    )
    row(
        "`handeye report result.json` (from the solved set)",
        _process([HANDEYE, "report", str(result), "--out", str(work / "r1.html")], repeat),
        "<= 3 s",
    )
    row(
        "`handeye report DIR` (solves again, draws every image)",
        _process([HANDEYE, "report", str(folder), "--out", str(work / "r2.html")]),
    )
    for fmt in ("json", "urdf", "ros-static-tf", "viam-frame"):
        seconds = _process([HANDEYE, "export", str(result), "--format", fmt], repeat)
        row(f"`handeye export result.json --format {fmt}`", seconds, "<= 0.5 s")
    row("plain OpenCV pipeline (own process: detect, calibrateCamera, PnP, PARK), 1 thread", plain)
    row(
        "plain OpenCV pipeline, 2 detection threads",
        float(np.median([b for _, b in equal[2]])),
    )
    stages = json.loads(
        subprocess.run(plain_argv, capture_output=True, text=True, check=True).stdout
    )["seconds"]
    lines = [
        "### Every command on Tabb DS1 (whole process, start-up included)",
        "",
        f"88 images 640x480 (`{TABB.name}`), eye-in-hand, 2 detection threads / fold processes "
        f"(`--workers 2`, the default); median of {repeat} runs (of 3 for evaluate, 1 for report DIR).",
        "",
        "| command | seconds | goal |",
        "|---|---:|---|",
        *[f"| {label} | {seconds:.2f} | {goal} |" for label, seconds, goal in rows],
        "",
        f"Plain pipeline stages (one thread): detect {stages['detect']:.2f} s, calibrateCamera "
        f"{stages['calibrate_camera']:.2f} s, PnP + calibrateHandEye {stages['hand_eye']:.2f} s. "
        f"`handeye solve` (first run) / plain at equal threads: {_ratio_text(equal[1])} on one "
        f"detection thread each, {_ratio_text(equal[2])} on two each; "
        "it also calibrates the "
        "intrinsics, resolves PnP branches, runs the doctor, seven closed forms, the bundle "
        "adjustment with its robot-model cross-validation, and every diagnostic. "
        f"`handeye evaluate` / plain = {evaluate_ratio:.2f}x (median of {len(evaluate_pairs)} "
        f"alternating pairs, each {min(a / b for a, b in evaluate_pairs):.2f}-"
        f"{max(a / b for a, b in evaluate_pairs):.2f}x; evaluate fits 50 folds in 2 processes, "
        "the plain pipeline detects on 2 threads).",
    ]
    if peer.available():
        peer_s, ours_s, peer_off, ours_off = _peer_row(folder)
        lines += [
            "",
            f"Peer `vision-calibration` {peer.version()} (`run_single_cam_handeye`, intrinsics "
            f"always calibrated, per-view robot corrections) on the same detections: "
            f"{peer_s:.2f} s for its call alone; handeye's bundle with `--refine-intrinsics` "
            f"on the same set, in process, detections cached: {ours_s:.2f} s. Mount against "
            f"Tabb's published AA_RPI solution: peer {peer_off}; handeye with "
            f"`--refine-intrinsics` {ours_off}. The stations differ by small rotations, so the "
            "principal point trades against the mount's rotation through the robot chain "
            "(refined freely, cx moves 108 px and the mount 6 deg).",
        ]
    else:
        lines += ["", "Peer `vision-calibration` not installed: no peer row."]
    return [*lines, ""]


def _corner_set(n: int, folder: Path) -> Path:
    scene: Any = _scene(n, 2000 + n)
    from handeye.targets import Chessboard

    config = scene.config
    frames = tuple(
        Frame(base_T_flange=g, corners=d, name=f"f{i:04d}")
        for i, (g, d) in enumerate(zip(scene.base_T_flange, scene.detections, strict=True))
    )
    dataset = Dataset(
        setup=scene.setup,
        target=Chessboard((config.board_cols, config.board_rows), config.square_size_m),
        camera=scene.camera,
        frames=frames,
    )
    folder.mkdir(parents=True, exist_ok=True)
    save_dataset(dataset, folder)
    return folder


def _stages(folder: Path) -> dict[str, float]:
    """Seconds of each stage of `calibrate_dataset`, in process."""
    dataset = load_dataset(folder)
    t0 = time.perf_counter()
    prepared = prepare_dataset(dataset)
    t1 = time.perf_counter()
    examination = examine(prepared)
    t2 = time.perf_counter()
    fit_module._closed_forms(examination.prepared, DEFAULT_OPTIONS)
    t3 = time.perf_counter()
    fit = fit_module.fit_prepared(examination.prepared, DEFAULT_OPTIONS)
    t4 = time.perf_counter()
    assess(examination.prepared, fit, examination)
    t5 = time.perf_counter()
    # fit_prepared runs the closed forms again before the bundle: the bundle is the rest.
    return {
        "prepare": t1 - t0,
        "examine": t2 - t1,
        "closed forms": t3 - t2,
        "bundle": (t4 - t3) - (t3 - t2),
        "assess": t5 - t4,
    }


def scaling_section(sizes: tuple[int, ...], repeat: int, work: Path) -> list[str]:
    """`handeye solve` on corner-only sets of growing size, whole process and by stage."""
    rows = []
    for n in sizes:
        folder = _corner_set(n, work / f"corners{n}")
        whole = _process([HANDEYE, "solve", str(folder)], repeat if n <= 200 else 1)
        stages = _stages(folder)
        rows.append((n, whole, stages))
        sys.stderr.write(f"solve {n} corner-only frames: {whole:.2f} s\n")
    names = list(rows[0][2])
    lines = [
        "### `handeye solve` on 50 to 1000 corner-only frames",
        "",
        "Simulated eye-in-hand sets (9x6 board, 54 corners per frame, 0.5 px + robot 0.2 mm / "
        "0.02 deg). Whole process (start-up included) and each stage's share of the in-process "
        "run.",
        "",
        "| frames | whole process (s) | ms / frame | " + " | ".join(names) + " |",
        "|---|---:|---:|" + "---:|" * len(names),
    ]
    for n, whole, stages in rows:
        total = sum(stages.values())
        shares = " | ".join(f"{100 * stages[k] / total:.0f} %" for k in names)
        lines.append(f"| {n} | {whole:.2f} | {1e3 * whole / n:.1f} | {shares} |")
    by_n = {n: whole for n, whole, _ in rows}
    if 100 in by_n and 1000 in by_n:
        lines += [
            "",
            f"1000 frames cost {by_n[1000] / by_n[100]:.1f}x 100 frames (goal <= 12x) and "
            f"{by_n[1000]:.1f} s (goal < 30 s). The closed forms start the bundle from at most "
            "100 evenly spread frames (OpenCV's hand-eye methods use every pair of frames: "
            "40 s for the seven at 1000 frames on all of them).",
        ]
    return [*lines, ""]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sections", default="commands,scaling,bundle")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "bench_speed.md"))
    args = parser.parse_args(argv)
    sections = [s.strip() for s in args.sections.split(",") if s.strip()]
    body: list[str] = []
    with tempfile.TemporaryDirectory(prefix="bench_speed_") as tmp:
        work = Path(tmp)
        if "commands" in sections:
            body += commands_section(args.repeat, work)
        if "scaling" in sections:
            body += scaling_section(SCALING_SIZES, args.repeat, work)
        if "bundle" in sections:
            body += bundle_section(max(args.repeat, 5))
    cmd = (
        "python benchmarks/bench_speed.py"
        + (f" --repeat {args.repeat}" if args.repeat != 3 else "")
        + (f" --sections {args.sections}" if args.sections != "commands,scaling,bundle" else "")
    )
    head = [
        "## bench_speed",
        "",
        f"Command: `{cmd}` at commit {commit()}; {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, numpy {np.__version__}, load average at the end "
        f"{os.getloadavg()[0]:.1f} (other work on the machine slows the timings).",
        "",
    ]
    text = "\n".join(head + body)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
