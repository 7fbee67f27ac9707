"""Next-best-pose planning versus random selection from the same candidates.

A simulated eye-in-hand cell (UR5e, 9x6 chessboard of 30 mm, 1280x720 camera) provides the
candidates: look-at poses from the sampler around the target, kept when the arm reaches them
and the whole target is in view. Next-best-pose (log-det of the predicted mount covariance)
picks from them greedily; random selection draws orderings of the same candidates. Reported:
the predicted RMS mount error after n poses, how many poses each strategy needs to reach a
given predicted accuracy, and the actual RMS error of the bundle adjustment
(`handeye.solvers.bundle.solve_bundle`) on corner-level simulations of both selections.

Run: .venv/bin/python benchmarks/bench_planning.py [--trials N] [--orderings N] [--out FILE]
Writes benchmarks/results/bench_planning.md (or FILE).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
from pathlib import Path

import numpy as np
from stamp import commit

from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.planning import (
    ViewGeometry,
    WorkspaceBounds,
    plan_next_best_poses,
    predicted_mount_covariance,
    sample_pose_set,
)
from handeye.planning.nbv import DEFAULT_NOISE
from handeye.sim import make_sim_scene, target_outline
from handeye.solvers.bundle import BundleOptions, solve_bundle
from handeye.targets.base import Detection

RESULTS = Path(__file__).resolve().parent / "results" / "bench_planning.md"
MAX_POSES = 24
TARGET_COUNTS = (8, 12, 16, 24)
MC_COUNTS = (6, 12)


def _rms_trans(cov: np.ndarray) -> float:
    return math.sqrt(max(float(np.trace(cov[3:, 3:])), 0.0))


def _rms_rot(cov: np.ndarray) -> float:
    return math.sqrt(max(float(np.trace(cov[:3, :3])), 0.0))


def _poses_needed(curve: list[float], goal: float) -> int | None:
    for n, value in enumerate(curve, start=1):
        if value <= goal:
            return n
    return None


def _actual_errors(
    scene_geometry: ViewGeometry,
    poses: list[Pose],
    trials: int,
    rng: np.random.Generator,
) -> tuple[float, float]:
    """RMS translation (m) and rotation (rad) error of solve_bundle over noisy simulations."""
    g = scene_geometry
    noise = DEFAULT_NOISE
    options = BundleOptions(
        pixel_noise_px=noise.pixel_noise_px,
        robot_trans_noise_m=noise.robot_trans_noise_m,
        robot_rot_noise_rad=noise.robot_rot_noise_rad,
        huber_k=math.inf,
        reject_outliers=False,
        select_robot_model=False,
    )
    ids = np.arange(len(g.object_points))
    t_err, r_err = [], []
    for _ in range(trials):
        measured, observations = [], []
        for true_flange in poses:
            pixels = g.camera.project_target(g.camera_T_target(true_flange), g.object_points)
            pixels = pixels + rng.normal(0.0, noise.pixel_noise_px, pixels.shape)
            observations.append(Detection(ids, pixels, g.object_points))
            delta = Pose.from_rotvec(
                rng.normal(0.0, noise.robot_rot_noise_rad, 3),
                rng.normal(0.0, noise.robot_trans_noise_m, 3),
            )
            measured.append(true_flange @ delta)
        result = solve_bundle(
            setup=g.setup,
            base_T_flange=measured,
            observations=observations,
            camera=g.camera,
            init_mount=g.mount,
            init_target=g.target_pose,
            options=options,
        )
        t_err.append(result.mount.translation_distance_to(g.mount))
        r_err.append(result.mount.rotation_angle_to(g.mount))
    return math.sqrt(float(np.mean(np.square(t_err)))), math.sqrt(float(np.mean(np.square(r_err))))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=40, help="Monte-Carlo solves per set")
    parser.add_argument("--orderings", type=int, default=50, help="random orderings")
    parser.add_argument("--out", type=Path, default=RESULTS, help="section to write")
    args = parser.parse_args()
    rng = np.random.default_rng(2024)
    scene = make_sim_scene(rng=np.random.default_rng(0))
    points = scene.target.object_points(np.arange(scene.target.n_corners))
    geometry = ViewGeometry(
        setup=Setup.EYE_IN_HAND,
        camera=scene.camera_model,
        object_points=points,
        mount=scene.mount,
        target_pose=scene.target_pose,
        visibility_points=target_outline(scene.target, margin_m=scene.camera.margin_m),
    )
    centre = scene.look_at_point
    bounds = WorkspaceBounds.from_limits(
        (centre[0] - 0.3, centre[0] + 0.3),
        (centre[1] - 0.3, centre[1] + 0.3),
        (centre[2] + 0.4, centre[2] + 0.75),
    )
    drawn = sample_pose_set(800, bounds, centre, rng=np.random.default_rng(1))
    candidates = [p for p in drawn if geometry.sees_target(p) and scene.robot.is_reachable(p)]
    print(f"{len(candidates)} candidates of {len(drawn)} drawn", file=sys.stderr)

    plan = plan_next_best_poses(candidates, MAX_POSES, geometry=geometry)
    nbv_t = [
        _rms_trans(predicted_mount_covariance(geometry, plan.poses[:n]))
        for n in range(1, MAX_POSES + 1)
    ]
    nbv_r = [
        _rms_rot(predicted_mount_covariance(geometry, plan.poses[:n]))
        for n in range(1, MAX_POSES + 1)
    ]
    random_t, random_r, orderings = [], [], []
    for _ in range(args.orderings):
        order = rng.permutation(len(candidates))[:MAX_POSES]
        orderings.append(order)
        chosen = [candidates[i] for i in order]
        covs = [predicted_mount_covariance(geometry, chosen[:n]) for n in range(1, MAX_POSES + 1)]
        random_t.append([_rms_trans(c) for c in covs])
        random_r.append([_rms_rot(c) for c in covs])
    med_t = np.median(np.array(random_t), axis=0)
    med_r = np.median(np.array(random_r), axis=0)

    rows_needed = []
    for count in TARGET_COUNTS:
        goal_t, goal_r = med_t[count - 1], med_r[count - 1]
        rows_needed.append(
            (count, goal_t, _poses_needed(nbv_t, goal_t), goal_r, _poses_needed(nbv_r, goal_r))
        )

    mc_rows = []
    for count in MC_COUNTS:
        nbv_actual = _actual_errors(geometry, list(plan.poses[:count]), args.trials, rng)
        random_actual = []
        for order in orderings[: max(1, args.trials // 8)]:
            random_actual.append(
                _actual_errors(geometry, [candidates[i] for i in order[:count]], 8, rng)
            )
        rand_t = math.sqrt(float(np.mean([a[0] ** 2 for a in random_actual])))
        rand_r = math.sqrt(float(np.mean([a[1] ** 2 for a in random_actual])))
        rand_pred_t = math.sqrt(
            float(np.mean(np.square(np.array(random_t)[: len(random_actual), count - 1])))
        )
        mc_rows.append(
            (count, nbv_t[count - 1], nbv_actual[0], rand_pred_t, rand_t, nbv_actual[1], rand_r)
        )
        print(
            f"n={count}: nbv actual {nbv_actual[0] * 1e3:.3f} mm, random {rand_t * 1e3:.3f} mm",
            file=sys.stderr,
        )

    command = (
        f".venv/bin/python benchmarks/bench_planning.py --trials {args.trials} "
        f"--orderings {args.orderings}"
    )
    if args.out.resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    noise = DEFAULT_NOISE
    lines = [
        "# bench_planning: next-best-pose versus random selection",
        "",
        f"Command: `{command}` at commit {commit()}",
        "",
        f"Machine: {platform.machine()}, CPython {platform.python_version()}. Cell: eye-in-hand "
        f"UR5e (`make_sim_scene(rng=default_rng(0))`), 9x6 chessboard of 30 mm, 1280x720 camera; "
        f"{len(candidates)} candidates (of {len(drawn)} look-at poses drawn around the target, "
        f"reachable and with the whole target in view). Noise: {noise.pixel_noise_px} px corners, "
        f"{noise.robot_trans_noise_m * 1e3:g} mm / {noise.robot_rot_noise_rad * 1e3:g} mrad robot "
        "per axis. Accuracy is the RMS mount error (sqrt of the covariance trace), predicted by "
        "the estimator's Fisher information (`handeye.quality.covariance`); random = median "
        f"over {args.orderings} orderings of the same candidates. Goal: NBV needs half as many poses.",
        "",
        "## Poses needed to reach random selection's accuracy",
        "",
        "| random poses | its predicted translation RMS, mm | NBV poses needed | its predicted rotation RMS, deg | NBV poses needed |",
        "|---:|---:|---:|---:|---:|",
    ]
    for count, goal_t, need_t, goal_r, need_r in rows_needed:
        lines.append(
            f"| {count} | {goal_t * 1e3:.3f} | {need_t if need_t else f'> {MAX_POSES}'} | "
            f"{math.degrees(goal_r):.4f} | {need_r if need_r else f'> {MAX_POSES}'} |"
        )
    lines += [
        "",
        "## Predicted accuracy after n poses",
        "",
        "| n | NBV translation, mm | random translation, mm | NBV rotation, deg | random rotation, deg |",
        "|---:|---:|---:|---:|---:|",
    ]
    for n in (3, 4, 6, 8, 10, 12, 16, 20, 24):
        lines.append(
            f"| {n} | {nbv_t[n - 1] * 1e3:.3f} | {med_t[n - 1] * 1e3:.3f} | "
            f"{math.degrees(nbv_r[n - 1]):.4f} | {math.degrees(med_r[n - 1]):.4f} |"
        )
    lines += [
        "",
        "## Actual error of the bundle adjustment (Monte Carlo)",
        "",
        f"NBV: {args.trials} noisy simulations of its first n poses; random: "
        f"{max(1, args.trials // 8)} orderings x 8 simulations. Known noise levels, no robust "
        "loss, started at the truth.",
        "",
        "| n | NBV predicted, mm | NBV actual, mm | random predicted, mm | random actual, mm | NBV actual, deg | random actual, deg |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for count, pred_t, act_t, rpred_t, ract_t, act_r, ract_r in mc_rows:
        lines.append(
            f"| {count} | {pred_t * 1e3:.3f} | {act_t * 1e3:.3f} | {rpred_t * 1e3:.3f} | "
            f"{ract_t * 1e3:.3f} | {math.degrees(act_r):.4f} | {math.degrees(ract_r):.4f} |"
        )
    lines.append("")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    sys.stdout.write("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
