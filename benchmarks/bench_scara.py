"""SCARA and gantry calibration: what one-axis and translation-only motions determine, with priors.

Run: .venv/bin/python benchmarks/bench_scara.py [--seeds N] [--no-write]
Writes the section benchmarks/results/bench_scara.md (`--no-write`: print only) and prints it;
progress per case goes to stderr.

Each scene is a corner-level simulated cell (`handeye.sim.cells.motion_cell`, seed s:
`default_rng(s)`): an Epson GX4-C351S SCARA (`handeye.kinematics.scara`) or a desktop Cartesian
gantry, 20 views of a 8x5 chessboard (20 mm squares) with the whole board in the image, 0.05 px
corner noise, robot repeatability from the Epson datasheet (+-0.01 mm in the plane and along z,
+-0.005 deg about z; as 1-sigma 0.0031 mm in x, y, 0.0038 mm in z, 0.0019 deg per axis, ISO
9283 3.2 and 2.6 sigma) per move. The default solve
runs (`prepare_frames` then `fit_prepared`, solver bundle): the motion class is detected, the
closed forms are skipped, the bundle starts from the class's own solution and holds what the
data leave open by a gauge.

Priors are a measurement with its own error: the true value plus a draw of N(0, std), with
std 0.05 mm (a touch probe) or 0.5 mm (a ruler): eye-in-hand on
`base_T_target.translation_z` (the height of the target origin in the base frame),
eye-to-hand on `flange_T_target.translation_z` (the target's offset along the flange axis); the
gantry on all three translations of `base_T_target`.

Columns: per mount parameter the RMS error over the seeds (mm, deg; "open" where the data
leave it undetermined and the bundle names it in `unobservable`, its std null); the mount's
RMS position error (RSS of the determined translations) and rotation angle; over every
determined parameter and seed, the fraction of errors within 2 reported sigma and RMS(error /
sigma) (about 1 for an honest error bar); and which parameters the result named unobservable.
"""

from __future__ import annotations

import argparse
import logging
import platform
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from stamp import commit

from handeye.calibration import CalibrationOptions, fit_prepared
from handeye.calibration.prepare import prepare_frames
from handeye.choices import Setup
from handeye.data.priors import ParameterPrior, parameter_names
from handeye.geometry import Pose
from handeye.kinematics.scara import DESKTOP_GANTRY, EPSON_GX4_C351S, GantryModel, ScaraModel
from handeye.sim.cells import motion_cell
from handeye.sim.planar import planar_board
from handeye.solvers.bundle import BundleOptions, BundleResult

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_scara.md"
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Case:
    """One row: a robot, a setup and the priors given."""

    label: str
    robot: ScaraModel | GantryModel
    setup: Setup
    prior_names: tuple[str, ...]
    prior_std_m: float


CASES = (
    Case("SCARA eye-in-hand, no prior", EPSON_GX4_C351S, Setup.EYE_IN_HAND, (), 0.0),
    Case(
        "SCARA eye-in-hand, prior 0.05 mm",
        EPSON_GX4_C351S,
        Setup.EYE_IN_HAND,
        ("base_T_target.translation_z",),
        5e-5,
    ),
    Case(
        "SCARA eye-in-hand, prior 0.5 mm",
        EPSON_GX4_C351S,
        Setup.EYE_IN_HAND,
        ("base_T_target.translation_z",),
        5e-4,
    ),
    Case("SCARA eye-to-hand, no prior", EPSON_GX4_C351S, Setup.EYE_TO_HAND, (), 0.0),
    Case(
        "SCARA eye-to-hand, prior 0.05 mm",
        EPSON_GX4_C351S,
        Setup.EYE_TO_HAND,
        ("flange_T_target.translation_z",),
        5e-5,
    ),
    Case("gantry eye-in-hand, no prior", DESKTOP_GANTRY, Setup.EYE_IN_HAND, (), 0.0),
    Case(
        "gantry eye-in-hand, priors 0.05 mm",
        DESKTOP_GANTRY,
        Setup.EYE_IN_HAND,
        tuple(f"base_T_target.translation_{a}" for a in AXES),
        5e-5,
    ),
)


@dataclass(frozen=True)
class Outcome:
    """One seed of one case: errors and stds of the 6 mount parameters (w rad, v m)."""

    error: np.ndarray
    std: np.ndarray
    unobservable: tuple[str, ...]
    seconds: float


def _truth_value(name: str, mount: Pose, target: Pose) -> float:
    names = parameter_names_any(name)
    index = names.index(name)
    pose = mount if index < 6 else target
    return float(pose.translation[index % 3])


