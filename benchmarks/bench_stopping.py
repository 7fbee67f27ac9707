"""Knowing when to stop: the 1-sigma stopping rule against a search over other orders.

Run: .venv/bin/python benchmarks/bench_stopping.py [--seeds N,M] [--cells a,b]
    [--random-orders K] [--sigma-mm X] [--sigma-deg Y] [--no-write | --out FILE]
Writes benchmarks/results/bench_stopping.md (`--no-write`: print only); progress per seed on
stderr.

Each seed is a simulated session (`handeye calibrate --sim --plan best`: `SimBackend`, rendered
images, realistic image noise, repeatability and a DH error, the next-best-pose plan over 240
reachable candidates planned with a rough guess of the cell). The goal is `--until-sigma-mm`
/ `--until-sigma-deg` (the mount's 1-sigma as the verdict prints it, with a GOOD verdict).

- Rule: the session with `SigmaStopRule` (`handeye.session.stopping`): the frames it kept
  when it stopped, the 1-sigma it reported then and its actual error.
- Search (the reference): the same plan captured without a rule (up to `MAX_FRAMES` kept
  frames, the candidate poses), then every prefix (5 frames and more) of orderings of those
  frames OTHER than the plan's own order, each solved with `calibrate_dataset` (default
  options): `--random-orders` random orders (default 5; `default_rng(1000 + seed)`) and the
  next-best-pose order at the truth (log-det criterion of `plan_next_best_poses`, true mount
  and target pose, the noise levels the solve of all frames estimates). The plan's order is
  left out of the search: on it the rule and a search that asks the rule's question are the
  same scan of the same frames.
- Two questions per prefix: (a) reported: its 1-sigma within the goal with a GOOD verdict
  (the rule's own question); (b) actual: its error against the mount the data determine
  (`handeye.sim.cells.determined_truth`) within the goal, rotation angle <= the rotation goal
  and translation distance <= the translation goal. Per order, (a) is the first prefix that
  meets it; (b) is the first prefix from which every longer prefix of that order meets it
  ("settled"; the first prefix that meets it by chance is in the per-seed table too). The
  search's answer to each is the fewest frames over the other orders: a search, not the
  minimum over all subsets (that is combinatorial).
- The plan's own order is scored by (b) too: the frames the rule's order needs by the truth.
- Adaptive: the same rule on `handeye calibrate --sim --plan adaptive` (the same candidates,
  each next pose from the solve so far), side by side with `--plan best` and the search.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from stamp import commit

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
RANDOM_ORDERS = 5
"""Random orders of the captured frames in the search (default of --random-orders)."""
MIN_PREFIX = 5
CELLS = {
    "ur5e-eye-in-hand": (Setup.EYE_IN_HAND, "ur5e"),
    "panda-eye-to-hand": (Setup.EYE_TO_HAND, "panda"),
}


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class OrderScan:
    """One order's prefixes: the first meeting the goal by the reported sigma, by the error."""

    by_sigma: int | None
    by_error_first: int | None
    by_error_settled: int | None


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class SeedResult:
    cell: str
    seed: int
    n_rule: int | None
    scans: dict[str, OrderScan]
    rule_sigma_ratio: float
    rule_error_ratio: tuple[float, float]
    """Rotation angle and translation distance at the rule's stop, over the goal."""
    seconds: float
    adaptive: Stop
    """The same rule on `--plan adaptive`."""

    def best(self, key: str) -> tuple[int | None, str]:
        """Fewest frames over the orders other than the plan's, and the order's name."""
        found = [
            (getattr(scan, key), name)
            for name, scan in self.scans.items()
            if name != "plan" and getattr(scan, key) is not None
        ]
        if not found:
            return None, "none"
        return min(found)

    def median(self, key: str) -> float:
        """Median frames over the orders other than the plan's (inf: not met within them)."""
        values = [
            math.inf if getattr(scan, key) is None else float(getattr(scan, key))
            for name, scan in self.scans.items()
            if name != "plan"
        ]
        return float(np.median(values))


def _worst_ratio(cal: Any, goal: SigmaGoal) -> float:
    if cal.std_rotation_rad is None:
        return math.inf
    return float(np.nanmax(goal.ratios(cal.std_rotation_rad, cal.std_translation_m)))


