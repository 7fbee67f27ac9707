"""Error bars from robot poses alone: the arm named (joints by inverse kinematics) or not named.

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_pose_only.py [--seeds N] [--workers W]

Issue 20's scenes: arms with a DH error, the controller reporting the nominal forward kinematics
of its joint readings, and no `joints_rad` in the data. Each scene is solved three ways, with the
same detections:

- `recorded`: the joints given (the reference: kinematic calibration as it runs today);
- `named`: the arm named (`robot` model or DH table) and no joints: handeye recovers them by the
  nominal inverse kinematics and chooses the configuration branch by held-out corners;
- `not named`: poses only.

Two generators, seeds no test uses:

- `sim`: `handeye.sim.cells.kinematic_cell`, UR5e eye-in-hand and UR10e eye-to-hand, DH error
  0.2 mm / 0.02 deg per DH number, 25 poses, 0.2 px; the reference is the mount the data
  determine, and the Cramér-Rao bound is the finite-difference one of `bench_kinematics`.
- `arm`: `benchmarks/independent_scenes.py` ("arm", written apart from handeye's simulator: its
  own 6-axis DH table, DH error 0.1-0.3 mm / 0.01-0.03 deg, encoder noise, 0.2-0.8 px), both
  setups, solved through `calibrate_dataset(load_dataset(folder))` (the one door); the
  reference is the physical mount with joints (named or recorded), the effective one without.

Per mode: coverage (share of scenes with |error| <= 2 x the reported RSS 1-sigma; a failed solve
is a miss) and RMS(error / sigma), translation and rotation; for `sim` also RMS error over RMS
bound.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from stamp import commit

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_kinematics as bk
import independent_scenes as ind

from handeye.calibration import calibrate_dataset, fit_prepared
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.errors import HandEyeError
from handeye.geometry import Pose
from handeye.kinematics import UR5E, UR10E
from handeye.sim.cells import kinematic_cell
from handeye.sim.noise import RobotNoise

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_pose_only.md"
MODES = ("recorded", "named", "not named")
SIM_CELLS = {
    "UR5e eye-in-hand": (Setup.EYE_IN_HAND, UR5E),
    "UR10e eye-to-hand": (Setup.EYE_TO_HAND, UR10E),
}
SIM_SEED0 = 400
"""First `sim` seed (no test uses 400-499)."""
ARM_SEED0 = 17000
"""First `arm` seed (no test uses them; the doctor's tables use 7000-15004)."""
PIXEL_NOISE_PX = 0.2
DH_NOISE = RobotNoise(dh_length_sigma_m=2e-4, dh_angle_sigma_rad=float(np.deg2rad(0.02)))
COVERAGE_K = 2.0


def _score(mount: Pose, cov: Any, truth: Pose, extra: dict[str, Any]) -> dict[str, Any]:
    c = np.asarray(cov, dtype=np.float64)
    return {
        "trans": float(mount.translation_distance_to(truth)),
        "rot": float(mount.rotation_angle_to(truth)),
        "sig_trans": float(np.sqrt(np.trace(c[3:, 3:]))),
        "sig_rot": float(np.sqrt(np.trace(c[:3, :3]))),
        **extra,
    }


def _scored(
    solve: Callable[[], Any], truth: Pose, extra: Callable[[Any], dict[str, Any]]
) -> dict[str, Any]:
    """Time one solve (a `Fit` or a `Calibration`) and score its mount against `truth`."""
    t0 = time.perf_counter()
    try:
        result = solve()
    except HandEyeError as err:
        return {"failed": f"{type(err).__name__}: {err}"}
    kin = result.bundle.kinematics if result.bundle is not None else None
    info = {
        "time": time.perf_counter() - t0,
        "kinematics": kin.chosen.value if kin is not None else "-",
        **extra(result),
    }
    return _score(result.mount, result.covariance, truth, info)


def _sim_row(name: str, seed: int) -> dict[str, Any]:
    setup, arm = SIM_CELLS[name]
    row: dict[str, Any] = {"group": f"sim {name}", "seed": seed}
    try:
        cell = kinematic_cell(
            rng=np.random.default_rng(seed),
            setup=setup,
            robot_model=arm,
            n_poses=25,
            pixel_noise_px=PIXEL_NOISE_PX,
            robot_noise=DH_NOISE,
        )
    except HandEyeError as err:
        return {**row, "skipped": str(err)}
    row["crb"] = bk._crb(cell, PIXEL_NOISE_PX)
    given = {
        "recorded": {"robot": arm, "joints_rad": [list(q) for q in cell.joints_rad]},
        "named": {"robot": arm},
        "not named": {},
    }
    for mode in MODES:
        row[mode] = _scored(
            lambda g=given[mode]: fit_prepared(bk.cell_frames(cell, **g)),
            cell.mount,
            lambda fit: {"branch": fit.joint_branch},
        )
    return row


def _arm_row(setup: str, seed: int) -> dict[str, Any]:
    row: dict[str, Any] = {"group": f"arm {setup.replace('_', '-')}", "seed": seed}
    truth = ind.truth("arm", seed, setup)
    full = ind.scene("arm", seed, setup, robot=True)
    named = {
        **full,
        "frames": [{k: v for k, v in f.items() if k != "joints_rad"} for f in full["frames"]],
    }
    plain = ind.scene("arm", seed, setup)
    docs = {"recorded": full, "named": named, "not named": plain}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in MODES:
            folder = Path(tmp) / mode.replace(" ", "_")
            ind.write(folder, docs[mode])
            reference = truth["mount_physical" if mode != "not named" else "mount"]
            row[mode] = _scored(
                lambda f=folder: calibrate_dataset(load_dataset(f)),
                Pose.from_matrix(reference),
                lambda cal: {"level": cal.level.value},
            )
    return row


def _start_worker() -> None:
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    logging.disable(logging.WARNING)


def _task(kind: str, name: str, seed: int) -> dict[str, Any]:
    return _sim_row(name, seed) if kind == "sim" else _arm_row(name, seed)


def _rms(values: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values else float("nan")


def _summary(rows: list[dict[str, Any]], mode: str) -> dict[str, Any]:
    run = [r for r in rows if "skipped" not in r]
    ok = [r[mode] for r in run if "failed" not in r[mode]]
    n = max(len(run), 1)
    out: dict[str, Any] = {"run": len(run), "ok": len(ok)}
    for key in ("trans", "rot"):
        out[f"cover_{key}"] = sum(r[key] <= COVERAGE_K * r[f"sig_{key}"] for r in ok) / n
        out[f"z_{key}"] = _rms([r[key] / r[f"sig_{key}"] for r in ok])
        out[f"err_{key}"] = _rms([r[key] for r in ok])
        paired = [r for r in run if "failed" not in r[mode] and "crb" in r]
        out[f"crb_{key}"] = (
            _rms([r[mode][key] for r in paired]) / _rms([r["crb"][key] for r in paired])
            if paired
            else float("nan")
        )
    out["time"] = float(np.mean([r["time"] for r in ok])) if ok else float("nan")
    out["failures"] = [f"seed {r['seed']}: {r[mode]['failed']}" for r in run if "failed" in r[mode]]
    return out


def report(rows: list[dict[str, Any]], command: str, wall: float) -> str:
    lines = [
        "# bench_pose_only: error bars from robot poses alone (arm named or not)",
        "",
        f"Command: `{command}` at commit {commit()} (wall {wall:.0f} s; {platform.machine()}, "
        f"{os.cpu_count()} CPUs, Python {platform.python_version()})",
        "",
        (__doc__ or "").split("\n\n", 2)[1].replace("\n", " "),
        "",
        f"Coverage: |error| <= {COVERAGE_K:g} x reported RSS 1-sigma; z: RMS(error / sigma); "
        "err / CRB: RMS error over RMS Cramér-Rao bound of the same scenes (`sim` only).",
        "",
        "| scenes | seeds | mode | solved / run | RMS err mm | RMS err deg | coverage trans, rot "
        "| RMS z trans, rot | err / CRB trans, rot | mean solve s |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    groups = list(dict.fromkeys(r["group"] for r in rows))
    failures: list[str] = []
    for group in groups:
        mine = sorted((r for r in rows if r["group"] == group), key=lambda r: r["seed"])
        seeds = f"{mine[0]['seed']}-{mine[-1]['seed']}"
        for mode in MODES:
            s = _summary(mine, mode)
            crb = (
                f"{s['crb_trans']:.2f}, {s['crb_rot']:.2f}" if np.isfinite(s["crb_trans"]) else "-"
            )
            lines.append(
                f"| {group} | {seeds} | {mode} | {s['ok']} / {s['run']} | "
                f"{1e3 * s['err_trans']:.4f} | {np.degrees(s['err_rot']):.5f} | "
                f"{100 * s['cover_trans']:.0f} %, {100 * s['cover_rot']:.0f} % | "
                f"{s['z_trans']:.2f}, {s['z_rot']:.2f} | {crb} | {s['time']:.1f} |"
            )
            failures += [f"{group} {mode} {f}" for f in s["failures"]]
        skipped = [r["seed"] for r in mine if "skipped" in r]
        if skipped:
            failures.append(f"{group}: seeds skipped (no scene): {skipped}")
    lines += ["", "Failures: " + ("; ".join(failures) if failures else "none"), ""]
    return "\n".join(lines)


def _run(
    tasks: list[tuple[str, str, int]], workers: int, tick: Callable[[dict[str, Any]], None]
) -> None:
    if workers <= 1:
        _start_worker()
        for task in tasks:
            tick(_task(*task))
        return
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
    ) as pool:
        for future in as_completed([pool.submit(_task, *t) for t in tasks]):
            tick(future.result())


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seeds", type=int, default=12, help="scenes per cell (default 12)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    tasks = [("sim", name, SIM_SEED0 + k) for name in SIM_CELLS for k in range(args.seeds)]
    tasks += [
        ("arm", setup, ARM_SEED0 + k)
        for setup in ("eye_in_hand", "eye_to_hand")
        for k in range(args.seeds)
    ]
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def tick(row: dict[str, Any]) -> None:
        rows.append(row)
        parts = [f"[{len(rows)}/{len(tasks)}] {row['group']} seed {row['seed']}:"]
        for mode in MODES:
            r = row.get(mode, {"failed": row.get("skipped", "?")})
            parts.append(
                f"{mode} FAILED"
                if "failed" in r
                else f"{mode} {1e3 * r['trans']:.3f}/{1e3 * r['sig_trans']:.3f} mm "
                f"{np.degrees(r['rot']):.4f}/{np.degrees(r['sig_rot']):.4f} deg "
                f"[{r['kinematics']}]"
            )
        print("; ".join(parts), flush=True)

    _run(tasks, args.workers, tick)
    command = "benchmarks/bench_pose_only.py " + " ".join(sys.argv[1:])
    text = report(rows, command.strip(), time.perf_counter() - t0)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
