"""The time offset between a robot pose stream and the camera's frames, with the mount.

The camera frames carry camera-clock times `c_i`; the robot stream is on the robot's clock.
The offset `s` (seconds, camera clock minus robot clock) puts frame i at robot time `c_i - s`,
where the robot stream is interpolated on SE(3) (`handeye.data.streams.PoseStream.at`).

Two stages:

1. Coarse, which cannot lock on a wrong minimum: the rotation speed between consecutive frames
   is the same for the camera and the flange (the hand-eye transform does not change it), so the
   camera's speeds are correlated with the robot stream's at `c_i - s` over a grid of offsets
   within +- `search_s` (default 1 s, 10 ms steps, then 1 ms steps around the peak).
2. Fine: one least-squares fit of the mount `X`, the target pose `Y` and `s` together, with
   residual `Y^-1 A_i(c_i - s) X B_i` per frame (eye-in-hand `A = base_T_flange`,
   `B = camera_T_target`, `X = flange_T_camera`, `Y = base_T_target`; eye-to-hand
   `A = flange_T_base`, `X = base_T_camera`, `Y = flange_T_target`), whitened by the inverse
   Cholesky factor of the residuals' 6x6 covariance (rotation and translation errors of a
   tracked pose are correlated), started from a closed form (Park) at the coarse offset;
   frames with a residual beyond the chi-square 99.9 % point are dropped, twice.

The offset's standard deviation is the larger of two: that fit's covariance (the inverse
Gauss-Newton information), inflated by `(1 + rho) / (1 - rho)` where `rho` is the residuals'
lag-1 autocorrelation in time order (stream residuals are rarely independent from frame to
frame), and a delete-a-block jackknife over `JACKKNIFE_BLOCKS` contiguous spans of time, which
sees errors correlated over seconds (on the ETH streams the two halves of a run disagreed by
several times the first alone).
The solve then runs the ordinary pipeline with the robot poses at `c_i - s`, and the mount's
covariance gains `g g^T var(s)` with `g = Cov(mount, s) / var(s)` from the joint fit: the
mount's sensitivity to the offset times the offset's variance, which is what the joint
covariance's mount block adds over the block at a fixed offset.

Why a profile rather than a bundle parameter: the bundle stays untouched (other work changes
it), the offset is estimated from the pose chain alone (for images, from the PnP poses), and the
result is the same first-order covariance as a joint solve.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from handeye._types import FloatArray
from handeye.choices import Method, Setup
from handeye.data.streams import DEFAULT_MAX_GAP_S, PoseStream, rotation_speeds
from handeye.errors import InvalidInputError, SolverError
from handeye.geometry import Pose
from handeye.solvers.chain import spread_indices
from handeye.solvers.classic import solve_classic

logger = logging.getLogger(__name__)

DEFAULT_SEARCH_S = 1.0
"""Half-width of the coarse offset search, seconds."""

COARSE_STEP_S = 0.01
"""Grid step of the coarse search, seconds (then 1 ms steps within +- 2 steps of its peak)."""

FINE_STEP_S = 0.001
"""Grid step of the coarse search's second pass, seconds."""

MIN_OVERLAP_FRACTION = 0.5
"""An offset is only scored when at least this fraction of the frames lie in the robot stream."""

OUTLIER_CHI2_6DOF = 22.46
"""Chi-square 99.9 % point with 6 degrees of freedom: frames above it leave the fine fit."""

MIN_FRAMES = 6
"""Fewest frames inside the robot stream for an offset estimate."""