def _error_ratio(cal: Any, truth: Pose, goal: SigmaGoal) -> tuple[float, float]:
    """(rotation angle, translation distance) of the mount against the truth, over the goal."""
    rot = float(cal.mount.rotation_angle_to(truth)) / (goal.rotation_rad or math.inf)
    trans = float(cal.mount.translation_distance_to(truth)) / (goal.translation_m or math.inf)
    return rot, trans


def _scan(dataset: Dataset, order: list[int], goal: SigmaGoal, truth: Pose) -> OrderScan:
    """Solve every prefix of `order` (MIN_PREFIX frames and more) and read both questions."""
    sigma_ok: list[bool] = []
    error_ok: list[bool] = []
    for n in range(MIN_PREFIX, len(order) + 1):
        subset = dataclasses.replace(dataset, frames=tuple(dataset.frames[i] for i in order[:n]))
        try:
            cal = calibrate_dataset(subset)
        except HandEyeError:
            sigma_ok.append(False)
            error_ok.append(False)
            continue
        sigma_ok.append(_worst_ratio(cal, goal) <= 1.0 and cal.level.value == "GOOD")
        error_ok.append(max(_error_ratio(cal, truth, goal)) <= 1.0)
    first_sigma = next((MIN_PREFIX + k for k, ok in enumerate(sigma_ok) if ok), None)
    first_error = next((MIN_PREFIX + k for k, ok in enumerate(error_ok) if ok), None)
    settled = None
    for k in range(len(error_ok) - 1, -1, -1):
        if not error_ok[k]:
            break
        settled = MIN_PREFIX + k
    return OrderScan(by_sigma=first_sigma, by_error_first=first_error, by_error_settled=settled)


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


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class Stop:
    """One session with the stopping rule: where it stopped and how it judged itself."""

    n: int | None
    """Frames kept when the goal was reached (None: not within `MAX_FRAMES`)."""
    level: str
    sigma_ratio: float
    error_ratio: tuple[float, float]
    seconds: float


def _session(
    cell: str, seed: int, goal: SigmaGoal, work: Path, kind: PlanKind, truth: Pose
) -> Stop:
    """`handeye calibrate --sim --plan KIND --until-sigma-...` capped at `MAX_FRAMES`."""
    start = time.perf_counter()
    setup, robot = CELLS[cell]
    backend = SimBackend(SimSettings(setup=setup, robot=robot, seed=seed, plan=kind))
    rule = SigmaStopRule(goal)
    plan = (
        backend.adaptive_plan(goal, rule.latest, max_poses=3 * MAX_FRAMES)
        if kind is PlanKind.ADAPTIVE
        else None
    )
    ruled = start_capture(
        backend,
        work / f"{cell}-{seed}-{kind.value}",
        n_poses=MAX_FRAMES,
        max_attempts=3 * MAX_FRAMES,
        stop_rule=rule,
        plan=plan,
    )
    stopped = rule.calibration_for(ruled.folder, len(ruled.frames))
    if stopped is None:
        stopped = calibrate_dataset(load_dataset(ruled.folder))
    return Stop(
        n=len(ruled.frames) if ruled.status is SessionStatus.GOAL_REACHED else None,
        level=stopped.level.value,
        sigma_ratio=_worst_ratio(stopped, goal),
        error_ratio=_error_ratio(stopped, truth, goal),
        seconds=time.perf_counter() - start,
    )


