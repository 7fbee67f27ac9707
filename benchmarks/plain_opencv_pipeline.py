"""The plain OpenCV hand-eye pipeline that users script, as the speed baseline of bench_speed.

Run as its own process (imports included in its wall time):

    .venv/bin/python benchmarks/plain_opencv_pipeline.py DATASET_DIR

It reads a chessboard data set (`handeye.dataset/1` JSON read with the json module, nothing
else of handeye), then does what the usual script does, one image after the other:
`cv2.findChessboardCorners` (adaptive threshold + normalise) and `cv2.cornerSubPix`,
`cv2.calibrateCamera`, one `cv2.solvePnP` per view and `cv2.calibrateHandEye` (PARK). It prints
one JSON line: the mount (flange_T_camera, metres), the intrinsics RMS and the seconds of each
stage.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)


def main(folder: str) -> int:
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
    object_points, image_points, flanges, size = [], [], [], None
    for frame in doc["frames"]:
        path = Path(frame["image"])
        gray = cv2.imread(str(path if path.is_absolute() else root / path), cv2.IMREAD_GRAYSCALE)
        size = gray.shape[::-1]
        ok, corners = cv2.findChessboardCorners(gray, (cols, rows), flags=FLAGS)
        if not ok:
            continue
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), SUBPIX)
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
        "seconds": {"detect": t1 - t0, "calibrate_camera": t2 - t1, "hand_eye": t3 - t2},
    }
    sys.stdout.write(json.dumps(out) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
