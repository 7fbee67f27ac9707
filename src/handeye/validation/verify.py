"""Verify a calibration beyond its residuals: predict the target in frames it did not see.

Two ways, one report:

- `verify_result(prepared, mount=..., target_pose=..., camera=...)`: a result checked on
  frames taken for the purpose (another data set, or new poses of the same cell): every frame's
  target is predicted through its measured robot pose.
- `verify_heldout(prepared, options)`: the result's own data set, honestly: K folds, each fitted
  by `handeye.calibration.fit_prepared` (the very solve `handeye solve` runs) on the other folds,
  predict the held-out frames.

A prediction is `camera_T_target = X^-1 G_i^-1 Y` (the chain of `handeye.solvers.chain`) with no
correction; it is compared with the frame's own PnP pose: the corners in pixels, the target's
corners in the camera frame in metres. What the errors look like points at a cause:

| symptom (measured) | likely cause |
|---|---|
| the errors share one direction in the camera frame (mean >> scatter / sqrt(n)) | the flange/TCP frame differs from the one calibrated, or the camera mount moved |
| predicted distances are off by a common factor | wrong target size or units |
| the errors grow with the frame's distance from the other frames' poses | robot kinematic error (accuracy varies over the workspace) |
| the errors drift with capture order | a loose mount or a target that moved during the run |
| the pixel errors are much larger along the image rows than across | rolling shutter (motion during readout) or image/pose timing |
| held-out corners within 2x of the PnP floor | nothing wrong: noise dominates |

Conventions:
    Errors are predicted minus measured, in the frame's camera frame, metres; angles radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from handeye.calibration import DEFAULT_OPTIONS, CalibrationOptions
from handeye.calibration.prepare import PreparedFrames
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.findings import Level
from handeye.geometry import Pose
from handeye.solvers.chain import MIN_FRAMES
from handeye.validation.folds import (
    FramePrediction,
    counted,
    fold_assignment,
    predictions,
    run_folds,
)

OFFSET_Z = 3.0
"""A mean error this many standard errors from zero is a common offset."""

SCALE_TOLERANCE = 0.01
"""Predicted distances off by more than this fraction (and 3 standard errors) are a scale error."""

CORRELATION_MIN = 0.5
"""A rank correlation above this (with p < 0.01) links the errors to distance or capture order."""

ROW_RATIO_MIN = 2.0
"""Pixel errors this many times larger along the rows than across suggest a rolling shutter."""

FLOOR_RATIO_OK = 2.0
"""Held-out corners within this factor of the PnP floor: noise dominates."""

DEFAULT_FOLDS = 5
"""Folds of `verify_heldout`."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Symptom:
    """One row of the symptom -> likely cause table.

    Attributes:
        name: Short name (`offset`, `scale`, `workspace`, `drift`, `rows`, `noise`).
        symptom: What is looked for.
        measured: What was measured, in words with numbers.
        seen: Whether the data show it.
        cause: The likely cause.
        action: What to do.
    """

    name: str
    symptom: str
    measured: str
    seen: bool
    cause: str
    action: str


@dataclass(frozen=True, slots=True, kw_only=True)
class Verification:
    """Predictions of the target in frames the calibration did not fit.

    Attributes:
        heldout: True for `verify_heldout` (folds refitted), False for `verify_result`.
        folds: Number of folds (0 for `verify_result`).
        frames: Per-frame predictions.
        failed_folds: Messages of folds whose fit failed.
        rmse_px: Pooled predicted-corner RMS per coordinate (None: pose-only).
        pnp_floor_px: Pooled PnP RMS per coordinate (None: pose-only).
        corner_rms_m: RMS over frames of the mean corner distance, metres.
        symptoms: The symptom table.
    """

    heldout: bool
    folds: int
    frames: tuple[FramePrediction, ...]
    failed_folds: tuple[str, ...]
    rmse_px: float | None
    pnp_floor_px: float | None
    corner_rms_m: float
    symptoms: tuple[Symptom, ...]