JACKKNIFE_BLOCKS = 8
"""Contiguous time blocks of the delete-a-block jackknife of the offset's variance."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TimeOffset:
    """The estimated clock offset.

    Attributes:
        seconds: Camera clock minus robot clock, seconds (frame i is at robot time
            `time_s - seconds`).
        std_seconds: Its standard deviation, seconds.
        coarse_seconds: The rotation-speed correlation's estimate, seconds.
        n_frames: Frames in the fine fit.
        mount_sensitivity: d mount / d seconds (rotation rad/s about the parent's axes, then
            translation m/s), shape (6,).
    """

    seconds: float
    std_seconds: float
    coarse_seconds: float
    n_frames: int
    mount_sensitivity: tuple[float, ...]


def coarse_offset(
    stream: PoseStream,
    times_s: FloatArray,
    camera_rotation: FloatArray,
    *,
    search_s: float = DEFAULT_SEARCH_S,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> float:
    """Offset maximising the correlation of the camera's and the robot's rotation speeds.

    Args:
        stream: Robot stream (`base_T_flange` or its inverse: the speed is the same).
        times_s: Camera frame times, seconds, increasing, shape (N,).
        camera_rotation: The frames' camera rotations (N, 3, 3) (either direction).
        search_s: Half-width of the search, seconds.
        max_gap_s: Longest robot stream gap bridged.

    Returns:
        Camera clock minus robot clock, seconds.

    Raises:
        InvalidInputError: If no offset in the search leaves enough frames in the stream.
    """
    camera_speed = rotation_speeds(camera_rotation, times_s)
    needed = max(3.0, MIN_OVERLAP_FRACTION * len(camera_speed))

    def scores(offsets_s: FloatArray) -> FloatArray:
        """Correlation at each offset (-inf where too few frames lie in the stream)."""
        query = (times_s[None, :] - offsets_s[:, None]).reshape(-1)
        rot, _, valid = stream.at(query, max_gap_s=max_gap_s)
        n = len(times_s)
        rot = rot.reshape(len(offsets_s), n, 3, 3)
        cos = (np.einsum("gnij,gnij->gn", rot[:, :-1], rot[:, 1:]) - 1.0) / 2.0
        robot_speed = np.arccos(np.clip(cos, -1.0, 1.0)) / np.diff(times_s)[None, :]
        ok = valid.reshape(-1, n)[:, :-1] & valid.reshape(-1, n)[:, 1:]
        out = np.full(len(offsets_s), -math.inf)
        for g in np.flatnonzero(ok.sum(axis=1) >= needed):
            a, b = camera_speed[ok[g]], robot_speed[g, ok[g]]
            if np.std(a) > 0.0 and np.std(b) > 0.0:
                out[g] = float(np.corrcoef(a, b)[0, 1])
        return out

    grid = np.arange(-search_s, search_s + COARSE_STEP_S / 2, COARSE_STEP_S)
    coarse = scores(grid)
    if not np.isfinite(coarse).any():
        msg = (
            f"time offset: expected the camera frames to overlap the robot stream for an "
            f"offset within +-{search_s:g} s, got no such offset"
        )
        raise InvalidInputError(msg)
    best = float(grid[int(np.argmax(coarse))])
    fine = best + np.arange(-2 * COARSE_STEP_S, 2 * COARSE_STEP_S + FINE_STEP_S / 2, FINE_STEP_S)
    return float(fine[int(np.argmax(scores(fine)))])


def _relative(stream: PoseStream, reference_s: float) -> PoseStream:
    return dataclasses.replace(stream, times_s=stream.times_s - reference_s)


def _poses_arrays(poses: Sequence[Pose]) -> tuple[FloatArray, FloatArray]:
    return (
        np.array([p.rotation for p in poses], dtype=np.float64),
        np.array([p.translation for p in poses], dtype=np.float64),
    )


class _ChainFit:
    """Residuals of `Y^-1 A(c - s) X B` over (X, Y, s) increments (left rotations)."""

    def __init__(
        self,
        stream: PoseStream,
        times_s: FloatArray,
        camera_T_target: Sequence[Pose],
        *,
        setup: Setup,
        start: tuple[Pose, Pose, float],
        max_gap_s: float,
    ) -> None:
        self.stream, self.times, self.setup, self.max_gap_s = stream, times_s, setup, max_gap_s
        self.b_rot, self.b_trans = _poses_arrays(camera_T_target)
        self.x0, self.y0, self.s0 = start
        self.whitening = np.eye(6)

    def robot(self, offset_s: float) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        rot, trans, valid = self.stream.at(self.times - offset_s, max_gap_s=self.max_gap_s)
        if self.setup is Setup.EYE_TO_HAND:
            rot = np.transpose(rot, (0, 2, 1))
            trans = -np.einsum("nij,nj->ni", rot, trans)
        return rot, trans, valid

    def unpack(self, p: FloatArray) -> tuple[Pose, Pose, float]:
        x = Pose.from_rotvec(p[0:3], np.zeros(3)) @ Pose(self.x0.rotation, np.zeros(3))
        y = Pose.from_rotvec(p[6:9], np.zeros(3)) @ Pose(self.y0.rotation, np.zeros(3))
        return (
            Pose(x.rotation, self.x0.translation + p[3:6]),
            Pose(y.rotation, self.y0.translation + p[9:12]),
            self.s0 + float(p[12]),
        )

    def raw(self, p: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Rotation (N, 3) rad and translation (N, 3) m residuals."""
        x, y, s = self.unpack(p)
        a_rot, a_trans, _ = self.robot(s)
        yr_t = y.rotation.T
        rot = yr_t @ a_rot @ x.rotation @ self.b_rot
        trans = np.einsum(
            "ij,nj->ni",
            yr_t,
            np.einsum("nij,nj->ni", a_rot, self.b_trans @ x.rotation.T + x.translation)
            + a_trans
            - y.translation,
        )
        return Rotation.from_matrix(rot).as_rotvec(), trans

    def stacked(self, p: FloatArray) -> FloatArray:
        """Per-frame residuals (N, 6): rotation rad, then translation m."""
        return np.concatenate(self.raw(p), axis=1)

    def whiten_at(self, p: FloatArray) -> None:
        """Weight by the inverse Cholesky factor of the residuals' 6x6 covariance at `p`."""
        r = self.stacked(p)
        cov = r.T @ r / len(r) + np.eye(6) * 1e-18
        self.whitening = np.linalg.inv(np.linalg.cholesky(cov))

    def weighted(self, p: FloatArray) -> FloatArray:
        return np.asarray((self.stacked(p) @ self.whitening.T).reshape(-1), dtype=np.float64)


