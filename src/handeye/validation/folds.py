"""The one held-out loop of `handeye evaluate` and `handeye verify`.

Frames are split into K folds (frame i in fold `i mod K`). Every (candidate, fold) fit sees only
the other folds and runs exactly what `handeye solve` runs on them:

1. the training frames are the data set's prepared frames without the fold, carrying the data
   set's priors; with a robot stream, the clock offset is estimated again on the training frames
   alone (`handeye.calibration.prepare.realigned`), so a held-out frame never helps place itself
   in time;
2. `handeye.calibration.fit_prepared` fits them with the candidate's options;
3. each held-out frame is predicted through its robot pose, taken from the stream at the fold's
   offset (or as recorded), moved by the fit's kinematic calibration when it made one
   (`handeye.calibration.fit.robot_poses`): `camera_T_target = X^-1 G^-1 Y` with no per-pose
   correction, what a user of the calibration sees at a new pose.

The prediction is compared with the frame's measured target pose (its PnP pose, or the tracker's
pose for pose-only frames) and, where the frame has corners, with the corners in pixels.

The fits are independent: `run_folds` runs them in worker processes, each on one BLAS thread, so
the scores do not depend on the number of processes or the order the fits finish in.

Conventions:
    Errors are predicted minus measured, in the frame's camera frame, metres; angles radians.
"""

from __future__ import annotations

import dataclasses
import logging
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye._types import IntArray
from handeye.calibration import CalibrationOptions, Solver, fit_prepared
from handeye.calibration.fit import robot_poses
from handeye.calibration.prepare import PreparedFrames, poses_at_offset, realigned, subset
from handeye.camera import CameraModel
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.solvers.chain import chain_poses
from handeye.targets.base import Detection


def fold_assignment(n_frames: int, folds: int) -> IntArray:
    """Fold of every frame, `i mod folds`.

    Raises:
        InvalidInputError: If `folds` is not in 2 .. n_frames.
    """
    if not 2 <= folds <= n_frames:
        msg = f"cross-validation: expected 2 <= folds <= {n_frames} frames, got {folds}"
        raise InvalidInputError(msg)
    return np.asarray(np.arange(n_frames) % folds, dtype=np.int64)


@dataclass(frozen=True, slots=True, kw_only=True)
class FramePrediction:
    """One frame's predicted target against its measured one.

    Attributes:
        index: Data set index.
        rmse_px: Predicted corners against detected, RMS per coordinate (None: pose-only).
        pnp_rmse_px: The frame's own PnP fit (the floor), RMS per coordinate (None: pose-only).
        n_corners: Corners the pixel errors are over (0: pose-only).
        error_m: Predicted minus measured target origin, camera frame, metres, shape (3,).
        corner_error_m: Mean distance of predicted and measured target corners, metres.
        rotation_error_rad: Angle between predicted and measured target orientation.
        distance_m: Camera-target distance measured.
        predicted_distance_m: The same predicted.
        row_rms_px: Pixel error RMS along the image rows (u), across them (v): (u, v).
    """

    index: int
    rmse_px: float | None
    pnp_rmse_px: float | None
    error_m: tuple[float, float, float]
    corner_error_m: float
    rotation_error_rad: float
    distance_m: float
    predicted_distance_m: float
    row_rms_px: tuple[float, float] | None
    n_corners: int = 0


def predict_frame(
    index: int,
    predicted: Pose,
    measured: Pose,
    detection: Detection | None,
    camera: CameraModel | None,
    points: np.ndarray,
    target_scale: float = 1.0,
) -> FramePrediction:
    """Compare a predicted `camera_T_target` with the measured one (and the corners, if any).

    `points`: target points (metres, target frame) whose mean distance is `corner_error_m`.
    `target_scale`: the target's size over its nominal size that the prediction was solved
    with: its corners sit at `target_scale` times the nominal points, and a corner frame's
    measured (PnP, nominal-size) pose's translation is scaled to match.
    """
    # A pose-only frame's measured pose is metric already; a corner frame's is PnP at the
    # nominal size.
    s = target_scale if detection is not None else 1.0
    error = predicted.translation - s * measured.translation
    corner = float(
        np.mean(np.linalg.norm(predicted.apply(s * points) - s * measured.apply(points), axis=1))
    )
    rmse = pnp = None
    rows = None
    if detection is not None and camera is not None:
        pred_px = camera.project_target(predicted, s * detection.object_points)
        pnp_px = camera.project_target(measured, detection.object_points)
        diff = pred_px - detection.pixels
        rmse = float(np.sqrt(np.mean(diff**2)))
        pnp = float(np.sqrt(np.mean((pnp_px - detection.pixels) ** 2)))
        rows = (float(np.sqrt(np.mean(diff[:, 0] ** 2))), float(np.sqrt(np.mean(diff[:, 1] ** 2))))
    return FramePrediction(
        index=index,
        rmse_px=rmse,
        pnp_rmse_px=pnp,
        n_corners=0 if rmse is None or detection is None else len(detection),
        error_m=(float(error[0]), float(error[1]), float(error[2])),
        corner_error_m=corner,
        rotation_error_rad=predicted.rotation_angle_to(measured),
        distance_m=float(s * np.linalg.norm(measured.translation)),
        predicted_distance_m=float(np.linalg.norm(predicted.translation)),
        row_rms_px=rows,
    )


def target_points(prepared: PreparedFrames) -> np.ndarray:
    """The target's points of the first frame with corners (the origin for pose-only frames)."""
    dets = [d for d in prepared.detections if d is not None]
    if dets:
        return np.asarray(dets[0].object_points)
    return np.zeros((1, 3))