def parameter_names_any(name: str) -> tuple[str, ...]:
    """The parameter names of the setup that solves `name`'s transform."""
    for setup in Setup:
        names = parameter_names(setup)
        if name in names:
            return names
    raise KeyError(name)


def run_seed(case: Case, seed: int) -> Outcome:
    """Simulate, solve and score one seed."""
    cell = motion_cell(rng=np.random.default_rng(seed), setup=case.setup, robot=case.robot)
    noise = np.random.default_rng(10_000 + seed)
    priors = tuple(
        ParameterPrior(
            parameter=name,
            value=_truth_value(name, cell.mount, cell.target_pose)
            + float(noise.normal(0.0, case.prior_std_m)),
            std=case.prior_std_m,
        )
        for name in case.prior_names
    )
    prepared = prepare_frames(
        setup=case.setup,
        target=planar_board(),
        camera=cell.camera,
        base_T_flange=cell.base_T_flange,
        corners=cell.detections,
        workers=1,
    )
    start = time.perf_counter()
    fit = fit_prepared(prepared, CalibrationOptions(bundle=BundleOptions(priors=priors)))
    seconds = time.perf_counter() - start
    ref = fit.refinement
    if not isinstance(ref, BundleResult):  # pragma: no cover - the default solver is the bundle
        msg = "expected a bundle result"
        raise TypeError(msg)
    # Covariance convention: X_true = (Exp(w) R^, t^ + v), so the error of the estimate is -w.
    w = Pose(cell.mount.rotation @ ref.mount.rotation.T, np.zeros(3)).rotvec
    error = np.concatenate([-w, ref.mount.translation - cell.mount.translation])
    std = np.concatenate([ref.std_rot_rad, ref.std_trans_m])
    return Outcome(
        error=error,
        std=std,
        unobservable=tuple(u.parameter for u in ref.unobservable),
        seconds=seconds,
    )


def _row(case: Case, outcomes: list[Outcome]) -> str:
    err = np.array([o.error for o in outcomes])
    std = np.array([o.std for o in outcomes])
    determined = np.all(np.isfinite(std), axis=0)
    cells = []
    for k in range(6):
        if not determined[k]:
            cells.append("open")
            continue
        rms = float(np.sqrt(np.mean(err[:, k] ** 2)))
        cells.append(f"{np.degrees(rms):.4f}" if k < 3 else f"{1e3 * rms:.4f}")
    trans = err[:, 3:][:, determined[3:]]
    pos = float(np.sqrt(np.mean(np.sum(trans**2, axis=1)))) if trans.size else float("nan")
    angle = float(np.sqrt(np.mean(np.sum(err[:, :3] ** 2, axis=1))))
    z = (err / std)[:, determined]
    within = float(np.mean(np.abs(z) <= 2.0))
    z_rms = float(np.sqrt(np.mean(z**2)))
    named = Counter(n for o in outcomes for n in o.unobservable)
    named_text = ", ".join(f"{n} ({c}/{len(outcomes)})" for n, c in sorted(named.items())) or "-"
    seconds = float(np.mean([o.seconds for o in outcomes]))
    return (
        f"| {case.label} | {' | '.join(cells[3:])} | {' | '.join(cells[:3])} | {1e3 * pos:.4f} | "
        f"{np.degrees(angle):.4f} | {100 * within:.0f} % | {z_rms:.2f} | {named_text} | "
        f"{seconds:.1f} |"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds per case (default 20)")
    parser.add_argument(
        "--no-write",
        action="store_true",
        help=f"print only (default: also write {RESULTS.relative_to(ROOT)})",
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    rows = []
    for case in CASES:
        outcomes = []
        for seed in range(args.seeds):
            outcomes.append(run_seed(case, seed))
            print(f"{case.label}: seed {seed + 1}/{args.seeds}", file=sys.stderr)
        rows.append(_row(case, outcomes))
    command = f".venv/bin/python benchmarks/bench_scara.py --seeds {args.seeds}"
    lines = [
        "## SCARA and gantry: one-axis and translation-only motions (bench_scara.py)",
        "",
        f"Command: `{command}` at commit {commit()} ({platform.python_version()}, "
        f"{args.seeds} seeds per row). Cells, priors and columns: the script's docstring. "
        "Errors are RMS over the seeds of the mount parameters in the parent frame (flange for "
        "`flange_T_camera`, base for `base_T_camera`); tx, ty, tz in mm, rx, ry, rz in deg; "
        "`open`: not determined by the data (named in `unobservable`, std null).",
        "",
        "| case | tx | ty | tz | rx | ry | rz | position RMS mm | rotation RMS deg | "
        "within 2 sigma | RMS err/sigma | unobservable | solve s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        RESULTS.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