def _start(
    stream: PoseStream,
    times_s: FloatArray,
    camera_T_target: Sequence[Pose],
    *,
    setup: Setup,
    offset_s: float,
) -> tuple[Pose, Pose]:
    """Park's closed form on at most `START_MAX_FRAMES` frames spread over the set."""
    rot, trans, _ = stream.at(times_s - offset_s, max_gap_s=math.inf)
    spread = spread_indices(len(times_s))
    result = solve_classic(
        [Pose(rot[i], trans[i]) for i in spread],
        [camera_T_target[i] for i in spread],
        setup=setup,
        method=Method.PARK,
    )
    return result.mount, result.target_pose


def _lag1_autocorrelation(residuals: FloatArray) -> float:
    """Mean lag-1 autocorrelation of the residual columns (N, k), clipped to [0, 0.95]."""
    centred = residuals - residuals.mean(axis=0)
    den = np.sum(centred**2, axis=0)
    num = np.sum(centred[1:] * centred[:-1], axis=0)
    rho = float(np.mean(num[den > 0] / den[den > 0])) if np.any(den > 0) else 0.0
    return min(max(rho, 0.0), 0.95)


@dataclass(frozen=True, slots=True, kw_only=True)
class _Frames:
    """What every fit of the offset reads: the robot stream, the frames and the setup.

    Attributes:
        stream: The robot stream (time relative to its start).
        times: Camera time of each frame (relative to the stream's start), seconds.
        poses: `camera_T_target` of each frame.
        setup: Eye-in-hand or eye-to-hand.
        max_gap_s: Longest robot stream gap bridged, seconds.
    """

    stream: PoseStream
    times: FloatArray
    poses: Sequence[Pose]
    setup: Setup
    max_gap_s: float

    def subset(self, index: NDArray[np.intp]) -> _Frames:
        """The frames at `index`, in its order."""
        return dataclasses.replace(
            self, times=self.times[index], poses=[self.poses[i] for i in index]
        )


def _fit(frames: _Frames, start: tuple[Pose, Pose, float]) -> tuple[_ChainFit, FloatArray, Any]:
    """One whitened joint fit of mount, target pose and offset from `start`.

    Two passes: weights from the start's residuals, then from the fit's (one pass leaves the
    jackknife's refits too close together: the ETH sim halves then differ by 4.0 sigma, not 2.9).
    """
    fit = _ChainFit(
        frames.stream,
        frames.times,
        frames.poses,
        setup=frames.setup,
        start=start,
        max_gap_s=frames.max_gap_s,
    )
    p = np.zeros(13)
    solution = None
    for _ in range(2):
        fit.whiten_at(p)
        solution = least_squares(fit.weighted, p, method="lm", x_scale="jac")
        p = np.asarray(solution.x, dtype=np.float64)
    return fit, p, solution


def _block_jackknife_variance(frames: _Frames, start: tuple[Pose, Pose, float]) -> float:
    """The offset's variance from a delete-a-block jackknife over spans of time.

    `JACKKNIFE_BLOCKS` contiguous blocks, each left out once: errors correlated over seconds,
    which the lag-1 inflation misses, move the refits apart. 0 with too few frames or fits.
    """
    n = len(frames.times)
    if n < JACKKNIFE_BLOCKS * MIN_FRAMES // 2:
        return 0.0
    blocks = np.array_split(np.arange(n), JACKKNIFE_BLOCKS)
    offsets = []
    for block in blocks:
        rest = np.setdiff1d(np.arange(n), block)
        _, p, solution = _fit(frames.subset(rest), start)
        if solution.success:
            offsets.append(start[2] + float(p[12]))
    k = len(offsets)
    if k < JACKKNIFE_BLOCKS // 2:
        return 0.0
    values = np.asarray(offsets)
    return float((k - 1) / k * np.sum((values - values.mean()) ** 2))


