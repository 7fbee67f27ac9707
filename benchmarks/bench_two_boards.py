"""Two sessions of one mount with two different boards: do their error bars hold the difference?

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_two_boards.py [--seeds N]
    [--first-seed S] [--no-write]
Writes benchmarks/results/bench_two_boards.md; progress per scene on stderr.

Issue 20's real-data gap, rebuilt on two generators: one camera, one robot program and its
robot readings, two boards (board A as given; board B another layout, printed 0.3 % small,
its nominal size given), each session's intrinsics calibrated from its own images
(`calibrate_intrinsics`, full covariance). Per scene and setup:

- `scene`: `handeye.sim.synthetic.make_scene` (15 views, 0.3 px, robot 0.1 mm / 0.01 deg,
  a 1280x1024 camera with k1 -0.1), board B 8x5 34 mm squares;
- `sphere`: `benchmarks/independent_scenes.py`'s generator, written without reading handeye's
  simulator (its own random camera, board, noise and views); board B has one column and one
  row fewer than A and 1.2x its squares.

Each session is solved by the bundle with its defaults (the target's size known to 0.2 %, the
intrinsics' covariance propagated: "handeye") and with both taken as exact ("exact": the bundle
before issue 20's item 3), and by OpenCV's PARK on the sessions' PnP poses (no error bar: its
sessions' difference in mm only). Columns: per pair, the largest per-axis |difference| of the
two sessions' mounts over their combined 1 sigma (`max z`; "agree" = every axis within 2), the
RMS of that ratio over the axes and pairs, the translation difference in mm, and each
session's largest per-axis |error| over its own 1 sigma against the truth (board B's session:
its size is off by the 0.3 % nobody told it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import independent_scenes  # noqa: E402
from stamp import commit  # noqa: E402

from handeye.camera import CameraModel  # noqa: E402
from handeye.camera.intrinsics import calibrate_intrinsics  # noqa: E402
from handeye.choices import Setup  # noqa: E402
from handeye.errors import HandEyeError  # noqa: E402
from handeye.geometry import Pose  # noqa: E402
from handeye.sim.synthetic import SceneConfig, make_scene  # noqa: E402
from handeye.solvers.bundle import BundleOptions, BundleResult, pnp_pose, solve_bundle  # noqa: E402
from handeye.solvers.classic import solve_classic  # noqa: E402
from handeye.targets.base import Detection  # noqa: E402

RESULTS = HERE / "results" / "bench_two_boards.md"
PRINT_ERROR = 0.997
"""Board B's true size over its nominal size."""
SCENE_CAMERA = CameraModel.from_focal(
    1280, 1024, 1000.0, 1000.0, 640.0, 512.0, dist=[-0.1, 0.05, 0.0, 0.0, 0.0]
)


