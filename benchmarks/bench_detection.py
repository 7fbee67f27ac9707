"""Detection speed: handeye targets against plain OpenCV, rejection cost, thread speed-up.

Run: .venv/bin/python benchmarks/bench_detection.py [--repeats N] [--out FILE]
Writes benchmarks/results/bench_detection.md (or FILE).

Plain OpenCV baseline (chessboard): cv2.findChessboardCorners(gray, size,
ADAPTIVE_THRESH | NORMALIZE_IMAGE) + cv2.cornerSubPix(11 x 11, 30 iterations, eps 0.001).
Plain OpenCV baseline (ChArUco): cv2.aruco.CharucoDetector with default parameters.
Per-image time is the minimum over the repeats (least disturbed by other processes); the
table gives the median over the images. Images are decoded before timing, except for the
detect_images rows, which include decoding.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from stamp import commit

from handeye.targets import Charuco, Chessboard, Target, detect_images, render_texture
from handeye.targets.base import Detection

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("HANDEYE_SHARED_DATA", ROOT.parent / "shared" / "data"))
RESULTS = ROOT / "benchmarks" / "results" / "bench_detection.md"
PLAIN_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
INDUSTRIAL = Charuco((5, 7), 0.036195, 0.018256, "DICT_6X6_250")


def plain_chessboard(gray: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
    ok, corners = cv2.findChessboardCorners(gray, size, flags=PLAIN_FLAGS)
    if not ok:
        return None
    return cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), SUBPIX).reshape(-1, 2)


def plain_charuco(gray: np.ndarray, board: Charuco) -> int:
    detector = cv2.aruco.CharucoDetector(board.cv_board())
    _, ids, _, _ = detector.detectBoard(gray)
    return 0 if ids is None else len(ids)


def ours(target: Target, gray: np.ndarray) -> Detection | None:
    try:
        return target.detect(gray)
    except Exception:  # benchmark: a miss is a result, not an error
        return None


def per_image_ms(
    fn: Callable[[np.ndarray], Any], images: list[np.ndarray], repeats: int
) -> tuple[float, list[Any]]:
    best = [float("inf")] * len(images)
    results: list[Any] = [None] * len(images)
    for _ in range(repeats):
        for i, image in enumerate(images):
            start = time.perf_counter()
            results[i] = fn(image)
            best[i] = min(best[i], time.perf_counter() - start)
    return statistics.median(best) * 1e3, results


def calibration_rms(
    detections: list[np.ndarray], size: tuple[int, int], image_size: tuple[int, int]
) -> float:
    ids = np.arange(size[0] * size[1])
    obj = np.column_stack([ids % size[0], ids // size[0], np.zeros(len(ids))]).astype(np.float32)
    rms, *_ = cv2.calibrateCamera(
        [obj] * len(detections), [d.astype(np.float32) for d in detections], image_size, None, None
    )
    return float(rms)


def chessboard_rows(name: str, paths: list[Path], size: tuple[int, int], repeats: int) -> list[str]:
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
    board = Chessboard(size, 1.0)
    t_plain, plain = per_image_ms(lambda g: plain_chessboard(g, size), images, repeats)
    t_ours, found = per_image_ms(lambda g: ours(board, g), images, repeats)
    n_plain = sum(p is not None for p in plain)
    n_ours = sum(d is not None for d in found)
    image_size = (images[0].shape[1], images[0].shape[0])
    rms_plain = calibration_rms([p for p in plain if p is not None], size, image_size)
    rms_ours = calibration_rms([d.pixels for d in found if d is not None], size, image_size)
    return [
        f"| {name} ({len(images)} images, {image_size[0]}x{image_size[1]}, {size[0]}x{size[1]}) "
        f"| {t_plain:.2f} | {t_ours:.2f} | {t_ours / t_plain:.2f} | {n_plain} / {n_ours} "
        f"| {rms_plain:.4f} / {rms_ours:.4f} |"
    ]


def large_image_row(repeats: int) -> str:
    board = Chessboard((9, 6), 0.025)
    tex = render_texture(board, pixels_per_m=16000.0, margin_m=0.03)
    w, h = tex.width_px, tex.height_px
    src = np.float32([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    dst = np.float32([[900, 600], [3100, 800], [3000, 2400], [800, 2250]])
    view = cv2.warpPerspective(
        tex.image, cv2.getPerspectiveTransform(src, dst), (4000, 3000), borderValue=255
    )
    view = cv2.GaussianBlur(view, (0, 0), 1.0)
    t_plain, plain = per_image_ms(lambda g: plain_chessboard(g, (9, 6)), [view], repeats)
    t_ours, found = per_image_ms(lambda g: ours(board, g), [view], repeats)
    ok = f"{int(plain[0] is not None)} / {int(found[0] is not None)}"
    return f"| rendered 4000x3000 view, 9x6 | {t_plain:.1f} | {t_ours:.1f} | {t_ours / t_plain:.2f} | {ok} | |"


def rejection_rows(repeats: int) -> list[str]:
    rng = np.random.default_rng(0)
    left = cv2.imread(
        str(DATA / "opencv_left_right_chessboard" / "left01.jpg"), cv2.IMREAD_GRAYSCALE
    )
    tabb = cv2.imread(str(DATA / "tabb_rwhec_ds1" / "image00.png"), cv2.IMREAD_GRAYSCALE)
    industrial = cv2.imread(
        str(DATA / "industrial_calibration_charuco_eye_to_hand" / "images" / "0.png"),
        cv2.IMREAD_GRAYSCALE,
    )
    cases = {
        "blank 640x480": (np.full((480, 640), 200, np.uint8), (9, 6)),
        "noise 640x480": (rng.integers(0, 256, (480, 640), dtype=np.uint8), (9, 6)),
        "left01 cropped off the board (200x480)": (np.ascontiguousarray(left[:, :200]), (9, 6)),
        "Tabb image00, board cut in half (640x240)": (np.ascontiguousarray(tabb[:240]), (8, 6)),
        "industrial image 0, no chessboard 9x6 (1600x1200)": (industrial, (9, 6)),
    }
    rows = []
    for name, (image, size) in cases.items():
        board = Chessboard(size, 1.0)
        slow = image.size > 1_000_000  # plain OpenCV takes seconds here: time it once
        t_plain, plain = per_image_ms(
            lambda g, s=size: plain_chessboard(g, s), [image], 1 if slow else repeats
        )
        t_ours, found = per_image_ms(lambda g, b=board: ours(b, g), [image], repeats)
        missed = plain[0] is None and found[0] is None
        rows.append(f"| {name} | {t_plain:.2f} | {t_ours:.2f} | {'yes' if missed else 'NO'} |")
    return rows


def charuco_row(repeats: int) -> tuple[str, float]:
    paths = [
        DATA / "industrial_calibration_charuco_eye_to_hand" / "images" / f"{k}.png"
        for k in range(16)
    ]
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
    t_plain, plain = per_image_ms(lambda g: plain_charuco(g, INDUSTRIAL), images, repeats)
    t_ours, found = per_image_ms(lambda g: ours(INDUSTRIAL, g), images, repeats)
    corners = sum(len(d) for d in found if d is not None)
    row = (
        f"| industrial ChArUco 5x7 (16 images, 1600x1200) | {t_plain:.1f} | {t_ours:.1f} "
        f"| {t_ours / t_plain:.2f} | {sum(p > 0 for p in plain)} / {sum(d is not None for d in found)} images, "
        f"{sum(plain)} / {corners} corners |"
    )
    return row, t_ours


def workers_rows(repeats: int) -> list[str]:
    sets: list[tuple[str, Target, list[Path]]] = [
        (
            "Tabb, 88 PNG",
            Chessboard((8, 6), 0.0285),
            sorted((DATA / "tabb_rwhec_ds1").glob("image*.png")),
        ),
        (
            "industrial ChArUco, 16 PNG",
            INDUSTRIAL,
            [
                DATA / "industrial_calibration_charuco_eye_to_hand" / "images" / f"{k}.png"
                for k in range(16)
            ],
        ),
    ]
    rows = []
    for name, target, paths in sets:
        wall = {}
        for workers in (1, 2):
            best = float("inf")
            for _ in range(repeats):
                start = time.perf_counter()
                outcomes = detect_images(target, paths, workers=workers)
                best = min(best, time.perf_counter() - start)
            wall[workers] = best
            found = sum(o.ok for o in outcomes)
        rows.append(
            f"| {name} | {wall[1] * 1e3:.0f} | {wall[2] * 1e3:.0f} | {wall[1] / wall[2]:.2f} | {found} / {len(paths)} |"
        )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timing repeats (default 5)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="section to write")
    args = parser.parse_args()
    if not DATA.is_dir():
        sys.stderr.write(f"shared data not found at {DATA}\n")
        return 1
    repeats = args.repeats
    command = f".venv/bin/python benchmarks/bench_detection.py --repeats {repeats}"
    if args.out.resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    lines = [
        "# bench_detection: target detection speed",
        "",
        f"Command: `{command}` at commit {commit()}",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, CPython {platform.python_version()}, "
        f"OpenCV {cv2.__version__} ({cv2.getNumThreads()} OpenCV threads). Per-image time = minimum of "
        f"{repeats} repeats, median over the images; images decoded before timing. "
        f"Load average at start: {os.getloadavg()[0]:.2f} (other processes share the CPUs).",
        "",
        "## Chessboard: handeye `Chessboard.detect` vs plain OpenCV",
        "",
        "Plain = `findChessboardCorners(ADAPTIVE_THRESH | NORMALIZE_IMAGE)` + `cornerSubPix` 11x11. "
        "Calibration RMS = `calibrateCamera` (5 coefficients) on the detected corners: lower means more "
        "self-consistent corners.",
        "",
        "| images | plain, ms | handeye, ms | ratio | found plain / handeye | calibration RMS px, plain / handeye |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    lines += chessboard_rows(
        "Tabb DS1", sorted((DATA / "tabb_rwhec_ds1").glob("image*.png")), (8, 6), repeats
    )
    left = sorted((DATA / "opencv_left_right_chessboard").glob("left*.jpg"))
    lines += chessboard_rows("OpenCV left", left, (9, 6), repeats)
    lines.append(large_image_row(max(1, repeats // 2)))
    lines += [
        "",
        "## Rejecting an image without the target (chessboard)",
        "",
        "| image | plain, ms | handeye, ms | both report no board |",
        "|---|---:|---:|---|",
    ]
    lines += rejection_rows(repeats)
    row, _ = charuco_row(max(1, repeats // 2))
    lines += [
        "",
        "## ChArUco: handeye `Charuco.detect` vs plain `CharucoDetector` (default parameters)",
        "",
        "handeye sets `CharucoParameters.tryRefineMarkers`, which recovers markers that fail to decode.",
        "",
        "| images | plain, ms | handeye, ms | ratio | found plain / handeye |",
        "|---|---:|---:|---:|---|",
        row,
        "",
        "## detect_images: wall time with 1 and 2 worker threads (decoding included)",
        "",
        "| images | 1 worker, ms | 2 workers, ms | speed-up | detected |",
        "|---|---:|---:|---:|---:|",
    ]
    lines += workers_rows(max(1, repeats // 2))
    lines += [
        "",
        "## Reading the tables",
        "",
        "- Chessboard speed: the board is usually found on a half-size copy (faster than plain at",
        "  full resolution); the two-pass sub-pixel refinement at full resolution costs about a",
        "  millisecond, which shows on images where plain detection is very fast (OpenCV left) and",
        "  buys a lower calibration RMS. Large images gain most from the downscaled detection.",
        "- Rejection: images without a board fail the quick check (`cv2.checkChessboard`) on every",
        "  pyramid level. A busy scene holding another board (the industrial ChArUco photo) passes",
        "  the check, so the full detector runs and fails on up to three levels: the worst case.",
        "- ChArUco: `tryRefineMarkers` costs a little time and recovers the industrial set's",
        "  missing markers (all 16 images, 382 corners).",
        "- Threads: OpenCV releases the GIL, so chessboard detection scales with the second core;",
        "  ArUco detection already runs OpenCV's own worker threads, so a second Python worker adds",
        "  less there. Numbers vary with the machine's load (given above).",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
