"""A TF buffer over recorded transforms: chain lookup through intermediate frames, in time.

Conventions:
    An edge (parent, child) holds samples of `parent_T_child` (tf's `header.frame_id` ->
    `child_frame_id`: the pose of the child frame in the parent frame), translation in metres,
    rotation as a unit quaternion (x, y, z, w) as ROS writes it. Static edges (`/tf_static`)
    hold one transform valid at all times. A dynamic edge is interpolated between the two
    samples around the query time, linearly in translation and by slerp in rotation; it is
    never extrapolated, and a gap longer than `max_gap_s` between those two samples counts as
    missing data. `lookup(parent, child, time_s)` composes the edges from the two frames' common
    ancestor, like tf2's `lookup_transform(parent, child, time)`. Frame names lose a leading
    `/` (ROS 1 style).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from handeye._types import FloatArray, Mat4
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose

logger = logging.getLogger(__name__)

DEFAULT_MAX_GAP_S = 0.5
"""Longest time between two samples of a dynamic edge that is still interpolated, seconds."""

STAMP_TOL_S = 1e-6
"""Query times this close outside a dynamic edge's range count as inside it, seconds."""

QUAT_NORM_TOL = 1e-3
"""Largest accepted deviation of a recorded quaternion's norm from 1."""


class TransformUnavailableError(HandEyeError):
    """No transform between two frames at the requested time (unknown frame, gap, range)."""


def frame_name(name: str) -> str:
    """Normalise a TF frame name (strip a leading `/`, as tf2 does)."""
    return str(name).strip().lstrip("/")


