"""The plain OpenCV hand-eye pipeline that users script, as the speed baseline of bench_speed.

Run as its own process (imports included in its wall time):

    .venv/bin/python benchmarks/plain_opencv_pipeline.py DATASET_DIR [--workers N]

It reads a chessboard data set (`handeye.dataset/1` JSON read with the json module, nothing
else of handeye), then does what the usual script does, one image after the other (or on N threads with
`--workers N`, so that it can be timed at handeye's parallelism):
`cv2.findChessboardCorners` (adaptive threshold + normalise) and `cv2.cornerSubPix`,
`cv2.calibrateCamera`, one `cv2.solvePnP` per view and `cv2.calibrateHandEye` (PARK). It prints
one JSON line: the mount (flange_T_camera, metres), the intrinsics RMS and the seconds of each
stage.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)


def _detect(path: Path, pattern: tuple[int, int]) -> tuple[np.ndarray | None, tuple[int, int]]:
    gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    ok, corners = cv2.findChessboardCorners(gray, pattern, flags=FLAGS)
    if ok:
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), SUBPIX)
    return (corners if ok else None), gray.shape[::-1]


def main(folder: str, workers: int = 1) -> int:
    t0 = time.perf_counter()
    root = Path(folder)
    doc = json.loads((root / "dataset.json").read_text())
    target = doc["target"]
    if target["type"] != "chessboard" or doc["setup"] != "eye-in-hand":
        sys.stderr.write("plain pipeline: expected an eye-in-hand chessboard data set\n")
        return 2
    cols, rows = target["inner_corners"]
    square = float(target["square_size_m"])
    board = np.zeros((cols * rows, 3), np.float32)
    board[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    paths = [Path(f["image"]) for f in doc["frames"]]
    paths = [p if p.is_absolute() else root / p for p in paths]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        found = list(pool.map(lambda p: _detect(p, (cols, rows)), paths))
    object_points, image_points, flanges = [], [], []
    size = found[0][1]
    for frame, (corners, _) in zip(doc["frames"], found, strict=True):
        if corners is None:
            continue
        object_points.append(board)
        image_points.append(corners)
        flanges.append(np.asarray(frame["base_T_flange"], dtype=np.float64))
    t1 = time.perf_counter()
    rms, k, dist, _, _ = cv2.calibrateCamera(object_points, image_points, size, None, None)
    t2 = time.perf_counter()
    r_t2c, t_t2c = [], []
    for obj, img in zip(object_points, image_points, strict=True):
        _, rvec, tvec = cv2.solvePnP(obj, img, k, dist)
        r_t2c.append(cv2.Rodrigues(rvec)[0])
        t_t2c.append(tvec)
    rotation, translation = cv2.calibrateHandEye(
        [g[:3, :3] for g in flanges],
        [g[:3, 3] for g in flanges],
        r_t2c,
        t_t2c,
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    t3 = time.perf_counter()
    mount = np.eye(4)
    mount[:3, :3], mount[:3, 3] = rotation, translation.ravel()
    out = {
        "frames": len(doc["frames"]),
        "detected": len(image_points),
        "intrinsics_rms_px": float(rms),
        "flange_T_camera": mount.tolist(),
        "workers": workers,
        "seconds": {"detect": t1 - t0, "calibrate_camera": t2 - t1, "hand_eye": t3 - t2},
    }
    sys.stdout.write(json.dumps(out) + "\n")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="the plain OpenCV hand-eye pipeline")
    parser.add_argument("folder")
    parser.add_argument("--workers", type=int, default=1, help="detection threads (default 1)")
    args = parser.parse_args()
    raise SystemExit(main(args.folder, args.workers))