def run_seed(cell: str, seed: int, goal: SigmaGoal, work: Path, n_random: int) -> SeedResult:
    start = time.perf_counter()
    setup, robot = CELLS[cell]
    settings = SimSettings(setup=setup, robot=robot, seed=seed, plan=PlanKind.BEST)
    backend = SimBackend(settings)
    scene = backend.scene
    truth = determined_truth(
        scene.setup, scene.robot.model, scene.robot.true_model, scene.mount, scene.target_pose
    )[0]
    ruled = _session(cell, seed, goal, work, PlanKind.BEST, truth)
    adaptive = _session(cell, seed, goal, work, PlanKind.ADAPTIVE, truth)
    backend = SimBackend(settings)
    full = start_capture(
        backend, work / f"{cell}-{seed}-all", n_poses=MAX_FRAMES, max_attempts=3 * MAX_FRAMES
    )
    dataset = load_dataset(full.folder)
    orders = {"plan": list(range(len(dataset.frames)))}
    orders.update(_truth_orders(backend, dataset, calibrate_dataset(dataset)))
    rng = np.random.default_rng(1000 + seed)
    for k in range(n_random):
        orders[f"random-{k}"] = [int(i) for i in rng.permutation(len(dataset.frames))]
    scans = {name: _scan(dataset, order, goal, truth) for name, order in orders.items()}
    return SeedResult(
        cell=cell,
        seed=seed,
        n_rule=ruled.n,
        scans=scans,
        rule_sigma_ratio=ruled.sigma_ratio,
        rule_error_ratio=ruled.error_ratio,
        seconds=time.perf_counter() - start,
        adaptive=adaptive,
    )


def _range(values: list[int]) -> str:
    if not values:
        return "-"
    return f"{np.median(values):.0f} ({min(values)}-{max(values)})"


def _ratios(rows: list[SeedResult], key: str) -> str:
    """Rule / search over the seeds where both stop: min-max, and how many are <= 1.2."""
    pairs = [(r.n_rule, r.best(key)[0]) for r in rows]
    ratios = [a / b for a, b in pairs if a is not None and b is not None]
    never = sum(1 for a, b in pairs if a is not None and b is None)
    if not ratios:
        return f"- | 0/0 (search never: {never})"
    text = (
        f"{min(ratios):.2f}-{max(ratios):.2f} | {sum(1 for x in ratios if x <= 1.2)}/{len(ratios)}"
    )
    return text + (f" (search never within {MAX_FRAMES}: {never})" if never else "")