def _grid(cols: int, rows: int, square: float) -> np.ndarray:
    ids = np.arange(cols * rows)
    return np.column_stack([(ids % cols) * square, (ids // cols) * square, np.zeros(len(ids))])


class Cell:
    """One scene: truth, camera, robot readings and the two boards' sessions."""

    def __init__(
        self,
        setup: Setup,
        camera: CameraModel,
        flange: list[Pose],
        views: list[Pose],
        mount: Pose,
        boards: list[tuple[np.ndarray, float]],
        pixel_px: float,
        rng: np.random.Generator,
    ) -> None:
        self.setup, self.camera, self.mount = setup, camera, mount
        self.flange = flange
        centre = boards[0][0].mean(axis=0)
        self.sessions: list[list[Detection | None]] = []
        for nominal, size in boards:
            points = nominal - nominal.mean(axis=0) + centre  # one board centre
            dets: list[Detection | None] = []
            for view in views:
                uv = camera.project_target(view, size * points + (1 - size) * centre)
                inside = (
                    (uv[:, 0] > 2)
                    & (uv[:, 1] > 2)
                    & (uv[:, 0] < camera.width - 3)
                    & (uv[:, 1] < camera.height - 3)
                )
                if inside.sum() < 0.8 * len(points):
                    dets.append(None)
                    continue
                ids = np.flatnonzero(inside)
                noisy = uv[ids] + rng.normal(0.0, pixel_px, (len(ids), 2))
                dets.append(Detection(ids, noisy, points[ids]))
            self.sessions.append(dets)
        # Frames both sessions see (one robot program, one set of readings).
        self.keep = [k for k in range(len(views)) if all(s[k] is not None for s in self.sessions)]


def _scene_cell(seed: int, setup: Setup) -> Cell:
    config = SceneConfig(
        setup=setup,
        n_frames=15,
        pixel_noise_px=0.3,
        robot_trans_noise_m=1e-4,
        robot_rot_noise_rad=float(np.deg2rad(0.01)),
        camera=SCENE_CAMERA,
    )
    scene = make_scene(config, rng=np.random.default_rng(seed))
    boards = [(scene.object_points, 1.0), (_grid(8, 5, 0.034), PRINT_ERROR)]
    return Cell(
        setup,
        SCENE_CAMERA,
        list(scene.base_T_flange),
        list(scene.camera_T_target_true),
        scene.mount,
        boards,
        0.3,
        np.random.default_rng(seed + 1),
    )


def _matrix(rows: Any) -> Pose:
    return Pose.from_matrix(np.asarray(rows, dtype=np.float64))


def _sphere_cell(seed: int, setup: Setup) -> Cell:
    key = setup.value.replace("-", "_")
    doc = independent_scenes.scene("sphere", seed, key)
    truth = independent_scenes.truth("sphere", seed, key)
    cam = doc["camera"]
    camera = CameraModel(
        int(cam["width"]), int(cam["height"]), np.asarray(cam["K"]), np.asarray(cam["dist"])
    )
    mount, target = _matrix(truth["mount"]), _matrix(truth["target"])
    true_flange = [_matrix(m) for m in truth["base_T_flange_true"]]
    views = [
        mount.inverse() @ (g.inverse() if setup is Setup.EYE_IN_HAND else g) @ target
        for g in true_flange
    ]
    cols, rows = doc["target"]["inner_corners"]
    square = float(doc["target"]["square_size_m"])
    boards = [
        (_grid(cols, rows, square), 1.0),
        (_grid(max(cols - 1, 4), max(rows - 1, 3), 1.2 * square), PRINT_ERROR),
    ]
    flange = [_matrix(f["base_T_flange"]) for f in doc["frames"]]
    pixel = float(truth["noise"].get("pixel_px", 0.3))
    return Cell(setup, camera, flange, views, mount, boards, pixel, np.random.default_rng(seed + 7))


def _solve(cell: Cell, dets: list[Detection], exact: bool) -> tuple[BundleResult, Pose]:
    size = (cell.camera.width, cell.camera.height)
    intrinsics = calibrate_intrinsics(dets, size)
    camera = intrinsics.camera
    flange = [cell.flange[k] for k in cell.keep]
    cams = [pnp_pose(camera, d) for d in dets]
    park = solve_classic(flange, cams, setup=cell.setup, method="PARK").mount
    n = intrinsics.covariance.shape[0]
    cov = np.zeros((9, 9))
    cov[: min(n, 9), : min(n, 9)] = intrinsics.covariance[:9, :9]
    options = (
        BundleOptions(target_scale_std=0.0)
        if exact
        else BundleOptions(intrinsics_covariance=tuple(tuple(r) for r in cov))
    )
    start = solve_classic(flange, cams, setup=cell.setup, method="PARK")
    result = solve_bundle(
        setup=cell.setup,
        base_T_flange=flange,
        observations=dets,
        camera=camera,
        init_mount=start.mount,
        options=options,
    )
    return result, park


def _error(a: Pose, b: Pose) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    w = Rotation.from_matrix(a.rotation @ b.rotation.T).as_rotvec()
    return np.concatenate([w, a.translation - b.translation])


def _pair(cell: Cell, exact: bool) -> dict[str, float]:
    out = []
    for dets in cell.sessions:
        used = [dets[k] for k in cell.keep]
        out.append(_solve(cell, [d for d in used if d is not None], exact))
    (ra, pa), (rb, pb) = out
    diff = _error(ra.mount, rb.mount)
    z = np.abs(diff) / np.sqrt(np.diag(ra.covariance) + np.diag(rb.covariance))
    za = np.abs(_error(ra.mount, cell.mount)) / np.sqrt(np.diag(ra.covariance))
    zb = np.abs(_error(rb.mount, cell.mount)) / np.sqrt(np.diag(rb.covariance))
    return {
        "max_z": float(z.max()),
        "sq_z": float(np.sum(z**2)),
        "diff_mm": float(1e3 * np.linalg.norm(diff[3:])),
        "park_mm": float(1e3 * np.linalg.norm(_error(pa, pb)[3:])),
        "truth_a": float(za.max()),
        "truth_b": float(zb.max()),
    }


def _rows(seeds: list[int]) -> list[str]:
    lines = [
        "| generator | setup | solver | pairs | agree | RMS z | median max z | worst max z | "
        "difference mm (median) | PARK difference mm (median) | session A max z vs truth (median) "
        "| session B (median) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for generator, make in (("scene", _scene_cell), ("sphere", _sphere_cell)):
        for setup in Setup:
            for name, exact in (("handeye", False), ("exact target and camera", True)):
                got = []
                for seed in seeds:
                    try:
                        got.append(_pair(make(seed, setup), exact))
                    except HandEyeError as err:
                        print(f"{generator} {setup.value} {seed}: {err}", file=sys.stderr)
                        continue
                    print(f"{generator} {setup.value} {name} {seed}: {got[-1]}", file=sys.stderr)
                if not got:
                    continue

                def med(key: str, rows: list[dict[str, float]] = got) -> float:
                    return float(np.median([r[key] for r in rows]))

                agree = sum(r["max_z"] <= 2.0 for r in got)
                rms = float(np.sqrt(sum(r["sq_z"] for r in got) / (6 * len(got))))
                lines.append(
                    f"| {generator} | {setup.value} | {name} | {len(got)} | {agree}/{len(got)} | "
                    f"{rms:.2f} | {med('max_z'):.2f} | {max(r['max_z'] for r in got):.1f} | "
                    f"{med('diff_mm'):.2f} | {med('park_mm'):.2f} | {med('truth_a'):.2f} | "
                    f"{med('truth_b'):.2f} |"
                )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=500)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    table = _rows(seeds)
    text = "\n".join(
        [
            "## Two boards, one mount: the target's size and the intrinsics in the error bar "
            "(bench_two_boards.py)",
            "",
            f"Command: `OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_two_boards.py "
            f"--seeds {args.seeds} --first-seed {args.first_seed}` at commit {commit()} "
            f"(seeds {seeds[0]}-{seeds[-1]}, used by no test). Scenes, boards and columns: the "
            "script's docstring. Board B is printed 0.3 % small; each session's intrinsics are "
            "calibrated from its own images.",
            "",
            *table,
            "",
        ]
    )
    print(text)
    if not args.no_write:
        RESULTS.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
