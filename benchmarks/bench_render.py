"""Render time of a 1280x720 frame for each target type (handeye.sim.render_target).

Run: .venv/bin/python benchmarks/bench_render.py [--repeats N] [--out FILE]
Writes benchmarks/results/bench_render.md (or FILE).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from stamp import commit

from handeye.camera import CameraModel
from handeye.errors import TargetNotFoundError
from handeye.geometry import Pose
from handeye.sim import ImageNoise, render_target
from handeye.targets.aprilgrid import AprilGrid
from handeye.targets.base import Target
from handeye.targets.charuco import Charuco
from handeye.targets.chessboard import Chessboard
from handeye.targets.render import target_extent_m

RESULTS = Path(__file__).resolve().parent / "results" / "bench_render.md"
CAMERA = CameraModel.from_focal(
    1280, 720, 900.0, 900.0, 639.5, 359.5, dist=[-0.08, 0.04, 0.0004, -0.0003, 0.0]
)
TARGETS: dict[str, Target] = {
    "chessboard 9x6, 30 mm": Chessboard((9, 6), 0.03),
    "ChArUco 8x6, 40/30 mm": Charuco((8, 6), 0.04, 0.03),
    "AprilGrid 6x4, 40 mm": AprilGrid((6, 4), 0.04, 0.012),
}


def _views(
    target: Target, n: int, rng: np.random.Generator, distance_m: tuple[float, float] = (0.4, 0.9)
) -> list[Pose]:
    x0, y0, x1, y1 = target_extent_m(target)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    views = []
    for _ in range(n):
        rotation = Pose.from_rotvec(rng.uniform(-0.5, 0.5, 3), np.zeros(3)).rotation
        distance = rng.uniform(*distance_m)
        views.append(Pose(rotation, np.array([0.0, 0.0, distance]) - rotation @ centre))
    return views


def _time(target: Target, views: list[Pose], noise: ImageNoise | None) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    times = []
    detected = 0
    for view in views:
        start = time.perf_counter()
        image = render_target(target, CAMERA, view, rng=rng, noise=noise)
        times.append(time.perf_counter() - start)
        try:
            target.detect(image)
            detected += 1
        except TargetNotFoundError:
            pass
    return statistics.median(times) * 1e3, detected / len(views)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=30, help="frames per target (default 30)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="section to write")
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    # Cold start: the first frame also undistorts every pixel of the camera (cached after).
    first = time.perf_counter()
    render_target(
        TARGETS["chessboard 9x6, 30 mm"],
        CAMERA,
        _views(Chessboard((9, 6), 0.03), 1, rng)[0],
        rng=rng,
    )
    cold_ms = (time.perf_counter() - first) * 1e3
    rows = []
    for name, target in TARGETS.items():
        views = _views(target, args.repeats, rng)
        render_target(target, CAMERA, views[0], rng=rng)  # warm the texture cache
        sharp_ms, sharp_ok = _time(target, views, None)
        noisy_ms, noisy_ok = _time(target, views, ImageNoise.realistic())
        rows.append((name, sharp_ms, noisy_ms, sharp_ok, noisy_ok))
        print(
            f"{name}: sharp {sharp_ms:.1f} ms, realistic noise {noisy_ms:.1f} ms", file=sys.stderr
        )
    # Worst case: the board covers the whole frame (every pixel is looked up).
    board = TARGETS["ChArUco 8x6, 40/30 mm"]
    close = _views(board, args.repeats, rng, distance_m=(0.2, 0.25))
    render_target(board, CAMERA, close[0], rng=rng)
    full_ms, _ = _time(board, close, None)
    full_noisy_ms, _ = _time(board, close, ImageNoise.realistic())
    command = f".venv/bin/python benchmarks/bench_render.py --repeats {args.repeats}"
    if args.out.resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    lines = [
        "# bench_render: time to render one 1280x720 frame",
        "",
        f"Command: `{command}` at commit {commit()}",
        "",
        f"Machine: {platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, OpenCV {cv2.__version__}, {cv2.getNumThreads()} OpenCV "
        f"threads. Median of {args.repeats} random views per target (distance 0.4-0.9 m, tilts "
        "up to ~30°, distorted camera), texture cache warm. Goal: <= 50 ms per frame.",
        "",
        "| target | sharp, ms | realistic noise, ms | detected (sharp) | detected (noisy) |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, sharp_ms, noisy_ms, sharp_ok, noisy_ok in rows:
        lines.append(
            f"| {name} | {sharp_ms:.1f} | {noisy_ms:.1f} | {sharp_ok:.0%} | {noisy_ok:.0%} |"
        )
    lines += [
        "",
        f"Board filling the whole frame (ChArUco at 0.20-0.25 m, every pixel textured): "
        f"{full_ms:.1f} ms sharp, {full_noisy_ms:.1f} ms with realistic noise.",
        f"First frame of a new camera model (per-pixel undistortion, then cached): {cold_ms:.0f} ms.",
        "`realistic noise` is `ImageNoise.realistic()` (blur 0.7 px, read noise 2, shot noise, "
        "20 % vignetting).",
        f"Load average during the run: {os.getloadavg()[0]:.1f} (other jobs share the CPUs).",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    sys.stdout.write("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
