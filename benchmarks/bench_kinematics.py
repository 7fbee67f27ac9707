"""Kinematic calibration: the mount on arms with DH error, against the Cramér-Rao bound.

Run: .venv/bin/python benchmarks/bench_kinematics.py [--seeds N] [--workers N] [--cells a,b]
Writes the section benchmarks/results/bench_kinematics.md (`--no-write`: print only) and prints
it; progress per seed goes to stderr.

Each scene is a corner-level simulated cell (`handeye.sim.cells.kinematic_cell`, seed s:
`default_rng(s)`): the arm's nominal model, a true model with a DH error drawn once
(`RobotNoise()`: 0.1 mm per length, 0.01 deg per angle, joint zeros included), repeatability
noise, 20 reachable views, 0.02 px corner noise (the rendered demo's). Errors are scored
against the mount the data determine (`cell.mount`: the physical mount with the DH parts no
hand-eye data separate from it folded in).

Per scene the default `handeye solve` path runs twice (`prepare_frames` then `fit_prepared`,
default options): with the joint positions and the nominal arm (the bundle's kinematic
calibration, `kinematics="auto"`), and without them (robot poses only: the DH error is then a
systematic robot error, which only the reported uncertainty can account for). The closed forms
(OpenCV's `calibrateHandEye` methods) come from the same fit's comparison.

Peer: `vision-calibration` (calibration-rs bindings, `peer_vision_calibration.py`,
`run_single_cam_handeye`) on the same scenes: the same reported robot poses and detections. It
always calibrates the intrinsics itself and estimates per-view robot-pose corrections; it has no
joint or kinematic model, so it sits beside the solve without joint positions. Scored against the
same determined mount; its time is its call alone. Not installed or raising: a failure per seed.

CRB: the mount block of the inverse Fisher information of the model with every identifiable
DH correction free (`identifiable(arm, joints, candidate_parameters(DH))`, their weak priors
included), at the determined truth, with the true pixel noise and repeatability
(`ChainAt.reduced_information`). Sizes are root sums of squares (RSS): error `|t^ - t|`
and the rotation angle; 1-sigma `sqrt(trace)` of the covariance block, so for an honest,
unbiased estimator RMS(error / sigma) is about 1.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import os
import platform
import shlex
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import peer_vision_calibration as peer

from handeye.calibration import fit_prepared
from handeye.calibration.prepare import prepare_frames
from handeye.choices import Setup
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics import PANDA, UR5E, UR10E
from handeye.kinematics.arm import ArmModel
from handeye.kinematics.corrections import KinematicSet, candidate_parameters, identifiable
from handeye.sim.cells import KinematicCell, kinematic_cell
from handeye.sim.noise import RobotNoise
from handeye.solvers.bundle import ChainAt, NoiseLevels, mount_covariance_from_information

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_kinematics.md"
PIXEL_NOISE_PX = 0.02
"""Corner noise of the cells (the rendered demo's), pixels per coordinate."""
ARMS: dict[str, ArmModel] = {"ur5e": UR5E, "ur10e": UR10E, "panda": PANDA}
CELLS: dict[str, tuple[Setup, str]] = {
    "ur5e-eye-in-hand": (Setup.EYE_IN_HAND, "ur5e"),
    "panda-eye-to-hand": (Setup.EYE_TO_HAND, "panda"),
    "ur10e-eye-in-hand": (Setup.EYE_IN_HAND, "ur10e"),
}
MODES = ("joints", "plain")
"""With joint positions and the arm model; robot poses only."""

# Criteria of issue 10.
MAX_RMS_TRANS_M = 0.05e-3
MAX_RMS_ROT_RAD = float(np.deg2rad(0.005))
MAX_CRB_RATIO = 1.2
COVERAGE_K = 2.0
"""A seed is covered when |error| <= COVERAGE_K * reported RSS 1-sigma."""
MIN_COVERAGE = 0.9
Z_RANGE = (0.7, 1.4)
"""Honest band of RMS(error / reported RSS 1-sigma)."""


def _rss_sigma(cov: Any) -> tuple[float, float]:
    """(rotation rad, translation m) RSS 1-sigma of a 6x6 (w, v) covariance."""
    c = np.asarray(cov, dtype=np.float64)
    return float(np.sqrt(np.trace(c[:3, :3]))), float(np.sqrt(np.trace(c[3:, 3:])))


def _joints(cell: KinematicCell) -> list[list[float]]:
    return [[float(v) for v in q] for q in cell.joints_rad]


def _crb(cell: KinematicCell, arm: ArmModel) -> dict[str, Any]:
    noise = RobotNoise()
    free = identifiable(arm, cell.joints_rad, candidate_parameters(KinematicSet.DH, arm.n_joints))
    chain = ChainAt(
        setup=cell.setup,
        mount=cell.mount,
        target_pose=cell.target_pose,
        base_T_flange=list(cell.base_T_flange),
        detections=list(cell.detections),
        camera=cell.camera,
        robot=arm,
        joints_rad=_joints(cell),
        kinematics=free,
    )
    info = chain.reduced_information(
        NoiseLevels(
            pixel_noise_px=PIXEL_NOISE_PX,
            robot_trans_noise_m=noise.repeatability_trans_sigma_m,
            robot_rot_noise_rad=noise.repeatability_rot_sigma_rad,
        )
    )
    rot, trans = _rss_sigma(mount_covariance_from_information(info))
    return {"rot": rot, "trans": trans, "n_free": len(free)}


def _solve(cell: KinematicCell, arm: ArmModel, *, joints: bool) -> dict[str, Any]:
    extra: dict[str, Any] = {"robot": arm, "joints_rad": _joints(cell)} if joints else {}
    prepared = prepare_frames(
        setup=cell.setup,
        target=cell.scene.target,
        camera=cell.camera,
        base_T_flange=list(cell.base_T_flange),
        corners=list(cell.detections),
        **extra,
    )
    start = time.perf_counter()
    fit = fit_prepared(prepared)
    elapsed = time.perf_counter() - start
    ref = fit.refinement
    sig_rot, sig_trans = _rss_sigma(fit.covariance)
    closed: dict[str, tuple[float, float] | None] = {}
    for outcome in fit.comparison.outcomes:
        if outcome.failed or outcome.result is None:
            closed[outcome.method.value] = None
        else:
            m = outcome.result.mount
            closed[outcome.method.value] = (
                float(m.rotation_angle_to(cell.mount)),
                float(m.translation_distance_to(cell.mount)),
            )
    kin = getattr(ref, "kinematics", None)
    return {
        "rot": float(fit.mount.rotation_angle_to(cell.mount)),
        "trans": float(fit.mount.translation_distance_to(cell.mount)),
        "sig_rot": sig_rot,
        "sig_trans": sig_trans,
        "kinematics": kin.chosen.value if kin is not None else "-",
        "robot_model": ref.robot_model.value,
        "rejected": len(ref.rejected_frames),
        "time": elapsed,
        "closed": closed,
    }


def _solve_peer(cell: KinematicCell) -> dict[str, Any]:
    """The peer on the same reported robot poses and detections (no joints, intrinsics free)."""
    if not peer.available():
        return {"failed": f"{peer.PEER_DISTRIBUTION} not installed"}
    cam = cell.camera
    out = peer.solve_on_detections(cell.setup, cell.base_T_flange, cell.detections, cam)
    mount = Pose.from_matrix(out["mount"])
    raw = out["raw"]
    return {
        "rot": float(mount.rotation_angle_to(cell.mount)),
        "trans": float(mount.translation_distance_to(cell.mount)),
        "time": float(out["seconds"]),
        "reproj": float(raw["mean_reproj_error_px"]),
        "dk": float(max(abs(v) for v in raw["intrinsics_delta"].values())),
    }


def _start_worker() -> None:
    # One BLAS thread per process: the processes fill the cores, and the bundle's small
    # matrices run no faster on several (as `handeye.validation.crossval` does for its fold processes).
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    logging.disable(logging.WARNING)


def run_seed(cell_name: str, seed: int, n_poses: int) -> dict[str, Any]:
    """One scene: the CRB and both solves (plain values only, to cross processes)."""
    setup, arm_name = CELLS[cell_name]
    row: dict[str, Any] = {"cell": cell_name, "seed": seed}
    try:
        cell = kinematic_cell(
            rng=np.random.default_rng(seed),
            setup=setup,
            robot_model=ARMS[arm_name],
            n_poses=n_poses,
        )
    except InvalidInputError as err:
        row["skipped"] = str(err)
        return row
    arm = cell.scene.robot.model
    try:
        row["crb"] = _crb(cell, arm)
    except HandEyeError as err:
        row["crb"] = {"failed": f"{type(err).__name__}: {err}"}
    for mode in MODES:
        try:
            row[mode] = _solve(cell, arm, joints=mode == "joints")
        except HandEyeError as err:
            row[mode] = {"failed": f"{type(err).__name__}: {err}"}
        except Exception as err:  # a bug in one seed must not end the run
            row[mode] = {"failed": f"unexpected {type(err).__name__}: {err}"}
    try:
        row["peer"] = _solve_peer(cell)
    except Exception as err:  # the peer raising is its failure on this seed, not the run's
        row["peer"] = {"failed": f"{type(err).__name__}: {err}"}
    return row


def _progress(row: dict[str, Any], done: int, total: int) -> str:
    head = f"[{done}/{total}] {row['cell']} seed {row['seed']}:"
    if "skipped" in row:
        return f"{head} skipped ({row['skipped']})"
    parts = [head]
    crb = row["crb"]
    if "failed" in crb:
        parts.append(f"CRB failed ({crb['failed']});")
    else:
        parts.append(f"CRB {1e3 * crb['trans']:.4f} mm {np.rad2deg(crb['rot']):.5f} deg;")
    for mode in MODES:
        r = row[mode]
        if "failed" in r:
            parts.append(f"{mode} FAILED ({r['failed']});")
            continue
        parts.append(
            f"{mode} {1e3 * r['trans']:.4f} mm {np.rad2deg(r['rot']):.5f} deg "
            f"(sigma {1e3 * r['sig_trans']:.4f} mm {np.rad2deg(r['sig_rot']):.5f} deg, "
            f"kin {r['kinematics']}, robot {r['robot_model']}, rejected {r['rejected']}, "
            f"{r['time']:.1f} s);"
        )
    pr = row["peer"]
    if "failed" in pr:
        parts.append(f"peer FAILED ({pr['failed']})")
    else:
        parts.append(
            f"peer {1e3 * pr['trans']:.4f} mm {np.rad2deg(pr['rot']):.5f} deg "
            f"({pr['time']:.3f} s, reproj {pr['reproj']:.3f} px, max |dK| {pr['dk']:.3f} px)"
        )
    return " ".join(parts)


def _rms(values: Sequence[float]) -> float:
    if not values:
        return float("nan")
    return float(np.sqrt(np.mean(np.square(np.asarray(values, dtype=np.float64)))))


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregates of one cell's seeds (skipped seeds excluded)."""
    run = [r for r in rows if "skipped" not in r]
    out: dict[str, Any] = {
        "run": len(run),
        "skipped": sorted(r["seed"] for r in rows if "skipped" in r),
    }
    crb_ok = [r for r in run if "failed" not in r["crb"]]
    out["crb_failed"] = len(run) - len(crb_ok)
    out["crb_trans"] = _rms([r["crb"]["trans"] for r in crb_ok])
    out["crb_rot"] = _rms([r["crb"]["rot"] for r in crb_ok])
    out["n_free"] = sorted({r["crb"]["n_free"] for r in crb_ok})
    for mode in MODES:
        ok = [r[mode] for r in run if "failed" not in r[mode]]
        s: dict[str, Any] = {"ok": len(ok), "failed": len(run) - len(ok)}
        s["failures"] = [
            f"seed {r['seed']}: {r[mode]['failed']}" for r in run if "failed" in r[mode]
        ]
        s["trans"] = _rms([r["trans"] for r in ok])
        s["rot"] = _rms([r["rot"] for r in ok])
        s["sig_trans"] = _rms([r["sig_trans"] for r in ok])
        s["sig_rot"] = _rms([r["sig_rot"] for r in ok])
        # Coverage over every seed run: a failed solve counts as a miss.
        n = max(len(run), 1)
        s["cover_trans"] = sum(r["trans"] <= COVERAGE_K * r["sig_trans"] for r in ok) / n
        s["cover_rot"] = sum(r["rot"] <= COVERAGE_K * r["sig_rot"] for r in ok) / n
        s["z_trans"] = _rms([r["trans"] / r["sig_trans"] for r in ok])
        s["z_rot"] = _rms([r["rot"] / r["sig_rot"] for r in ok])
        s["kinematics"] = Counter(r["kinematics"] for r in ok)
        s["robot_model"] = Counter(r["robot_model"] for r in ok)
        s["rejected"] = sum(r["rejected"] for r in ok)
        s["time_mean"] = float(np.mean([r["time"] for r in ok])) if ok else float("nan")
        s["time_max"] = float(np.max([r["time"] for r in ok])) if ok else float("nan")
        # The RMS error over the RMS CRB of the same seeds.
        paired = [r for r in run if "failed" not in r[mode] and "failed" not in r["crb"]]
        for key in ("trans", "rot"):
            err = _rms([r[mode][key] for r in paired])
            crb = _rms([r["crb"][key] for r in paired])
            s[f"crb_ratio_{key}"] = err / crb if paired else float("nan")
        out[mode] = s
    ok_peer = [r["peer"] for r in run if "failed" not in r["peer"]]
    out["peer"] = {
        "ok": len(ok_peer),
        "failed": len(run) - len(ok_peer),
        "failures": [
            f"seed {r['seed']}: {r['peer']['failed']}" for r in run if "failed" in r["peer"]
        ],
        "trans": _rms([r["trans"] for r in ok_peer]),
        "rot": _rms([r["rot"] for r in ok_peer]),
        "time_mean": float(np.mean([r["time"] for r in ok_peer])) if ok_peer else float("nan"),
        "time_max": float(np.max([r["time"] for r in ok_peer])) if ok_peer else float("nan"),
        "reproj": float(np.mean([r["reproj"] for r in ok_peer])) if ok_peer else float("nan"),
        "dk": _rms([r["dk"] for r in ok_peer]),
    }
    # Closed forms: the same data in both modes; take them from whichever solve ran.
    closed: dict[str, list[tuple[float, float]]] = {}
    closed_failed: Counter[str] = Counter()
    for r in run:
        src = next((r[m] for m in MODES if "failed" not in r[m]), None)
        if src is None:
            continue
        for method, value in src["closed"].items():
            closed.setdefault(method, [])
            if value is None:
                closed_failed[method] += 1
            else:
                closed[method].append(value)
    ranked = sorted(
        (
            (_rms([v[1] for v in vals]), _rms([v[0] for v in vals]), method, len(vals))
            for method, vals in closed.items()
            if vals
        ),
    )
    out["closed"] = ranked
    out["closed_failed"] = closed_failed
    return out


def _mm(value: float) -> str:
    return f"{1e3 * value:.4f}"


def _deg(value: float) -> str:
    return f"{np.rad2deg(value):.5f}"


def _pct(value: float) -> str:
    return f"{100 * value:.0f} %"


def _counts(counter: Counter[str]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counter.items())) or "-"


