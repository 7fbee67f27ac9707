"""Accuracy of every solver against the Cramer-Rao bound on seeded simulated scenes.

Regimes (20 frames, 9x6 board, 1280x1024, f = 1000 px, 0.4-0.7 m):
  1  pixel noise 0.5 px, robot exact
  2  0.5 px + robot 0.2 mm / 0.02 deg per axis
  3  regime 2 with 3 of 20 frames given a 20 mm robot error (bound of the 17 inlier frames)
  4  low rotational diversity: view tilts <= 10 deg, 0.5 px, robot exact
  5  eye-to-hand, 0.5 px + robot 0.2 mm / 0.02 deg

For each scene the bound is the mount block of the inverse Fisher information of the true
model (true poses, true pixel and robot noise; `handeye.quality.covariance`). Errors are the
geodesic rotation angle and the translation distance of the mount; "ratio" is the RMS error
over the RMS bound (sqrt of the mean trace). For the bundle, "pred/obs" is the RMS of its
reported standard deviations over its RMS error.

Run: .venv/bin/python benchmarks/bench_accuracy.py [--scenes N] [--seed S] [--out FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from stamp import commit

from handeye.choices import Setup
from handeye.errors import HandEyeError
from handeye.quality.covariance import MountCovariance, fisher_information
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers.bundle import NoiseLevels, pnp_pose, solve_bundle
from handeye.solvers.classic import solve_classic
from handeye.solvers.refine import refine_reprojection

CLASSIC = ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS", "SHAH", "LI")
SOLVERS = (*CLASSIC, "hybrid", "bundle")
ROBOT_T = 2e-4
ROBOT_R = float(np.deg2rad(0.02))
OUTLIERS = (3, 8, 15)
RESULTS = Path(__file__).resolve().parent / "results" / "bench_accuracy.md"

REGIMES: dict[str, dict[str, object]] = {
    "1 pixel 0.5 px": {"setup": Setup.EYE_IN_HAND},
    "2 + robot 0.2 mm / 0.02 deg": {
        "setup": Setup.EYE_IN_HAND,
        "robot_trans_noise_m": ROBOT_T,
        "robot_rot_noise_rad": ROBOT_R,
    },
    "3 regime 2 + 3/20 frames 20 mm off": {
        "setup": Setup.EYE_IN_HAND,
        "robot_trans_noise_m": ROBOT_T,
        "robot_rot_noise_rad": ROBOT_R,
        "outlier_frames": OUTLIERS,
        "outlier_trans_m": 0.02,
    },
    "4 low diversity (tilt <= 10 deg)": {
        "setup": Setup.EYE_IN_HAND,
        "tilt_max_rad": float(np.deg2rad(10.0)),
    },
    "5 eye-to-hand, regime 2 noise": {
        "setup": Setup.EYE_TO_HAND,
        "robot_trans_noise_m": ROBOT_T,
        "robot_rot_noise_rad": ROBOT_R,
    },
}


def run_regime(name: str, params: dict[str, object], n_scenes: int, seed: int) -> dict[str, object]:
    rng = np.random.default_rng(seed)
    sq: dict[str, list[tuple[float, float]]] = {s: [] for s in SOLVERS}
    failures: Counter[str] = Counter()
    bound_sq: list[tuple[float, float]] = []
    pred_sq: list[tuple[float, float]] = []
    models: Counter[str] = Counter()
    rejections = {"correct": 0, "false": 0, "missed": 0}
    bundle_time = []
    for _ in range(n_scenes):
        config = SceneConfig(n_frames=20, pixel_noise_px=0.5, **params)  # type: ignore[arg-type]
        scene = make_scene(config, rng=rng)
        setup = config.setup
        inliers = [i for i in range(20) if i not in config.outlier_frames]
        bound = MountCovariance.from_information(
            fisher_information(
                setup=setup,
                base_T_flange=[scene.base_T_flange_true[i] for i in inliers],
                camera=scene.camera,
                object_points=scene.object_points,
                noise=NoiseLevels(
                    pixel_noise_px=0.5,
                    robot_trans_noise_m=config.robot_trans_noise_m,
                    robot_rot_noise_rad=config.robot_rot_noise_rad,
                ),
                mount=scene.mount,
                target_pose=scene.target_pose,
            )
        )
        bound_sq.append((bound.rot_rms_rad**2, bound.trans_rms_m**2))
        cams = [pnp_pose(scene.camera, d) for d in scene.detections]
        results = {}
        for method in CLASSIC:
            try:
                results[method] = solve_classic(
                    scene.base_T_flange, cams, setup=setup, method=method
                ).mount
            except HandEyeError:
                failures[method] += 1
        start = solve_classic(scene.base_T_flange, cams, setup=setup, method="PARK")
        results["hybrid"] = refine_reprojection(
            setup=setup,
            base_T_flange=scene.base_T_flange,
            detections=scene.detections,
            camera=scene.camera,
            init_mount=start.mount,
            camera_T_target=cams,
        ).mount
        t0 = time.perf_counter()
        bundle = solve_bundle(
            setup=setup,
            base_T_flange=scene.base_T_flange,
            observations=scene.detections,
            camera=scene.camera,
            init_mount=start.mount,
            init_target=start.target_pose,
            camera_T_target=cams,
        )
        bundle_time.append(time.perf_counter() - t0)
        results["bundle"] = bundle.mount
        pred_sq.append((float(np.sum(bundle.std_rot_rad**2)), float(np.sum(bundle.std_trans_m**2))))
        models[bundle.robot_model.value] += 1
        rejected = set(bundle.rejected_frames)
        truth = set(config.outlier_frames)
        rejections["correct"] += len(rejected & truth)
        rejections["false"] += len(rejected - truth)
        rejections["missed"] += len(truth - rejected)
        for solver, mount in results.items():
            sq[solver].append(
                (
                    mount.rotation_angle_to(scene.mount) ** 2,
                    mount.translation_distance_to(scene.mount) ** 2,
                )
            )
    b_rot, b_trans = np.sqrt(np.mean(bound_sq, axis=0))
    out = {
        "name": name,
        "bound": (b_rot, b_trans),
        "solvers": {},
        "failures": dict(failures),
        "models": dict(models),
        "rejections": rejections,
        "bundle_ms": 1e3 * float(np.median(bundle_time)),
    }
    for solver, values in sq.items():
        if not values:
            continue
        rot, trans = np.sqrt(np.mean(values, axis=0))
        out["solvers"][solver] = (rot, trans)  # type: ignore[index]
    p_rot, p_trans = np.sqrt(np.mean(pred_sq, axis=0))
    o_rot, o_trans = out["solvers"]["bundle"]  # type: ignore[index]
    out["pred_obs"] = (p_rot / o_rot, p_trans / o_trans)
    return out


def markdown(results: list[dict[str, object]], n_scenes: int, command: str, seconds: float) -> str:
    lines = [
        "## bench_accuracy",
        "",
        f"Command: `{command}` at commit {commit()} ({n_scenes} seeded scenes per regime, "
        f"{seconds:.0f} s).",
        "",
        "Errors are RMS over scenes of the mount's rotation angle (deg) and translation distance "
        "(mm); `/CRB` is that RMS over the RMS Cramer-Rao bound of the same scenes (true poses, "
        "true pixel and robot noise). Bundle: predicted/observed = RMS reported std over RMS "
        "error.",
        "",
    ]
    for r in results:
        b_rot, b_trans = r["bound"]  # type: ignore[misc]
        lines.append(f"### Regime {r['name']}")
        lines.append("")
        lines.append(
            f"CRB: {np.rad2deg(b_rot):.4f} deg, {1e3 * b_trans:.4f} mm. "
            f"Bundle predicted/observed: rotation {r['pred_obs'][0]:.2f}, translation "  # type: ignore[index]
            f"{r['pred_obs'][1]:.2f}. Bundle robot models: {r['models']}. "  # type: ignore[index]
            f"Median bundle time {r['bundle_ms']:.0f} ms."
        )
        if r["name"].startswith("3"):  # type: ignore[union-attr]
            rej = r["rejections"]
            lines.append(
                f"Outlier frames: {rej['correct']} correctly rejected, {rej['missed']} missed, "  # type: ignore[index]
                f"{rej['false']} inliers rejected (of {3 * n_scenes} outliers)."  # type: ignore[index]
            )
        if r["failures"]:
            lines.append(f"Failures (excluded): {r['failures']}.")
        lines.append("")
        lines.append("| solver | rot RMS (deg) | trans RMS (mm) | rot /CRB | trans /CRB |")
        lines.append("|---|---|---|---|---|")
        for solver, (rot, trans) in r["solvers"].items():  # type: ignore[attr-defined]
            name = f"**{solver}**" if solver == "bundle" else solver
            lines.append(
                f"| {name} | {np.rad2deg(rot):.4f} | {1e3 * trans:.4f} | {rot / b_rot:.2f} | "
                f"{trans / b_trans:.2f} |"
            )
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args(argv)
    command = (
        f".venv/bin/python benchmarks/bench_accuracy.py --scenes {args.scenes} --seed {args.seed}"
    )
    if Path(args.out).resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    t0 = time.perf_counter()
    results = []
    for k, (name, params) in enumerate(REGIMES.items()):
        r = run_regime(name, params, args.scenes, args.seed + k)
        results.append(r)
        sys.stderr.write(f"regime {name}: done\n")
    text = markdown(results, args.scenes, command, time.perf_counter() - t0)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