def estimate_time_offset(
    stream: PoseStream,
    times_s: Sequence[float] | FloatArray,
    camera_T_target: Sequence[Pose],
    *,
    setup: Setup,
    search_s: float = DEFAULT_SEARCH_S,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> TimeOffset:
    """Estimate the camera-minus-robot clock offset jointly with the mount.

    Args:
        stream: The robot stream, `base_T_flange` over robot time.
        times_s: Camera time of each frame, seconds (any order).
        camera_T_target: Target pose in the camera frame of each frame.
        setup: Eye-in-hand or eye-to-hand.
        search_s: Half-width of the coarse search, seconds.
        max_gap_s: Longest robot stream gap bridged, seconds.

    Returns:
        The offset, its standard deviation and the mount's sensitivity to it.

    Raises:
        InvalidInputError: If fewer than `MIN_FRAMES` frames lie in the robot stream.
        SolverError: If the fine fit does not converge.
    """
    setup = Setup.parse(setup)
    order = np.argsort(np.asarray(times_s, dtype=np.float64), kind="stable")
    reference_s = stream.span_s[0]  # epoch stamps leave no digits for millisecond steps
    stream = _relative(stream, reference_s)
    times = np.asarray(times_s, dtype=np.float64)[order] - reference_s
    poses = [camera_T_target[i] for i in order]
    camera_rot, _ = _poses_arrays(poses)
    coarse = coarse_offset(stream, times, camera_rot, search_s=search_s, max_gap_s=max_gap_s)
    _, _, valid = stream.at(times - coarse, max_gap_s=max_gap_s)
    keep = np.flatnonzero(valid)
    if len(keep) < MIN_FRAMES:
        msg = (
            f"time offset: expected >= {MIN_FRAMES} frames inside the robot stream at the "
            f"coarse offset {coarse:+.3f} s, got {len(keep)}"
        )
        raise InvalidInputError(msg)
    x0, y0 = _start(stream, times[keep], [poses[i] for i in keep], setup=setup, offset_s=coarse)
    start = (x0, y0, coarse)
    frames = _Frames(stream=stream, times=times, poses=poses, setup=setup, max_gap_s=max_gap_s)
    for attempt in range(3):
        fit, p, solution = _fit(frames.subset(keep), start)
        chi2 = np.sum(fit.weighted(p).reshape(-1, 6) ** 2, axis=1)
        inliers = chi2 <= OUTLIER_CHI2_6DOF
        if inliers.all() or inliers.sum() < MIN_FRAMES or attempt == 2:
            break
        keep, start = keep[inliers], fit.unpack(p)
    if not solution.success:
        msg = f"time offset: the joint fit did not converge: {solution.message}"
        raise SolverError(msg)
    jac = np.asarray(solution.jac, dtype=np.float64)
    dof = max(solution.fun.size - p.size, 1)
    covariance = np.linalg.pinv(jac.T @ jac) * float(solution.fun @ solution.fun) / dof
    rho = _lag1_autocorrelation(fit.weighted(p).reshape(-1, 6))
    covariance *= (1.0 + rho) / (1.0 - rho)
    seconds = fit.unpack(p)[2]
    var_fit = float(covariance[12, 12])
    var_blocks = _block_jackknife_variance(frames.subset(keep), fit.unpack(p))
    var_s = max(var_fit, var_blocks)
    sensitivity = covariance[0:6, 12] / var_fit if var_fit > 0 else np.zeros(6)
    logger.info(
        "time offset %+.4f s +- %.4f s (fit %.4f s with lag-1 autocorrelation %.2f, time-block "
        "jackknife %.4f s; coarse %+.4f s, %d frames)",
        seconds,
        math.sqrt(max(var_s, 0.0)),
        math.sqrt(max(var_fit, 0.0)),
        rho,
        math.sqrt(max(var_blocks, 0.0)),
        coarse,
        len(fit.times),
    )
    return TimeOffset(
        seconds=seconds,
        std_seconds=math.sqrt(max(var_s, 0.0)),
        coarse_seconds=coarse,
        n_frames=len(fit.times),
        mount_sensitivity=tuple(float(v) for v in sensitivity),
    )


__all__ = [
    "DEFAULT_SEARCH_S",
    "TimeOffset",
    "coarse_offset",
    "estimate_time_offset",
]
