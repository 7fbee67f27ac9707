"""Held-out reprojection error of every solver on the real data sets (`handeye evaluate`).

- `tabb_rwhec_ds1` (eye-in-hand, 88 frames), 5-fold cross-validation;
- `industrial_calibration_charuco_eye_to_hand` (eye-to-hand, 16 frames), leave-one-out.

Each data set is imported into a temporary folder, its corners detected and the intrinsics
calibrated from its own images (`handeye.calibration.prepare`), then `handeye.validation.crossval.cross_validate`
(what `handeye evaluate` runs) fits every candidate on the training frames and predicts the
held-out frames' corners through their measured robot poses. Also reported: the default
bundle's choice on all frames (noise levels, robot model, rejected frames), as `handeye solve`
makes it.

Run: .venv/bin/python benchmarks/bench_realdata.py [--out FILE]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from stamp import commit

from handeye.calibration import fit_prepared
from handeye.calibration.doctor import examine
from handeye.calibration.prepare import prepare_dataset
from handeye.io.importers import import_dataset
from handeye.solvers.bundle import BundleResult
from handeye.targets.base import Detection
from handeye.validation.crossval import cross_validate

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
RESULTS = Path(__file__).resolve().parent / "results" / "bench_realdata.md"
SETS = (
    ("tabb_rwhec_ds1", "tabb", 5),
    ("industrial_calibration_charuco_eye_to_hand", "industrial-calibration", 0),
)


def evaluate(name: str, kind: str, folds: int) -> list[str]:
    source = DATA / name
    if not source.is_dir():
        return [f"### {name}", "", f"not found at {source}; skipped", ""]
    with tempfile.TemporaryDirectory() as tmp:
        dataset = import_dataset(kind, source, Path(tmp) / "set")
        t0 = time.perf_counter()
        prepared = prepare_dataset(dataset)
        t_prep = time.perf_counter() - t0
    keep = [i for i, d in enumerate(prepared.detections) if isinstance(d, Detection)]
    camera = prepared.camera
    if camera is None:
        return [f"### {name}", "", "no camera model; skipped", ""]
    k = len(keep) if folds == 0 else folds
    t0 = time.perf_counter()
    cv = cross_validate(prepared, folds=None if folds == 0 else folds, processes=2)
    t_cv = time.perf_counter() - t0
    full = fit_prepared(examine(prepared).prepared).refinement
    assert isinstance(full, BundleResult)
    classic = [s for s in cv.solvers if s.name not in ("hybrid", "bundle", "bundle-intrinsics")]
    best = min(classic, key=lambda s: s.heldout_rmse_px)
    lines = [
        f"### {name} ({prepared.setup.value}, {len(keep)} frames, "
        f"{'leave-one-out' if folds == 0 else f'{k}-fold'})",
        "",
        f"Intrinsics calibrated from the images: fx {camera.fx:.1f}, fy {camera.fy:.1f}, "
        f"cx {camera.cx:.1f}, cy {camera.cy:.1f}. Detection + intrinsics {t_prep:.1f} s, "
        f"cross-validation {t_cv:.1f} s.",
        "",
        "| solver | held-out RMS (px) | x PnP floor | failed folds |",
        "|---|---|---|---|",
    ]
    for s in cv.solvers:
        label = f"**{s.name}**" if s.name.startswith("bundle") else s.name
        lines.append(
            f"| {label} | {s.heldout_rmse_px:.3f} | {s.heldout_rmse_px / cv.pnp_floor_rmse_px:.1f} | "
            f"{s.failed_folds} |"
        )
    bundle = cv.score("bundle").heldout_rmse_px
    bundle_k = cv.score("bundle-intrinsics").heldout_rmse_px
    hybrid = cv.score("hybrid").heldout_rmse_px
    lines += [
        f"| PnP floor | {cv.pnp_floor_rmse_px:.3f} | 1.0 | |",
        "",
        f"Best closed form: {best.name} {best.heldout_rmse_px:.3f} px; bundle / best classic = "
        f"{bundle / best.heldout_rmse_px:.2f} (with intrinsics {bundle_k / best.heldout_rmse_px:.2f}); "
        f"bundle / hybrid = {bundle / hybrid:.2f} (with intrinsics {bundle_k / hybrid:.2f}).",
        "",
        f"Bundle on all frames: robot model `{full.robot_model.value}`, noise: pixel "
        f"{full.noise.pixel_noise_px:.3f} px, robot {1e3 * full.noise.robot_trans_noise_m:.3f} mm / "
        f"{np.rad2deg(full.noise.robot_rot_noise_rad):.4f} deg; rejected frames "
        f"{list(full.rejected_frames)}; in-sample RMS {full.rmse_px:.3f} px; mount std "
        f"{np.rad2deg(np.linalg.norm(full.std_rot_rad)):.4f} deg / "
        f"{1e3 * np.linalg.norm(full.std_trans_m):.3f} mm.",
    ]
    if full.model_selection is not None:
        lines.append(f"Model choice: {full.model_selection.reason}.")
        lines.append("")
        lines.append("| candidate | x VCE | robot mm / deg | pixel px | held-out RMS (px) |")
        lines.append("|---|---|---|---|---|")
        for c in full.model_selection.candidates:
            lines.append(
                f"| {c.model.value} | {c.scale:g} | {1e3 * c.robot_trans_noise_m:.3f} / "
                f"{np.rad2deg(c.robot_rot_noise_rad):.4f} | {c.pixel_noise_px:.3f} | "
                f"{c.heldout_rmse_px:.3f} |"
            )
    lines.append("")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args(argv)
    command = ".venv/bin/python benchmarks/bench_realdata.py"
    if Path(args.out).resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    lines = [
        "## bench_realdata",
        "",
        f"Command: `{command}` at commit {commit()}. Held-out corners predicted through the "
        "measured robot poses; RMS per coordinate over all held-out corners.",
        "",
    ]
    for name, kind, folds in SETS:
        lines += evaluate(name, kind, folds)
        sys.stderr.write(f"{name}: done\n")
    text = "\n".join(lines)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