def predictions(
    prepared: PreparedFrames,
    *,
    mount: Pose,
    target_pose: Pose,
    camera: CameraModel | None,
    base_T_flange: Sequence[Pose] | None = None,
    target_scale: float = 1.0,
) -> tuple[FramePrediction, ...]:
    """Every frame predicted through its robot pose (`base_T_flange`: other poses than its own).

    `target_scale`: the target size the mount was solved with, over the nominal (`predict_frame`).
    """
    poses = prepared.base_T_flange if base_T_flange is None else base_T_flange
    points = target_points(prepared)
    return tuple(
        predict_frame(
            prepared.indices[k],
            mount.inverse() @ g.inverse() @ target_pose,
            prepared.camera_T_target[k],
            prepared.detections[k],
            camera,
            points,
            target_scale,
        )
        for k, g in enumerate(chain_poses(prepared.setup, poses))
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class HeldOut:
    """One (candidate, fold) fit's predictions of the frames it left out.

    Attributes:
        key: The candidate.
        fold: The fold left out.
        positions: Positions (among the prepared frames) of the frames predicted; a held-out
            frame whose time at the fold's offset falls outside the robot stream is not.
        frames: The predictions, parallel to `positions`.
        offset_s: The clock offset estimated on the training frames (None: no stream).
        failure: Why the fit failed (then nothing is predicted).
    """

    key: str
    fold: int
    positions: tuple[int, ...] = ()
    frames: tuple[FramePrediction, ...] = ()
    offset_s: float | None = None
    failure: str | None = None


def fit_fold(
    prepared: PreparedFrames, options: CalibrationOptions, fold_of: IntArray, key: str, fold: int
) -> HeldOut:
    """Fit without `fold` and predict its frames (module docstring)."""
    test = np.flatnonzero(fold_of == fold).tolist()
    train = np.flatnonzero(fold_of != fold).tolist()
    try:
        training = realigned(subset(prepared, train))
        fit = fit_prepared(training, options)
    except HandEyeError as err:
        return HeldOut(key=key, fold=fold, failure=f"fold {fold}: {' '.join(str(err).split())}")
    held = subset(prepared, test)
    offset = training.time_offset
    at_offset = held.base_T_flange if offset is None else poses_at_offset(held, offset.seconds)
    inside = [i for i, pose in enumerate(at_offset) if pose is not None]
    moved = tuple(
        p if p is not None else q for p, q in zip(at_offset, held.base_T_flange, strict=True)
    )
    held = subset(dataclasses.replace(held, base_T_flange=moved), inside)
    frames = predictions(
        held,
        mount=fit.mount,
        target_pose=fit.target_pose,
        camera=fit.camera if fit.camera is not None else prepared.camera,
        base_T_flange=robot_poses(fit, held),
        target_scale=fit.target_scale,
    )
    return HeldOut(
        key=key,
        fold=fold,
        positions=tuple(test[i] for i in inside),
        frames=frames,
        offset_s=None if offset is None else offset.seconds,
    )


_WORKER: dict[str, Any] = {}
"""A fold process's frames and fold assignment (set once by `_start_worker`)."""


def _start_worker(prepared: PreparedFrames, fold_of: IntArray, log_level: int | None) -> None:
    # One BLAS thread per process: the processes already fill the cores, and the bundle's
    # small matrices run slower on several BLAS threads than on one (the in-process path
    # runs on one too, so the numbers are the same either way).
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    if log_level is not None:  # the parent logs: so do the fold fits, to the same stderr
        logging.basicConfig(
            level=log_level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr
        )
    _WORKER.update(prepared=prepared, fold_of=fold_of)


def _worker_fold(options: CalibrationOptions, key: str, fold: int) -> HeldOut:
    return fit_fold(_WORKER["prepared"], options, _WORKER["fold_of"], key, fold)


_CLOSED_FORMS = (Solver.OPENCV, Solver.ROBOT_WORLD)


def run_folds(
    prepared: PreparedFrames,
    chosen: Mapping[str, CalibrationOptions],
    fold_of: IntArray,
    *,
    processes: int = 1,
    tick: Callable[[], None] = lambda: None,
) -> dict[tuple[str, int], HeldOut]:
    """Every (candidate, fold) fit, in `processes` worker processes (1: in this process).

    The refining candidates (seconds per fit) go first and the closed forms (milliseconds) fill
    in behind them, so the processes finish together. More than one process starts `spawn`
    processes, so a script that calls this needs the `if __name__ == "__main__":` guard.
    `tick` is called after every fit.
    """
    tasks = [(key, f) for key in chosen for f in range(int(fold_of.max()) + 1)]
    tasks.sort(key=lambda task: chosen[task[0]].solver in _CLOSED_FORMS)
    results: dict[tuple[str, int], HeldOut] = {}
    if processes <= 1 or len(tasks) <= 1:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            for key, f in tasks:
                results[key, f] = fit_fold(prepared, chosen[key], fold_of, key, f)
                tick()
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    root = logging.getLogger()
    log_level = root.getEffectiveLevel() if root.handlers else None
    with ProcessPoolExecutor(
        max_workers=min(processes, len(tasks)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
        initargs=(prepared, fold_of, log_level),
    ) as pool:
        futures = {pool.submit(_worker_fold, chosen[key], key, f): (key, f) for key, f in tasks}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            tick()
    return results


def counted(total: int, progress: Callable[[int, int], None] | None) -> Callable[[], None]:
    """A `tick` that reports (fits done, `total`) to `progress`."""
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    return tick


__all__ = [
    "FramePrediction",
    "HeldOut",
    "counted",
    "fit_fold",
    "fold_assignment",
    "predict_frame",
    "predictions",
    "run_folds",
    "target_points",
]