def _matrix(translation: Any, quat_xyzw: Any) -> Mat4:
    x, y, z, w = (float(v) for v in quat_xyzw)
    m = np.eye(4)
    m[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    m[:3, 3] = np.asarray(translation, dtype=np.float64)
    return m


def _slerp(q0: FloatArray, q1: FloatArray, alpha: float) -> FloatArray:
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 1.0 - 1e-12:
        q = q0 + alpha * (q1 - q0)
        return np.asarray(q / np.linalg.norm(q), dtype=np.float64)
    theta = math.acos(min(1.0, dot))
    s = math.sin(theta)
    q = (math.sin((1.0 - alpha) * theta) * q0 + math.sin(alpha * theta) * q1) / s
    return np.asarray(q, dtype=np.float64)


@dataclass(slots=True)
class _Edge:
    """Samples of one parent_T_child edge."""

    parent: str
    child: str
    static: bool
    times: list[float] = field(default_factory=list)
    translations: list[FloatArray] = field(default_factory=list)
    quats: list[FloatArray] = field(default_factory=list)
    _sorted: tuple[FloatArray, FloatArray, FloatArray] | None = None

    def add(self, time_s: float, translation: FloatArray, quat: FloatArray) -> None:
        if self.static:
            self.times, self.translations, self.quats = [time_s], [translation], [quat]
        else:
            self.times.append(time_s)
            self.translations.append(translation)
            self.quats.append(quat)
        self._sorted = None

    def arrays(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        if self._sorted is None:
            times = np.asarray(self.times, dtype=np.float64)
            order = np.argsort(times, kind="stable")
            times = times[order]
            trans = np.asarray(self.translations, dtype=np.float64)[order]
            quats = np.asarray(self.quats, dtype=np.float64)[order]
            # Repeated stamps: the last recorded sample wins (as tf2's cache does).
            keep = np.append(np.diff(times) > 0.0, True)
            self._sorted = (times[keep], trans[keep], quats[keep])
        return self._sorted

    def matrix_at(self, time_s: float, max_gap_s: float) -> Mat4:
        times, trans, quats = self.arrays()
        if self.static:
            return _matrix(trans[0], quats[0])
        if time_s < times[0] - STAMP_TOL_S or time_s > times[-1] + STAMP_TOL_S:
            msg = (
                f"tf {self.parent} -> {self.child}: no data at t = {time_s:.3f} s (recorded "
                f"{times[0]:.3f} .. {times[-1]:.3f} s; no extrapolation)"
            )
            raise TransformUnavailableError(msg)
        k = int(np.searchsorted(times, time_s, side="left"))
        if k < len(times) and abs(times[k] - time_s) <= STAMP_TOL_S:
            return _matrix(trans[k], quats[k])
        if k > 0 and abs(times[k - 1] - time_s) <= STAMP_TOL_S:
            return _matrix(trans[k - 1], quats[k - 1])
        k = min(max(k, 1), len(times) - 1)
        t0, t1 = times[k - 1], times[k]
        if t1 - t0 > max_gap_s:
            msg = (
                f"tf {self.parent} -> {self.child}: gap of {t1 - t0:.3f} s around t = "
                f"{time_s:.3f} s (expected samples <= {max_gap_s:.3f} s apart)"
            )
            raise TransformUnavailableError(msg)
        alpha = (time_s - t0) / (t1 - t0)
        return _matrix(
            trans[k - 1] + alpha * (trans[k] - trans[k - 1]), _slerp(quats[k - 1], quats[k], alpha)
        )


class TfBuffer:
    """Recorded TF transforms with chain lookup and interpolation (module docstring).

    Args:
        max_gap_s: Longest time between two samples of a dynamic edge that is interpolated.
    """

    def __init__(self, *, max_gap_s: float = DEFAULT_MAX_GAP_S) -> None:
        if not math.isfinite(max_gap_s) or max_gap_s <= 0.0:
            msg = f"tf buffer: expected max_gap_s > 0, got {max_gap_s!r}"
            raise InvalidInputError(msg)
        self.max_gap_s = float(max_gap_s)
        self._edges: dict[str, _Edge] = {}  # keyed by child: a TF tree has one parent per frame

    def add(
        self,
        *,
        parent: str,
        child: str,
        time_s: float,
        translation: Any,
        quat_xyzw: Any,
        static: bool,
    ) -> None:
        """Record one transform `parent_T_child` (a TransformStamped).

        Raises:
            InvalidInputError: If a value is not finite, the quaternion is not unit length, or
                the edge would make a frame its own ancestor.
        """
        parent, child = frame_name(parent), frame_name(child)
        t = np.asarray(translation, dtype=np.float64).reshape(-1)
        q = np.asarray(quat_xyzw, dtype=np.float64).reshape(-1)
        where = f"tf {parent} -> {child} at t = {time_s:.3f} s"
        if t.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(np.append(t, q))):
            msg = f"{where}: expected a finite translation (3) and quaternion (4), got {t}, {q}"
            raise InvalidInputError(msg)
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > QUAT_NORM_TOL:
            msg = f"{where}: expected a unit quaternion (norm 1 +- {QUAT_NORM_TOL}), got norm {norm:.6f}"
            raise InvalidInputError(msg)
        if parent == child:
            msg = f"{where}: expected different parent and child frames"
            raise InvalidInputError(msg)
        edge = self._edges.get(child)
        if edge is None or edge.parent != parent or edge.static != static:
            if edge is not None and edge.parent != parent:
                logger.warning(
                    "tf: frame %s changes parent from %s to %s; using the latest",
                    child,
                    edge.parent,
                    parent,
                )
            if child in self._ancestors(parent, include_self=True):
                msg = f"{where}: this edge would make {child} its own ancestor"
                raise InvalidInputError(msg)
            edge = _Edge(parent=parent, child=child, static=static)
            self._edges[child] = edge
        edge.add(float(time_s), t, q / norm)

    @property
    def frames(self) -> tuple[str, ...]:
        """Every frame name seen, sorted."""
        names = set(self._edges) | {e.parent for e in self._edges.values()}
        return tuple(sorted(names))

    def _ancestors(self, frame: str, *, include_self: bool) -> list[str]:
        chain = [frame] if include_self else []
        seen = {frame}
        current = frame
        while current in self._edges:
            current = self._edges[current].parent
            if current in seen:  # pragma: no cover - add() refuses cycles
                break
            seen.add(current)
            chain.append(current)
        return chain

    def _path(self, parent: str, child: str) -> tuple[list[_Edge], list[_Edge]]:
        """Edges from the common ancestor down to `parent` and down to `child`."""
        parent, child = frame_name(parent), frame_name(child)
        known = set(self.frames)
        for name in (parent, child):
            if name not in known:
                shown = ", ".join(sorted(known)[:20]) or "none"
                msg = f"tf: unknown frame {name!r} (frames in the recording: {shown})"
                raise TransformUnavailableError(msg)
        up_parent = self._ancestors(parent, include_self=True)
        up_child = self._ancestors(child, include_self=True)
        common = next((f for f in up_child if f in set(up_parent)), None)
        if common is None:
            msg = (
                f"tf: no path from {parent} to {child} (their trees have roots "
                f"{up_parent[-1]} and {up_child[-1]})"
            )
            raise TransformUnavailableError(msg)
        to_parent = [self._edges[f] for f in up_parent[: up_parent.index(common)]]
        to_child = [self._edges[f] for f in up_child[: up_child.index(common)]]
        return to_parent[::-1], to_child[::-1]

    def _chain_matrix(self, edges: Sequence[_Edge], time_s: float) -> Mat4:
        m = np.eye(4)
        for edge in edges:
            m = m @ edge.matrix_at(time_s, self.max_gap_s)
        return m

    def _relative(self, parent: str, child: str, time_s: float) -> Mat4:
        to_parent, to_child = self._path(parent, child)
        a_T_parent = self._chain_matrix(to_parent, time_s)
        a_T_child = self._chain_matrix(to_child, time_s)
        r, t = a_T_parent[:3, :3], a_T_parent[:3, 3]
        inv = np.eye(4)
        inv[:3, :3] = r.T
        inv[:3, 3] = -r.T @ t
        return np.asarray(inv @ a_T_child, dtype=np.float64)

    def lookup(self, parent: str, child: str, time_s: float) -> Pose:
        """Return `parent_T_child` at `time_s` (seconds, the recording's clock).

        Raises:
            TransformUnavailableError: If a frame is unknown, the frames are not connected, or
                a dynamic edge on the path has no data around `time_s`.
        """
        m = self._relative(parent, child, time_s)
        return Pose(m[:3, :3], m[:3, 3])

    def is_static(self, parent: str, child: str) -> bool:
        """True when every edge between the two frames is static."""
        to_parent, to_child = self._path(parent, child)
        return all(e.static for e in (*to_parent, *to_child))

    def stamps(self, parent: str, child: str) -> FloatArray:
        """Sorted sample times of the dynamic edges between the two frames, seconds, (N,)."""
        to_parent, to_child = self._path(parent, child)
        times = [e.arrays()[0] for e in (*to_parent, *to_child) if not e.static]
        if not times:
            return np.zeros(0)
        return np.unique(np.concatenate(times))

    def max_speeds(
        self, parent: str, child: str, start_s: float, end_s: float, *, step_s: float
    ) -> tuple[float, float]:
        """Largest linear and angular speed of `child` in `parent` over [start_s, end_s].

        Speeds are finite differences between poses `step_s` apart (at most), i.e. averages
        over that step, which keeps TF stamp jitter out of them.

        Returns:
            (metres per second, radians per second).

        Raises:
            TransformUnavailableError: If the transform is unavailable somewhere in the interval.
        """
        if end_s < start_s or step_s <= 0.0:
            msg = f"tf speeds: expected start <= end and step > 0, got {start_s}, {end_s}, {step_s}"
            raise InvalidInputError(msg)
        n = max(2, math.ceil((end_s - start_s) / step_s) + 1)
        grid = np.linspace(start_s, end_s, n)
        mats = [self._relative(parent, child, float(t)) for t in grid]
        dt = float(grid[1] - grid[0]) if n > 1 else 1.0
        if dt <= 0.0:
            return 0.0, 0.0
        linear = 0.0
        angular = 0.0
        for a, b in itertools.pairwise(mats):
            linear = max(linear, float(np.linalg.norm(b[:3, 3] - a[:3, 3])) / dt)
            cos = (float(np.trace(a[:3, :3].T @ b[:3, :3])) - 1.0) / 2.0
            angular = max(angular, math.acos(min(1.0, max(-1.0, cos))) / dt)
        return linear, angular


__all__ = [
    "DEFAULT_MAX_GAP_S",
    "TfBuffer",
    "TransformUnavailableError",
    "frame_name",
]
