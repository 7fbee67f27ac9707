"""Honesty of the reported uncertainty on image-level simulated cells (systematic robot error).

Run: .venv/bin/python benchmarks/bench_honesty.py [--seeds N] [--setups eye-in-hand,eye-to-hand]
Writes benchmarks/results/bench_honesty.md.

Each scene is the `handeye demo` cell (`SimBackend`: UR5e with a fixed DH error, repeatability
noise, rendered images with realistic noise, 20 random-plan poses) captured through the
session loop into a temporary folder, loaded, detected (`prepare_dataset`) and solved with every
solver (`calibrate_prepared`). Per solver and setup the table gives the RMS error against the
true mount and the RMS reported 1-sigma (root sum of the per-axis std devs, the demo's
convention), their ratio (honest: about 1), the rate of frames rejected by the bundle (no frame
is an outlier in these scenes: every rejection is false) and how often the bundle's rotation
/ translation error exceeds the best closed form's by more than `MARGIN`.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from stamp import commit

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_honesty.md"
N_POSES = 20
MARGIN = 1.25
"""Bundle counts as worse than the best closed form when its error exceeds this multiple."""
MARGIN_ABS_RAD = np.deg2rad(0.005)
MARGIN_ABS_M = 0.05e-3
"""... and the excess is above these floors (rad, m)."""


def capture(setup_name: str, seed: int, folder: Path) -> tuple[Any, Any]:
    """Capture one demo cell into `folder`; return (prepared frames, true mount)."""
    from handeye.calibration.prepare import prepare_dataset
    from handeye.choices import Setup
    from handeye.cli.calibrate import ATTEMPTS_PER_POSE
    from handeye.data import load_dataset
    from handeye.session import start_capture
    from handeye.sim.backend import PlanKind, SimBackend, SimSettings

    backend = SimBackend(
        SimSettings(setup=Setup.parse(setup_name), robot="ur5e", seed=seed, plan=PlanKind.RANDOM)
    )
    max_attempts = ATTEMPTS_PER_POSE * N_POSES
    start_capture(backend, folder, n_poses=N_POSES, max_attempts=max_attempts, meta={"demo": True})
    prepared = prepare_dataset(load_dataset(folder))
    return prepared, backend.scene.mount


def errors(mount: Any, truth: Any) -> tuple[float, float]:
    return float(mount.rotation_angle_to(truth)), float(mount.translation_distance_to(truth))


def rss(values: Any) -> float:
    return float(np.sqrt(np.sum(np.square(np.asarray(values, dtype=np.float64)))))


def solve_scene(prepared: Any, truth: Any) -> dict[str, Any]:
    """Every solver on one scene: errors, reported sigmas, rejections, timing."""
    from handeye.calibration import CalibrationOptions, Solver, calibrate_prepared
    from handeye.errors import HandEyeError

    out: dict[str, Any] = {}
    best_closed = (np.inf, np.inf)
    for solver in Solver:
        start = time.perf_counter()
        try:
            cal = calibrate_prepared(prepared, CalibrationOptions(solver=solver))
        except HandEyeError as err:
            out[solver.value] = {"failed": str(err)}
            continue
        elapsed = time.perf_counter() - start
        row: dict[str, Any] = {"err": errors(cal.mount, truth), "time": elapsed}
        if cal.covariance is not None:
            row["sigma"] = (rss(cal.std_rotation_rad), rss(cal.std_translation_m))
        if solver is Solver.BUNDLE:
            ref = cal.refinement
            row["rejected"] = len(ref.rejected_frames)
            row["frames"] = len(ref.frames)
            row["model"] = ref.robot_model.value
        if solver is Solver.OPENCV:
            for outcome in cal.comparison.outcomes:
                if outcome.result is not None and not outcome.failed:
                    e = errors(outcome.result.mount, truth)
                    best_closed = (min(best_closed[0], e[0]), min(best_closed[1], e[1]))
        out[solver.value] = row
    out["best_closed"] = best_closed
    return out


def summarise(rows: list[dict[str, Any]], solver: str) -> dict[str, float]:
    ok = [r[solver] for r in rows if "err" in r.get(solver, {})]
    err = np.array([r["err"] for r in ok])
    res = {
        "n": float(len(ok)),
        "rms_rot": float(np.sqrt(np.mean(err[:, 0] ** 2))),
        "rms_trans": float(np.sqrt(np.mean(err[:, 1] ** 2))),
    }
    if ok and "sigma" in ok[0]:
        sig = np.array([r["sigma"] for r in ok])
        res["sig_rot"] = float(np.sqrt(np.mean(sig[:, 0] ** 2)))
        res["sig_trans"] = float(np.sqrt(np.mean(sig[:, 1] ** 2)))
        # Per-scene normalised errors: their RMS is 1 for an honest error bar.
        res["z_rot"] = float(np.sqrt(np.mean((err[:, 0] / sig[:, 0]) ** 2)))
        res["z_trans"] = float(np.sqrt(np.mean((err[:, 1] / sig[:, 1]) ** 2)))
    return res


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=30, help="scenes per setup (default 30)")
    parser.add_argument("--setups", default="eye-in-hand,eye-to-hand")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    started = time.perf_counter()
    setups = [s for s in args.setups.split(",") if s]
    lines: list[str] = []
    for setup_name in setups:
        rows: list[dict[str, Any]] = []
        for seed in range(args.seeds):
            with tempfile.TemporaryDirectory() as tmp:
                prepared, truth = capture(setup_name, seed, Path(tmp) / "set")
                row = solve_scene(prepared, truth)
            row["seed"] = seed
            rows.append(row)
            b = row["bundle"]
            if "err" in b:
                print(
                    f"{setup_name} seed {seed}: bundle {np.rad2deg(b['err'][0]):.4f} deg "
                    f"{1e3 * b['err'][1]:.3f} mm, sigma {np.rad2deg(b['sigma'][0]):.4f} deg "
                    f"{1e3 * b['sigma'][1]:.3f} mm, rejected {b['rejected']}, model {b['model']}, "
                    f"best closed {np.rad2deg(row['best_closed'][0]):.4f} deg "
                    f"{1e3 * row['best_closed'][1]:.3f} mm, {1e3 * b['time']:.0f} ms",
                    file=sys.stderr,
                )
        lines.append(f"## {setup_name} ({len(rows)} scenes)")
        lines.append("")
        lines.append(
            "| solver | RMS err rot (deg) | RMS 1-sigma rot (deg) | RMS z rot | RMS err trans "
            "(mm) | RMS 1-sigma trans (mm) | RMS z trans |"
        )
        lines.append("|---|---|---|---|---|---|---|")
        for solver in ("bundle", "hybrid", "opencv", "robot-world"):
            s = summarise(rows, solver)
            if "sig_rot" in s:
                lines.append(
                    f"| {solver} | {np.rad2deg(s['rms_rot']):.4f} | {np.rad2deg(s['sig_rot']):.4f}"
                    f" | {s['z_rot']:.2f} | {1e3 * s['rms_trans']:.3f} | "
                    f"{1e3 * s['sig_trans']:.3f} | {s['z_trans']:.2f} |"
                )
            else:
                lines.append(
                    f"| {solver} | {np.rad2deg(s['rms_rot']):.4f} | - | - | "
                    f"{1e3 * s['rms_trans']:.3f} | - | - |"
                )
        bc = np.array([r["best_closed"] for r in rows])
        lines.append(
            f"| best closed form (oracle, per scene) | {np.rad2deg(np.sqrt(np.mean(bc[:, 0] ** 2))):.4f}"
            f" | - | - | {1e3 * np.sqrt(np.mean(bc[:, 1] ** 2)):.3f} | - | - |"
        )
        lines.append("")
        ok = [r for r in rows if "err" in r["bundle"]]
        rejected = sum(r["bundle"]["rejected"] for r in ok)
        frames = sum(r["bundle"]["frames"] for r in ok)
        scenes_rej = sum(1 for r in ok if r["bundle"]["rejected"] > 0)
        worse_rot = [
            r["seed"]
            for r in ok
            if r["bundle"]["err"][0] > MARGIN * r["best_closed"][0]
            and r["bundle"]["err"][0] - r["best_closed"][0] > MARGIN_ABS_RAD
        ]
        worse_trans = [
            r["seed"]
            for r in ok
            if r["bundle"]["err"][1] > MARGIN * r["best_closed"][1]
            and r["bundle"]["err"][1] - r["best_closed"][1] > MARGIN_ABS_M
        ]
        models: dict[str, int] = {}
        for r in ok:
            models[r["bundle"]["model"]] = models.get(r["bundle"]["model"], 0) + 1
        times = [r["bundle"]["time"] for r in ok]
        lines.append(
            f"- bundle false frame rejections: {rejected}/{frames} frames "
            f"({100 * rejected / max(frames, 1):.1f} %), in {scenes_rej}/{len(ok)} scenes"
        )
        lines.append(
            f"- bundle worse than the best closed form by > x{MARGIN:g} (and > "
            f"{np.rad2deg(MARGIN_ABS_RAD):g} deg / {1e3 * MARGIN_ABS_M:g} mm): rotation in "
            f"{len(worse_rot)} scenes {worse_rot}, translation in {len(worse_trans)} "
            f"scenes {worse_trans}"
        )
        lines.append(
            "- robot models chosen: " + ", ".join(f"{k} {v}" for k, v in sorted(models.items()))
        )
        lines.append(
            f"- bundle calibrate_prepared time: median {1e3 * float(np.median(times)):.0f} ms"
        )
        lines.append("")
    wall = time.perf_counter() - started
    cmd = (
        f".venv/bin/python benchmarks/bench_honesty.py --seeds {args.seeds} --setups {args.setups}"
    )
    text = "\n".join(
        [
            "# bench_honesty: reported uncertainty vs actual error on simulated cells",
            "",
            f"Command: `{cmd}` at commit {commit()} (wall {wall:.0f} s; {platform.machine()}, {os.cpu_count()} CPUs, "
            f"Python {platform.python_version()})",
            "",
            "Scenes: the `handeye demo` cell (UR5e, fixed DH error ~0.1-0.5 mm plus repeatability, "
            f"rendered images with realistic noise, {N_POSES} random-plan poses), seeds 0.."
            f"{args.seeds - 1}. No frame is an outlier. 1-sigma: root sum of the per-axis std "
            "devs; z: per-scene error / 1-sigma (RMS z about 1 = honest, >1 = overconfident).",
            "",
            *lines,
        ]
    )
    print(text)
    if not args.no_write:
        RESULTS.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