def _check(ok: bool, text: str) -> str:
    return f"- [{'x' if ok else ' '}] {text}"


def report(
    summaries: dict[str, dict[str, Any]], *, command: str, wall: float, n_poses: int, seeds: int
) -> str:
    noise = RobotNoise()
    lines = [
        "# bench_kinematics: kinematic calibration against the Cramér-Rao bound",
        "",
        f"Command: `{command}` (wall {wall:.0f} s; {platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, load average at the end "
        f"{os.getloadavg()[0]:.1f})",
        "",
        "Scenes: `handeye.sim.cells.kinematic_cell` (corner level, no images), seeds 0.."
        f"{seeds - 1} per cell, {n_poses} reachable views, {PIXEL_NOISE_PX:g} px corner noise, "
        f"DH error per robot {1e3 * noise.dh_length_sigma_m:g} mm per length and "
        f"{np.rad2deg(noise.dh_angle_sigma_rad):.3f} deg per angle, repeatability "
        f"{1e3 * noise.repeatability_trans_sigma_m:.3f} mm / "
        f"{np.rad2deg(noise.repeatability_rot_sigma_rad):.5f} deg per axis. Errors against the "
        "mount the data determine. Solver: `prepare_frames` + `fit_prepared` with default options "
        "(what `handeye solve` runs), with the joint positions and nominal arm model (kinematic "
        "calibration, `kinematics=auto`) and without them. CRB: the mount block of the inverse "
        "Fisher information with every identifiable DH correction free (their priors "
        "included), true noise. Sizes are RSS (error `|t^ - t|`, rotation angle; sigma "
        "`sqrt(trace)` of the covariance block); RMS over seeds. Coverage: share of the seeds "
        f"run with error <= {COVERAGE_K:g} x reported sigma (a failed solve counts as a miss); "
        "z: error / reported sigma (RMS about 1 = honest, > 1 = overconfident).",
        "",
        "## With joint positions (kinematic calibration)",
        "",
        "| cell | seeds solved / run | RMS err mm | RMS err deg | RMS CRB mm | RMS CRB deg | "
        "err / CRB trans, rot | coverage trans, rot | RMS z trans, rot | kinematics chosen | "
        "mean solve s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for name, s in summaries.items():
        j = s["joints"]
        lines.append(
            f"| {name} | {j['ok']} / {s['run']} | {_mm(j['trans'])} | {_deg(j['rot'])} | "
            f"{_mm(s['crb_trans'])} | {_deg(s['crb_rot'])} | "
            f"{j['crb_ratio_trans']:.2f}, {j['crb_ratio_rot']:.2f} | "
            f"{_pct(j['cover_trans'])}, {_pct(j['cover_rot'])} | "
            f"{j['z_trans']:.2f}, {j['z_rot']:.2f} | {_counts(j['kinematics'])} | "
            f"{j['time_mean']:.1f} |"
        )
    lines += [
        "",
        "## Without joint positions (robot poses only), and the closed forms",
        "",
        "Best closed form: the OpenCV method with the lowest RMS translation error over the "
        "seeds (the same frames; methods flagged by the consensus check left out).",
        "",
        "| cell | seeds solved / run | RMS err mm | RMS err deg | RMS sigma mm | RMS sigma deg | "
        "coverage trans, rot | RMS z trans, rot | err / CRB trans, rot | mean solve s | "
        "best closed form: RMS mm, deg |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for name, s in summaries.items():
        p = s["plain"]
        if s["closed"]:
            t, r, method, n = s["closed"][0]
            best = f"{method} ({n} seeds): {_mm(t)}, {_deg(r)}"
        else:
            best = "-"
        lines.append(
            f"| {name} | {p['ok']} / {s['run']} | {_mm(p['trans'])} | {_deg(p['rot'])} | "
            f"{_mm(p['sig_trans'])} | {_deg(p['sig_rot'])} | "
            f"{_pct(p['cover_trans'])}, {_pct(p['cover_rot'])} | "
            f"{p['z_trans']:.2f}, {p['z_rot']:.2f} | "
            f"{p['crb_ratio_trans']:.2f}, {p['crb_ratio_rot']:.2f} | {p['time_mean']:.1f} | {best} |"
        )
    peer_name = (
        f"`{peer.PEER_DISTRIBUTION}` {peer.version()}"
        if peer.available()
        else f"`{peer.PEER_DISTRIBUTION}` (not installed)"
    )
    lines += [
        "",
        "## Peer vision-calibration on the same scenes",
        "",
        f"Peer {peer_name} (calibration-rs bindings, `run_single_cam_handeye` through "
        "`benchmarks/peer_vision_calibration.py`) on each seed's reported robot poses and "
        "detections, scored against the same determined mount. It always calibrates the "
        "intrinsics itself (no switch to hold them) and estimates per-view robot-pose "
        "corrections under its default priors (0.5 deg, 1 mm per axis); it has no joint or "
        "kinematic model, so its counterpart is handeye without joint positions (repeated "
        "here; handeye holds the given intrinsics). Peer time: its call alone; handeye's: "
        "`fit_prepared`. Max |dK|: the peer's largest fx, fy, cx, cy offset from the true "
        "camera. A seed the peer cannot run or raises on counts as a failure.",
        "",
        "| cell | peer solved / run | peer RMS err mm | peer RMS err deg | peer mean s | "
        "peer failures | peer mean reproj px | peer RMS max abs dK px | "
        "handeye without joints RMS mm, deg | handeye with joints RMS mm, deg |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for name, s in summaries.items():
        q, p, j = s["peer"], s["plain"], s["joints"]
        lines.append(
            f"| {name} | {q['ok']} / {s['run']} | {_mm(q['trans'])} | {_deg(q['rot'])} | "
            f"{q['time_mean']:.3f} | {q['failed']} | {q['reproj']:.4f} | {q['dk']:.3f} | "
            f"{_mm(p['trans'])}, {_deg(p['rot'])} | {_mm(j['trans'])}, {_deg(j['rot'])} |"
        )
    lines += ["", "## Criteria (issue 10)", ""]
    for name, s in summaries.items():
        j, p = s["joints"], s["plain"]
        lo, hi = Z_RANGE
        lines += [
            f"{name}:",
            "",
            _check(
                j["trans"] <= MAX_RMS_TRANS_M and j["failed"] == 0,
                f"with joints RMS translation <= {1e3 * MAX_RMS_TRANS_M:g} mm: "
                f"{_mm(j['trans'])} mm ({j['failed']} failed)",
            ),
            _check(
                j["rot"] <= MAX_RMS_ROT_RAD and j["failed"] == 0,
                f"with joints RMS rotation <= {np.rad2deg(MAX_RMS_ROT_RAD):g} deg: "
                f"{_deg(j['rot'])} deg",
            ),
            _check(
                j["crb_ratio_trans"] <= MAX_CRB_RATIO,
                f"with joints translation <= {MAX_CRB_RATIO:g} x CRB: {j['crb_ratio_trans']:.2f} x",
            ),
            _check(
                j["crb_ratio_rot"] <= MAX_CRB_RATIO,
                f"with joints rotation <= {MAX_CRB_RATIO:g} x CRB: {j['crb_ratio_rot']:.2f} x",
            ),
            _check(
                p["cover_trans"] >= MIN_COVERAGE and p["cover_rot"] >= MIN_COVERAGE,
                f"without joints |err| <= {COVERAGE_K:g} sigma in >= {_pct(MIN_COVERAGE)} of "
                f"seeds: translation {_pct(p['cover_trans'])}, rotation {_pct(p['cover_rot'])}",
            ),
            _check(
                lo <= p["z_trans"] <= hi and lo <= p["z_rot"] <= hi,
                f"without joints RMS(err / sigma) in [{lo:g}, {hi:g}]: translation "
                f"{p['z_trans']:.2f}, rotation {p['z_rot']:.2f}",
            ),
            "",
        ]
    lines += ["## Notes", ""]
    for name, s in summaries.items():
        j, p = s["joints"], s["plain"]
        note = (
            f"- {name}: identifiable DH corrections {s['n_free']}; robot-noise models with "
            f"joints {_counts(j['robot_model'])}, without {_counts(p['robot_model'])}; frames "
            f"rejected with joints {j['rejected']}, without {p['rejected']}; solve time max "
            f"{j['time_max']:.1f} s with joints, mean {p['time_mean']:.1f} s without"
        )
        if s["skipped"]:
            note += f"; seeds skipped (too few reachable views): {s['skipped']}"
        if s["crb_failed"]:
            note += f"; CRB failed on {s['crb_failed']} seeds"
        if s["closed_failed"]:
            note += f"; closed forms flagged or failed: {_counts(s['closed_failed'])}"
        lines.append(note)
        for mode in MODES:
            for failure in s[mode]["failures"]:
                lines.append(f"  - {mode} failed, {failure}")
        for failure in s["peer"]["failures"]:
            lines.append(f"  - peer failed, {failure}")
    return "\n".join(lines)


def _run(
    tasks: list[tuple[str, int]], n_poses: int, workers: int, tick: Callable[[dict[str, Any]], None]
) -> None:
    if workers <= 1:
        _start_worker()
        for cell_name, seed in tasks:
            tick(run_seed(cell_name, seed, n_poses))
        return
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
    ) as pool:
        futures = [pool.submit(run_seed, cell_name, seed, n_poses) for cell_name, seed in tasks]
        for future in as_completed(futures):
            tick(future.result())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="scenes per cell (default 20)")
    parser.add_argument("--poses", type=int, default=20, help="views per scene (default 20)")
    parser.add_argument(
        "--cells", default=",".join(CELLS), help=f"comma-separated, of {', '.join(CELLS)}"
    )
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    parser.add_argument(
        "--no-write",
        action="store_true",
        help=f"print only (default: also write {RESULTS.relative_to(ROOT)})",
    )
    args = parser.parse_args()
    cells = [c for c in args.cells.split(",") if c]
    unknown = [c for c in cells if c not in CELLS]
    if unknown:
        parser.error(f"--cells: unknown {unknown}; expected some of {list(CELLS)}")
    logging.disable(logging.WARNING)
    started = time.perf_counter()
    tasks = [(c, seed) for c in cells for seed in range(args.seeds)]
    rows: dict[str, list[dict[str, Any]]] = {c: [] for c in cells}

    def tick(row: dict[str, Any]) -> None:
        rows[row["cell"]].append(row)
        done = sum(len(v) for v in rows.values())
        print(_progress(row, done, len(tasks)), file=sys.stderr, flush=True)

    _run(tasks, args.poses, args.workers, tick)
    summaries = {c: summarise(rows[c]) for c in cells}
    command = shlex.join([".venv/bin/python", "benchmarks/bench_kinematics.py", *sys.argv[1:]])
    text = report(
        summaries,
        command=command,
        wall=time.perf_counter() - started,
        n_poses=args.poses,
        seeds=args.seeds,
    )
    print(text)
    if not args.no_write:
        RESULTS.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
