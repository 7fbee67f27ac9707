"""Knowing when to stop: the 1-sigma stopping rule against a search over the same poses.

Run: .venv/bin/python benchmarks/bench_stopping.py [--seeds N,M] [--cells a,b] [--no-write]
Writes benchmarks/results/bench_stopping.md (`--no-write`: print only); progress per seed on
stderr.

Each seed is a simulated session (`handeye calibrate --sim --plan best`: `SimBackend`, rendered
images, realistic image noise, repeatability and a DH error, the next-best-pose plan over 240
reachable candidates planned with a rough guess of the cell). The goal is `--until-sigma-mm`
/ `--until-sigma-deg` (the mount's 1-sigma as the verdict prints it, with a GOOD verdict).

- Rule: the session with `SigmaStopRule` (`handeye.session.stopping`): the frames it kept
  when it stopped, and the 1-sigma it reported then.
- Search: the same plan captured without a rule (up to `MAX_FRAMES` kept frames; these are the
  candidate poses), then, over orderings of those frames, the shortest prefix whose solve (the
  same `calibrate_dataset`, default options) meets the goal with a GOOD verdict, as the rule
  asks: the plan's own order, the next-best-pose order at the truth (log-det criterion of
  `plan_next_best_poses`, true mount and target pose, the noise levels the solve of all
  frames estimates) and `RANDOM_ORDERS` random order. The fewest over these orders is the
  search's answer (a search, not a proof of the minimum: an exhaustive one is combinatorial).
- Truth: errors against the mount the data determine (`handeye.sim.cells.determined_truth`),
  per axis, as a ratio to the goal.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import shlex
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from handeye.calibration import calibrate_dataset
from handeye.choices import Setup
from handeye.data import Dataset, load_dataset
from handeye.errors import HandEyeError
from handeye.geometry import Pose
from handeye.planning import ViewGeometry, plan_next_best_poses
from handeye.planning.advice import SigmaGoal
from handeye.planning.nbv import DEFAULT_NOISE, NbvCriterion
from handeye.session import SessionStatus, start_capture
from handeye.session.stopping import SigmaStopRule
from handeye.sim.backend import PlanKind, SimBackend, SimSettings
from handeye.sim.cells import determined_truth
from handeye.solvers.bundle import BundleResult

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_stopping.md"
MAX_FRAMES = 30
"""Frames the search captures per seed (the rule's cap too)."""
RANDOM_ORDERS = 1
CELLS = {
    "ur5e-eye-in-hand": (Setup.EYE_IN_HAND, "ur5e"),
    "panda-eye-to-hand": (Setup.EYE_TO_HAND, "panda"),
}


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class SeedResult:
    cell: str
    seed: int
    n_rule: int | None
    n_search: int | None
    search_order: str
    rule_sigma_ratio: float
    error_ratio: np.ndarray
    seconds: float


def _worst_ratio(cal: Any, goal: SigmaGoal) -> float:
    if cal.std_rotation_rad is None:
        return math.inf
    return float(np.nanmax(goal.ratios(cal.std_rotation_rad, cal.std_translation_m)))


def _meets(dataset: Dataset, order: list[int], n: int, goal: SigmaGoal) -> bool:
    subset = dataclasses.replace(dataset, frames=tuple(dataset.frames[i] for i in order[:n]))
    try:
        cal = calibrate_dataset(subset)
    except HandEyeError:
        return False
    return _worst_ratio(cal, goal) <= 1.0 and cal.level.value == "GOOD"


def _fewest(dataset: Dataset, order: list[int], goal: SigmaGoal, below: int) -> int | None:
    """Shortest prefix of `order` meeting the goal, looking only at prefixes < `below`."""
    for n in range(5, min(below, len(order) + 1)):
        if _meets(dataset, order, n, goal):
            return n
    return None


def _truth_orders(backend: SimBackend, dataset: Dataset, cal: Any) -> dict[str, list[int]]:
    scene = backend.scene
    mount, target_pose = determined_truth(
        scene.setup, scene.robot.model, scene.robot.true_model, scene.mount, scene.target_pose
    )
    target = scene.target
    geometry = ViewGeometry(
        setup=scene.setup,
        camera=scene.camera_model,
        object_points=target.object_points(np.arange(target.n_corners)),
        mount=mount,
        target_pose=target_pose,
    )
    noise = cal.refinement.noise if isinstance(cal.refinement, BundleResult) else DEFAULT_NOISE
    poses = [f.base_T_flange for f in dataset.frames]
    orders = {}
    for criterion in (NbvCriterion.LOG_DET,):
        plan = plan_next_best_poses(
            poses,
            len(poses),
            geometry=geometry,
            noise=noise,
            criterion=criterion,
            require_visible=False,
        )
        orders[f"nbv-{criterion.value}"] = list(plan.indices)
    return orders


def _errors(cal: Any, truth: Pose, goal: SigmaGoal) -> np.ndarray:
    d = truth.inverse() @ cal.mount
    rot = np.abs(d.rotvec) / (goal.rotation_rad or math.inf)
    trans = np.abs(cal.mount.translation - truth.translation) / (goal.translation_m or math.inf)
    return np.concatenate([rot, trans])


def run_seed(cell: str, seed: int, goal: SigmaGoal, work: Path) -> SeedResult:
    start = time.perf_counter()
    setup, robot = CELLS[cell]
    settings = SimSettings(setup=setup, robot=robot, seed=seed, plan=PlanKind.BEST)
    rule = SigmaStopRule(goal)
    ruled = start_capture(
        SimBackend(settings),
        work / f"{cell}-{seed}-rule",
        n_poses=MAX_FRAMES,
        max_attempts=3 * MAX_FRAMES,
        stop_rule=rule,
    )
    n_rule = len(ruled.frames) if ruled.status is SessionStatus.GOAL_REACHED else None
    stopped = rule.calibration_for(ruled.folder, len(ruled.frames))
    if stopped is None:
        stopped = calibrate_dataset(load_dataset(ruled.folder))
    backend = SimBackend(settings)
    scene = backend.scene
    truth = determined_truth(
        scene.setup, scene.robot.model, scene.robot.true_model, scene.mount, scene.target_pose
    )[0]
    full = start_capture(
        backend, work / f"{cell}-{seed}-all", n_poses=MAX_FRAMES, max_attempts=3 * MAX_FRAMES
    )
    dataset = load_dataset(full.folder)
    orders = {"plan": list(range(len(dataset.frames)))}
    orders.update(_truth_orders(backend, dataset, calibrate_dataset(dataset)))
    rng = np.random.default_rng(1000 + seed)
    for k in range(RANDOM_ORDERS):
        orders[f"random-{k}"] = [int(i) for i in rng.permutation(len(dataset.frames))]
    best, best_order = MAX_FRAMES + 1, "none"
    for name, order in orders.items():
        n = _fewest(dataset, order, goal, best)
        if n is not None and n < best:
            best, best_order = n, name
    return SeedResult(
        cell=cell,
        seed=seed,
        n_rule=n_rule,
        n_search=None if best > MAX_FRAMES else best,
        search_order=best_order,
        rule_sigma_ratio=_worst_ratio(stopped, goal),
        error_ratio=_errors(stopped, truth, goal),
        seconds=time.perf_counter() - start,
    )


def _table(results: list[SeedResult], goal: SigmaGoal) -> list[str]:
    lines = [
        "| cell | seeds | goal reached | poses, rule (median, range) | poses, search (median, "
        "range) | rule / search (max) | rule within 20 % | reported 1-sigma / goal at stop (max) "
        "| RMS error / goal, rotation | RMS error / goal, translation | error <= 2 goal, every "
        "axis |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cell in CELLS:
        rows = [r for r in results if r.cell == cell]
        if not rows:
            continue
        both = [r for r in rows if r.n_rule is not None and r.n_search is not None]
        rule_n = [r.n_rule for r in rows if r.n_rule is not None]
        search_n = [r.n_search for r in rows if r.n_search is not None]
        ratios = [r.n_rule / r.n_search for r in both]  # type: ignore[operator]
        within = sum(1 for x in ratios if x <= 1.2)
        errors = np.array([r.error_ratio for r in rows])
        rms = np.sqrt(np.mean(errors**2, axis=0))
        ok = sum(1 for r in rows if bool(np.all(r.error_ratio <= 2.0)))
        lines.append(
            f"| {cell} | {len(rows)} | {len(rule_n)}/{len(rows)} | "
            f"{np.median(rule_n):.0f} ({min(rule_n)}-{max(rule_n)}) | "
            f"{np.median(search_n):.0f} ({min(search_n)}-{max(search_n)}) | "
            f"{max(ratios):.2f} | {within}/{len(both)} | "
            f"{max(r.rule_sigma_ratio for r in rows):.2f} | "
            f"{float(np.sqrt(np.mean(rms[:3] ** 2))):.2f} | "
            f"{float(np.sqrt(np.mean(rms[3:] ** 2))):.2f} | {ok}/{len(rows)} |"
        )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seeds", default="8,4", help="seeds per cell, in --cells order (one number: every cell)"
    )
    parser.add_argument("--cells", default=",".join(CELLS))
    parser.add_argument("--sigma-mm", type=float, default=0.1)
    parser.add_argument("--sigma-deg", type=float, default=0.01)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    goal = SigmaGoal(
        translation_m=args.sigma_mm / 1000.0, rotation_rad=math.radians(args.sigma_deg)
    )
    cells = args.cells.split(",")
    counts = [int(n) for n in str(args.seeds).split(",")]
    counts = counts * len(cells) if len(counts) == 1 else counts
    results: list[SeedResult] = []
    with tempfile.TemporaryDirectory() as tmp:
        for cell, n_seeds in zip(cells, counts, strict=True):
            for seed in range(n_seeds):
                r = run_seed(cell, seed, goal, Path(tmp))
                results.append(r)
                sys.stderr.write(
                    f"{cell} seed {seed}: rule {r.n_rule}, search {r.n_search} ({r.search_order}), "
                    f"reported/goal {r.rule_sigma_ratio:.2f}, max error/goal "
                    f"{float(np.max(r.error_ratio)):.2f}, {r.seconds:.0f} s\n"
                )
    per_seed = [
        f"| {r.cell} | {r.seed} | {r.n_rule} | {r.n_search} ({r.search_order}) | "
        f"{r.rule_sigma_ratio:.2f} | {float(np.max(r.error_ratio[:3])):.2f} | "
        f"{float(np.max(r.error_ratio[3:])):.2f} |"
        for r in results
    ]
    command = "benchmarks/bench_stopping.py " + shlex.join(sys.argv[1:])
    text = "\n".join(
        [
            "## Stopping rule (bench_stopping)",
            "",
            f"`.venv/bin/python {command.strip()}` on {platform.machine()}, Python "
            f"{platform.python_version()}. Goal: the mount's 1-sigma as the verdict prints it "
            "(root sum of squares over the axes) at most "
            f"{args.sigma_mm:g} mm and {args.sigma_deg:g} deg; seeds per cell {args.seeds}; "
            f"`handeye calibrate --sim --plan best` sessions capped at {MAX_FRAMES} frames. "
            "Search: the shortest prefix meeting the goal (with a GOOD verdict, as the rule) over "
            f"the plan's order, the truth's next-best-pose order (log-det) and {RANDOM_ORDERS} "
            "random order of the same captured poses. Errors against the determined mount, per "
            "axis, over the goal.",
            "",
            *_table(results, goal),
            "",
            "| cell | seed | poses, rule | poses, search (order) | reported 1-sigma / goal | "
            "max rotation error / goal | max translation error / goal |",
            "|---|---|---|---|---|---|---|",
            *per_seed,
        ]
    )
    print(text)
    if not args.no_write:
        RESULTS.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
