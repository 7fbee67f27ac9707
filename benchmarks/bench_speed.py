"""Speed of the bundle adjustment (with uncertainty) and its scaling with the number of frames.

Scenes: eye-in-hand, 9x6 board (54 corners per frame), 0.5 px + robot 0.2 mm / 0.02 deg.
Timed: `solve_bundle` from a PARK start with the PnP poses given (the full default pipeline:
noise estimation, outlier screening, robot-model cross-validation, covariance), and the same
with the robot-model selection switched off; plus one Levenberg-Marquardt iteration alone.
Median of repeated runs; wall-clock on the machine that ran it.

Run: .venv/bin/python benchmarks/bench_speed.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers.bundle import BundleOptions, NoiseLevels, _lm, pnp_pose, solve_bundle
from handeye.solvers.bundle import _model as bm
from handeye.solvers.classic import solve_classic

SIZES = (20, 25, 50, 88, 100, 200, 300, 500)


def _inputs(n: int, seed: int) -> dict[str, object]:
    scene = make_scene(
        SceneConfig(
            n_frames=n,
            pixel_noise_px=0.5,
            robot_trans_noise_m=2e-4,
            robot_rot_noise_rad=float(np.deg2rad(0.02)),
        ),
        rng=np.random.default_rng(seed),
    )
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "bench_speed.md"))
    args = parser.parse_args(argv)
    rows = []
    for n in SIZES:
        repeat = args.repeat if n <= 100 else max(1, args.repeat // 2)
        kw = _inputs(n, 1000 + n)
        scene = kw.pop("_scene")
        full_t, full = _time(lambda kw=kw: solve_bundle(**kw), repeat)  # type: ignore[arg-type]
        fast_t, fast = _time(
            lambda kw=kw: solve_bundle(options=BundleOptions(select_robot_model=False), **kw),  # type: ignore[arg-type]
            repeat,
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

        it_t, _ = _time(one_iteration, max(3, repeat))
        rows.append(
            (n, n * 54, full_t, full.iterations, fast_t, fast.iterations, it_t)  # type: ignore[attr-defined]
        )
        sys.stderr.write(f"{n} frames: {1e3 * full_t:.0f} ms\n")
    cmd = "python benchmarks/bench_speed.py" + (
        f" --repeat {args.repeat}" if args.repeat != 5 else ""
    )
    lines = [
        "## bench_speed",
        "",
        f"Command: `{cmd}`; {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, numpy {np.__version__}, load average at the end "
        f"{os.getloadavg()[0]:.1f} (other work on the machine slows the timings). Median "
        f"wall-clock of {args.repeat} runs (half as many above 100 frames).",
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
    text = "\n".join(lines)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