def _table(results: list[SeedResult]) -> list[str]:
    lines = [
        "| cell | seeds | rule reached the goal | poses, rule (median, range) | poses, search by "
        "reported sigma | rule / search by reported sigma (min-max) | rule <= 1.2 x that search "
        "| poses, search by actual error (settled) | rule / search by actual error (min-max) | "
        "rule <= 1.2 x that search | rule's stop: actual error within the goal | reported "
        "1-sigma / goal at stop (max) | RMS error / goal at stop, rotation, translation |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cell in CELLS:
        rows = [r for r in results if r.cell == cell]
        if not rows:
            continue
        rule_n = [r.n_rule for r in rows if r.n_rule is not None]
        sigma_n = [n for n in (r.best("by_sigma")[0] for r in rows) if n is not None]
        error_n = [n for n in (r.best("by_error_settled")[0] for r in rows) if n is not None]
        errors = np.array([r.rule_error_ratio for r in rows])
        rms = np.sqrt(np.mean(errors**2, axis=0))
        within = sum(1 for r in rows if max(r.rule_error_ratio) <= 1.0)
        lines.append(
            f"| {cell} | {len(rows)} | {len(rule_n)}/{len(rows)} | {_range(rule_n)} | "
            f"{_range(sigma_n)} | {_ratios(rows, 'by_sigma')} | {_range(error_n)} | "
            f"{_ratios(rows, 'by_error_settled')} | {within}/{len(rows)} | "
            f"{max(r.rule_sigma_ratio for r in rows):.2f} | {rms[0]:.2f}, {rms[1]:.2f} |"
        )
    return lines


def _frames(values: list[int | None]) -> str:
    """Sum over the seeds, capped ones counted at the cap (and how many)."""
    capped = sum(1 for v in values if v is None)
    total = sum(MAX_FRAMES if v is None else v for v in values)
    return f"{total}" + (f" ({capped} capped at {MAX_FRAMES})" if capped else "")


def _span(values: list[float]) -> str:
    """min-max, or "-" where no seed reached the goal (the search found no order either)."""
    return f"{min(values):.2f}-{max(values):.2f}" if values else "-"


def _adaptive_rows(label: str, rows: list[SeedResult]) -> str:
    best = [r.n_rule for r in rows]
    ada = [r.adaptive.n for r in rows]
    total_best = sum(MAX_FRAMES if v is None else v for v in best)
    total_ada = sum(MAX_FRAMES if v is None else v for v in ada)
    search = [r.best("by_sigma")[0] for r in rows]
    ratios = [(MAX_FRAMES if a is None else a) / s for a, s in zip(ada, search, strict=True) if s]
    near = sum(1 for x in ratios if x <= 1.1)
    good = sum(1 for r in rows if r.adaptive.n is not None and r.adaptive.level == "GOOD")
    worst = np.max([r.adaptive.error_ratio for r in rows], axis=0)
    within = sum(1 for r in rows if max(r.adaptive.error_ratio) <= 2.0)
    return (
        f"| {label} | {len(rows)} | {_frames(best)} | {_frames(ada)} | "
        f"{total_ada / total_best:.2f} | {_span(ratios)} | "
        f"{near}/{len(ratios)} | {good}/{len(rows)} | {within}/{len(rows)} | "
        f"{worst[0]:.2f}, {worst[1]:.2f} |"
    )


def _adaptive_table(results: list[SeedResult]) -> list[str]:
    lines = [
        "| cells | seeds | frames to the goal, `--plan best` (sum) | frames, `--plan adaptive` "
        "(sum) | adaptive / best, summed | adaptive / search by reported sigma, per seed "
        "(min-max) | adaptive <= 1.1 x the search | adaptive stops GOOD at the goal | "
        "adaptive stop within 2 x the goal of the truth | largest error / goal at the "
        "adaptive stop (rotation, translation) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cell in CELLS:
        rows = [r for r in results if r.cell == cell]
        if rows:
            lines.append(_adaptive_rows(cell, rows))
    if len({r.cell for r in results}) > 1:
        lines.append(_adaptive_rows("all", results))
    return lines


def _adaptive_seed_row(r: SeedResult) -> str:
    a = r.adaptive
    n = f"> {MAX_FRAMES}" if a.n is None else str(a.n)
    search = r.best("by_sigma")[0]
    return (
        f"| {r.cell} | {r.seed} | {r.n_rule if r.n_rule is not None else f'> {MAX_FRAMES}'} | "
        f"{n} | {search if search is not None else f'> {MAX_FRAMES}'} | {a.level} | "
        f"{a.sigma_ratio:.2f} | {a.error_ratio[0]:.2f} | {a.error_ratio[1]:.2f} | "
        f"{a.seconds:.0f} |"
    )


def _seed_row(r: SeedResult) -> str:
    def best(key: str) -> str:
        n, name = r.best(key)
        return f"> {MAX_FRAMES}" if n is None else f"{n} ({name})"

    def median(key: str) -> str:
        value = r.median(key)
        return f"> {MAX_FRAMES}" if math.isinf(value) else f"{value:g}"

    plan = r.scans["plan"].by_error_settled
    return (
        f"| {r.cell} | {r.seed} | {r.n_rule} | {best('by_sigma')} | {median('by_sigma')} | "
        f"{best('by_error_settled')} | {median('by_error_settled')} | {best('by_error_first')} | "
        f"{plan if plan is not None else f'> {MAX_FRAMES}'} | {r.rule_sigma_ratio:.2f} | "
        f"{r.rule_error_ratio[0]:.2f} | {r.rule_error_ratio[1]:.2f} |"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seeds", default="8,4", help="seeds per cell, in --cells order (one number: every cell)"
    )
    parser.add_argument("--cells", default=",".join(CELLS))
    parser.add_argument("--sigma-mm", type=float, default=0.1)
    parser.add_argument("--sigma-deg", type=float, default=0.01)
    parser.add_argument(
        "--random-orders",
        type=int,
        default=RANDOM_ORDERS,
        help=f"random orders in the search (default {RANDOM_ORDERS})",
    )
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--out", type=Path, default=RESULTS, help="section to write")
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
                r = run_seed(cell, seed, goal, Path(tmp), args.random_orders)
                results.append(r)
                sys.stderr.write(
                    f"{cell} seed {seed}: rule {r.n_rule}, search by sigma "
                    f"{r.best('by_sigma')}, by error {r.best('by_error_settled')}, plan by "
                    f"error {r.scans['plan'].by_error_settled}, reported/goal "
                    f"{r.rule_sigma_ratio:.2f}, error/goal at stop "
                    f"{r.rule_error_ratio[0]:.2f}, {r.rule_error_ratio[1]:.2f}, adaptive "
                    f"{r.adaptive.n} ({r.adaptive.level}, error/goal "
                    f"{r.adaptive.error_ratio[0]:.2f}, {r.adaptive.error_ratio[1]:.2f}), "
                    f"{r.seconds:.0f} s\n"
                )
    command = (
        f".venv/bin/python benchmarks/bench_stopping.py --seeds {args.seeds} --cells "
        f"{args.cells} --sigma-mm {args.sigma_mm:g} --sigma-deg {args.sigma_deg:g} "
        f"--random-orders {args.random_orders}"
    )
    if args.out.resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    text = "\n".join(
        [
            "## Stopping rule (bench_stopping)",
            "",
            f"Command: `{command}` at commit {commit()} on {platform.machine()}, Python "
            f"{platform.python_version()}.",
            "",
            "Goal: the mount's 1-sigma as the verdict prints it (root sum of squares over the "
            f"axes) at most {args.sigma_mm:g} mm and {args.sigma_deg:g} deg; seeds per cell "
            f"{args.seeds} (0, 1, ...); `handeye calibrate --sim --plan best` sessions capped at "
            f"{MAX_FRAMES} frames.",
            "",
            f"Search (the reference): the {MAX_FRAMES} frames the same plan captures without a "
            f"rule, in {args.random_orders} random orders and the next-best-pose order at the "
            "truth (log-det, true mount and target pose); NOT the plan's own order, on which "
            "the rule and the search would scan the same frames the same way. Every prefix of "
            f"{MIN_PREFIX} frames or more of each order is solved with `calibrate_dataset`; the "
            "search's answer is the fewest frames over those orders that meet the goal, judged "
            "two ways: by the reported 1-sigma (within the goal, with a GOOD verdict: the rule's "
            "own question) and by the actual error against the mount the data determine "
            "(rotation angle and translation distance within the goal, for that prefix and "
            "every longer one of its order: settled). It is a search over these orders, not the "
            "minimum over all subsets of the frames. Rule / search > 1: the rule used more "
            "frames than the search; < 1: fewer (then see whether its stop meets the goal by "
            "the actual error). Error / goal: rotation angle over the rotation goal, translation "
            "distance over the translation goal.",
            "",
            *_table(results),
            "",
            "Per seed: the search's answer (the best other order, named) and the median over the "
            "other orders, for each question; the first prefix within the goal by the actual "
            "error (not settled: one draw of the noise can land within the goal early, and the "
            "best of several orders picks such draws); and the plan's own order judged by the "
            "actual error.",
            "",
            "| cell | seed | poses, rule | search by reported sigma (order) | median other order, "
            "reported sigma | search by actual error, settled (order) | median other order, "
            "actual error settled | search by actual error, first prefix within (order) | "
            "plan's own order by actual error, settled | reported 1-sigma / goal at stop | "
            "rotation error / goal at stop | translation error / goal at stop |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
            *(_seed_row(r) for r in results),
            "",
            "### The adaptive plan (`--plan adaptive`)",
            "",
            "The same cells, seeds and goal with `handeye calibrate --sim --plan adaptive`: the "
            "same 240 candidates as `--plan best`, each next pose chosen from the solve of the "
            "frames kept so far (`handeye.planning.adaptive`: the bundle's information at the "
            "solved mount with the fitted noise, the DH entries the session can identify when "
            "joints are recorded, and the frame jackknife's inflation the model predicts for "
            "the design, scaled by the misfit the last jackknife measured). A session that "
            f"does not reach the goal counts {MAX_FRAMES} frames. Error / goal: rotation angle "
            "and translation distance to the mount the data determine over the goal (each "
            "bounds every axis's error).",
            "",
            *_adaptive_table(results),
            "",
            "| cell | seed | frames, best | frames, adaptive | search by reported sigma | "
            "adaptive verdict | reported 1-sigma / goal at stop | rotation error / goal | "
            "translation error / goal | adaptive session, s |",
            "|---|---|---|---|---|---|---|---|---|---|",
            *(_adaptive_seed_row(r) for r in results),
        ]
    )
    print(text)
    if not args.no_write:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