def _spearman(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    from scipy.stats import spearmanr

    if len(a) < 5 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return 0.0, 1.0
    rho, p = spearmanr(a, b)
    return float(rho), float(p)


def _trend_symptom(
    values: np.ndarray,
    errors: np.ndarray,
    *,
    name: str,
    symptom: str,
    correlation: str,
    cause: str,
    action: str,
) -> Symptom:
    """Seen when the error sizes rise with `values` (Spearman rank correlation, p < 0.01)."""
    rho, p = _spearman(values, np.linalg.norm(errors, axis=1))
    return Symptom(
        name=name,
        symptom=symptom,
        measured=f"{correlation} {rho:+.2f} (p = {p:.2g})",
        seen=rho > CORRELATION_MIN and p < 0.01,
        cause=cause,
        action=action,
    )


def _offset_symptom(errors: np.ndarray) -> Symptom:
    n = len(errors)
    mean = errors.mean(axis=0)
    se = errors.std(axis=0, ddof=1) / math.sqrt(n) if n > 1 else np.full(3, math.inf)
    z = float(np.max(np.abs(mean) / np.maximum(se, 1e-12)))
    seen = z > OFFSET_Z and n >= MIN_FRAMES
    shown = 1000.0 * mean  # millimetres in the text
    return Symptom(
        name="offset",
        symptom="the errors share one direction in the camera frame",
        measured=(
            f"mean error ({shown[0]:+.2f}, {shown[1]:+.2f}, {shown[2]:+.2f}) mm, {z:.1f} "
            "standard errors from zero"
        ),
        seen=seen,
        cause="the flange/TCP frame differs from the one calibrated, or the camera mount moved",
        action="check the controller's TCP setting and the mount's screws, then recalibrate",
    )


def _scale_symptom(frames: Sequence[FramePrediction]) -> Symptom:
    ratio = np.array([f.predicted_distance_m / f.distance_m for f in frames if f.distance_m > 0])
    mean = float(np.mean(ratio))
    se = float(np.std(ratio, ddof=1) / math.sqrt(len(ratio))) if len(ratio) > 1 else math.inf
    seen = abs(mean - 1.0) > SCALE_TOLERANCE and abs(mean - 1.0) > 3.0 * se
    return Symptom(
        name="scale",
        symptom="predicted distances are off by a common factor",
        measured=f"predicted / measured distance {mean:.4f} +- {se:.4f}",
        seen=seen,
        cause="wrong target size (square_size) or units in the robot poses",
        action="measure the printed target; check that robot translations are metres",
    )


def _workspace_symptom(
    prepared: PreparedFrames, positions: Sequence[int], errors: np.ndarray
) -> Symptom:
    places = np.array([prepared.base_T_flange[k].translation for k in positions])
    spread = np.linalg.norm(places - places.mean(axis=0), axis=1)
    return _trend_symptom(
        spread,
        errors,
        name="workspace",
        symptom="the errors grow with the frame's distance from the middle of the poses",
        correlation="rank correlation",
        cause="robot kinematic error: the arm's accuracy varies over the workspace",
        action="calibrate with poses where you work; give joints_rad and the robot model so "
        "the kinematics can be calibrated",
    )


def _drift_symptom(frames: Sequence[FramePrediction], errors: np.ndarray) -> Symptom:
    order = np.array([f.index for f in frames], dtype=float)
    return _trend_symptom(
        order,
        errors,
        name="drift",
        symptom="the errors drift with capture order",
        correlation="rank correlation with frame order",
        cause="a loose camera mount, or a target that moved during the run",
        action="fix the mount and the target rigidly, then capture again",
    )


def _without_corners(name: str, *, symptom: str, cause: str) -> Symptom:
    """A symptom that only corners show, for pose-only frames (not seen, nothing to do)."""
    return Symptom(
        name=name,
        symptom=symptom,
        measured="no corners (pose-only frames)",
        seen=False,
        cause=cause,
        action="-",
    )


def _rows_symptom(frames: Sequence[FramePrediction]) -> Symptom:
    rows = np.array([f.row_rms_px for f in frames if f.row_rms_px is not None])
    if rows.size == 0:
        return _without_corners(
            "rows",
            symptom="pixel errors larger along the image rows than across",
            cause="rolling shutter or image/pose timing",
        )
    u, v = (float(np.sqrt(np.mean(rows[:, i] ** 2))) for i in (0, 1))
    ratio = max(u, v) / max(min(u, v), 1e-12)
    return Symptom(
        name="rows",
        symptom="pixel errors much larger in one image direction than the other",
        measured=f"RMS along u {u:.2f} px, along v {v:.2f} px",
        seen=ratio > ROW_RATIO_MIN and max(u, v) > 1.0,
        cause="rolling shutter (motion during readout) or images and poses taken at different times",
        action="let the robot settle before each image (longer settle time) or use a global "
        "shutter; check the time offset between the streams",
    )


def _noise_symptom(rmse: float | None, floor: float | None) -> Symptom:
    if rmse is None or floor is None or floor <= 0:
        return _without_corners("noise", symptom="held-out corners near the PnP floor", cause="-")
    ratio = rmse / floor
    return Symptom(
        name="noise",
        symptom=f"held-out corners within {FLOOR_RATIO_OK:.0f}x of the PnP floor",
        measured=f"{rmse:.3f} px against a floor of {floor:.3f} px ({ratio:.1f}x)",
        seen=ratio <= FLOOR_RATIO_OK,
        cause="nothing wrong: detection noise dominates the error",
        action="none needed",
    )


def _pooled(values: Sequence[tuple[float | None, int]]) -> float | None:
    pairs = [(v, n) for v, n in values if v is not None and n > 0]
    if not pairs:
        return None
    return math.sqrt(sum(v * v * n for v, n in pairs) / sum(n for _, n in pairs))


def _summarise(
    prepared: PreparedFrames,
    positions: Sequence[int],
    frames: list[FramePrediction],
    *,
    heldout: bool,
    folds: int,
    failed: Sequence[str],
) -> Verification:
    if not frames:
        msg = f"verification: no frame could be predicted ({'; '.join(failed) or 'no frames'})"
        raise InvalidInputError(msg)
    kept = list(positions)
    errors = np.array([f.error_m for f in frames])
    counts = [f.n_corners for f in frames]
    rmse = _pooled([(f.rmse_px, n) for f, n in zip(frames, counts, strict=True)])
    floor = _pooled([(f.pnp_rmse_px, n) for f, n in zip(frames, counts, strict=True)])
    symptoms = (
        _offset_symptom(errors),
        _scale_symptom(frames),
        _workspace_symptom(prepared, kept, errors),
        _drift_symptom(frames, errors),
        _rows_symptom(frames),
        _noise_symptom(rmse, floor),
    )
    return Verification(
        heldout=heldout,
        folds=folds,
        frames=tuple(frames),
        failed_folds=tuple(failed),
        rmse_px=rmse,
        pnp_floor_px=floor,
        corner_rms_m=float(np.sqrt(np.mean([f.corner_error_m**2 for f in frames]))),
        symptoms=symptoms,
    )


POSE_PARAMETERS = 12
"""Parameters a hand-eye fit estimates from the frames it uses: the mount and the target pose."""

FAIL_P = 1e-4
"""A p-value below this: the frames' errors do not belong to the result's (FAIL)."""

CHECK_P = 0.01
"""A p-value below this (and not below `FAIL_P`): the errors are larger than the fit's (CHECK)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Judgement:
    """Whether the predicted frames' errors are the size the result's own fit makes expect.

    The hypothesis "these frames belong to the result" says a frame's squared target error
    (origin distance, orientation angle) is distributed as in the result's own fit, inflated
    by prediction (`(1 + k/m) / (1 - k/m)`: k = 12 pose parameters, m = 6 per fitted frame, as
    for a least-squares fit's out-of-sample against its in-sample error). The ratio of the mean
    squared errors is F-distributed with one degree of freedom per frame (conservative: a
    frame's error components are not independent); the smaller p of translation and rotation,
    doubled for the two tests, gives the level.

    Attributes:
        level: GOOD, CHECK (p < 0.01) or FAIL (p < 1e-4).
        text: The verdict in words.
        translation_ratio: RMS target origin error over what the result's fit makes expect.
        rotation_ratio: The same for the orientation.
        p_value: The test's p-value (None: the result holds no in-sample residuals to compare).
    """

    level: Level
    text: str
    translation_ratio: float | None
    rotation_ratio: float | None
    p_value: float | None


def _ratio_test(predicted: np.ndarray, fitted: np.ndarray) -> tuple[float, float]:
    """(RMS ratio over the expected, one-sided p) of predicted against in-sample squared errors."""
    from scipy.stats import f as fisher

    m = 6 * len(fitted)
    inflation = (1 + POSE_PARAMETERS / m) / (1 - POSE_PARAMETERS / m)
    expected = float(np.mean(fitted**2)) * inflation
    ratio = float(np.mean(predicted**2)) / max(expected, 1e-300)
    return math.sqrt(ratio), float(fisher.sf(ratio, len(predicted), len(fitted)))


def judge(
    verification: Verification,
    *,
    fitted_translation_m: Sequence[float],
    fitted_rotation_rad: Sequence[float],
) -> Judgement:
    """Judge the predictions against the result's own per-frame target residuals (`Judgement`).

    Args:
        verification: The predictions (`verify_result` or `verify_heldout`).
        fitted_translation_m: The result's in-sample target origin residual per fitted frame
            (the result document's `residuals.per_pose`), metres.
        fitted_rotation_rad: The same for the orientation, radians.
    """
    fitted_t = np.asarray(fitted_translation_m, dtype=np.float64)
    fitted_r = np.asarray(fitted_rotation_rad, dtype=np.float64)
    if 6 * len(fitted_t) <= POSE_PARAMETERS or len(fitted_r) != len(fitted_t):
        return Judgement(
            level=Level.CHECK,
            text="CHECK: the result holds too few in-sample residuals to judge the predictions by",
            translation_ratio=None,
            rotation_ratio=None,
            p_value=None,
        )
    errors = np.array([np.linalg.norm(f.error_m) for f in verification.frames])
    angles = np.array([f.rotation_error_rad for f in verification.frames])
    t_ratio, t_p = _ratio_test(errors, fitted_t)
    r_ratio, r_p = _ratio_test(angles, fitted_r)
    p = min(1.0, 2.0 * min(t_p, r_p))
    seen = (
        f"target errors {t_ratio:.2g}x (translation) and {r_ratio:.2g}x (rotation) what the "
        f"result's own fit makes expect (p = {p:.2g})"
    )
    if p < FAIL_P:
        where = "its own data set's held-out frames" if verification.heldout else "these frames"
        text = (
            f"FAIL: the result does not predict {where}: {seen}; the frames belong to another "
            "cell or camera, or the mount, the target or the TCP moved (see the symptoms)"
        )
        return Judgement(
            level=Level.FAIL,
            text=text,
            translation_ratio=t_ratio,
            rotation_ratio=r_ratio,
            p_value=p,
        )
    level = Level.CHECK if p < CHECK_P else Level.GOOD
    text = f"{level.value}: {seen}" + ("; check the symptoms" if level is Level.CHECK else "")
    return Judgement(
        level=level, text=text, translation_ratio=t_ratio, rotation_ratio=r_ratio, p_value=p
    )


def verify_result(
    prepared: PreparedFrames,
    *,
    mount: Pose,
    target_pose: Pose,
    camera: CameraModel | None,
    base_T_flange: Sequence[Pose] | None = None,
    target_scale: float = 1.0,
) -> Verification:
    """Predict every frame of a verification set with a calibration (module docstring).

    `target_scale`: the target size (over the nominal) the calibration was solved with.

    `base_T_flange`: the frames' robot poses under the calibration's kinematics (None: as
    reported; `handeye.io.exporters.kinematics.corrected_poses` makes them from a result).

    Raises:
        InvalidInputError: If no frame is usable.
    """
    frames = predictions(
        prepared,
        mount=mount,
        target_pose=target_pose,
        camera=camera,
        base_T_flange=base_T_flange,
        target_scale=target_scale,
    )
    positions = list(range(prepared.n_used))
    return _summarise(prepared, positions, list(frames), heldout=False, folds=0, failed=())


def verify_heldout(
    prepared: PreparedFrames,
    options: CalibrationOptions = DEFAULT_OPTIONS,
    *,
    folds: int = DEFAULT_FOLDS,
    progress: Callable[[int, int], None] | None = None,
    processes: int = 1,
) -> Verification:
    """Predict each fold's frames from a fit of the other folds (module docstring).

    The folds are those of `handeye evaluate` (`handeye.validation.folds`): each fit carries
    the data set's priors and, for a robot stream, the offset estimated on its training frames.
    `progress` is called with (folds fitted, folds); `processes` worker processes fit them.

    Raises:
        InvalidInputError: If there are too few frames for the folds.
    """
    n = prepared.n_used
    folds = min(folds, n)
    fold_of = fold_assignment(n, folds)
    fits = run_folds(
        prepared,
        {"result": options},
        fold_of,
        processes=processes,
        tick=counted(folds, progress),
    )
    frames: dict[int, FramePrediction] = {}
    failed = []
    for f in range(folds):
        held = fits["result", f]
        if held.failure is not None:
            failed.append(held.failure)
        frames.update(zip(held.positions, held.frames, strict=True))
    positions = sorted(frames)
    return _summarise(
        prepared,
        positions,
        [frames[k] for k in positions],
        heldout=True,
        folds=folds,
        failed=failed,
    )


__all__ = [
    "DEFAULT_FOLDS",
    "FramePrediction",
    "Judgement",
    "Symptom",
    "Verification",
    "judge",
    "verify_heldout",
    "verify_result",
]
