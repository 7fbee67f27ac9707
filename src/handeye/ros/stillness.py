"""Still moments of a recorded robot: which sample times to trust.

A sample is still when the flange's linear and angular speed in the base frame stay below
`StillnessCriteria` over +- `window_s` around its time (speeds are finite differences of TF
poses `step_s` apart, see `TfBuffer.max_speeds`). Consecutive still samples with the robot
still between them form one still moment; `select_still` keeps the middle sample of each
moment (or every still sample) and counts what it skipped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np

from handeye.errors import InvalidInputError
from handeye.ros.tf import TfBuffer, TransformUnavailableError

DEFAULT_MAX_SPEED_M_PER_S = 1e-3
"""Stillness: largest flange speed, metres per second (1 mm/s)."""

DEFAULT_MAX_ANGULAR_SPEED_RAD_PER_S = float(np.deg2rad(0.1))
"""Stillness: largest flange angular speed, radians per second (0.1 deg/s)."""

DEFAULT_WINDOW_S = 0.25
"""Stillness: half-width of the interval around a sample that must be still, seconds."""

DEFAULT_STEP_S = 0.05
"""Stillness: spacing of the poses whose finite differences give the speeds, seconds."""


@dataclass(frozen=True, slots=True, kw_only=True)
class StillnessCriteria:
    """When the robot counts as still around a sample time.

    Attributes:
        max_speed_m_per_s: Largest flange speed in the base frame, metres per second.
        max_angular_speed_rad_per_s: Largest flange angular speed, radians per second.
        window_s: Half-width of the interval around the sample time, seconds.
        step_s: Spacing of the poses whose differences give the speeds, seconds.
    """

    max_speed_m_per_s: float = DEFAULT_MAX_SPEED_M_PER_S
    max_angular_speed_rad_per_s: float = DEFAULT_MAX_ANGULAR_SPEED_RAD_PER_S
    window_s: float = DEFAULT_WINDOW_S
    step_s: float = DEFAULT_STEP_S

    def __post_init__(self) -> None:
        for name in ("max_speed_m_per_s", "max_angular_speed_rad_per_s", "step_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                msg = f"stillness.{name}: expected a positive number, got {value!r}"
                raise InvalidInputError(msg)
        if not math.isfinite(self.window_s) or self.window_s < 0.0:
            msg = f"stillness.window_s: expected >= 0, got {self.window_s!r}"
            raise InvalidInputError(msg)

    def is_still(self, speeds: tuple[float, float]) -> bool:
        """True when (metres per second, radians per second) are both below the limits."""
        return speeds[0] < self.max_speed_m_per_s and speeds[1] < self.max_angular_speed_rad_per_s

    def as_dict(self) -> dict[str, float]:
        """The criteria as JSON (the field names, which carry the SI units)."""
        return asdict(self)


@dataclass(frozen=True, slots=True, kw_only=True)
class Sample:
    """A candidate sample: its position in the source (image or stamp index) and its time."""

    index: int
    time_s: float


_COUNT_KEYS = {"same_moment": "same_still_moment", "moments": "still_moments"}
"""JSON keys of the `SelectionCounts` fields whose key is not the field name."""


@dataclass(slots=True)
class SelectionCounts:
    """How many samples were seen, skipped (by reason) and kept."""

    samples: int = 0
    moving: int = 0
    no_tf: int = 0
    same_moment: int = 0
    undecodable: int = 0
    moments: int = 0
    kept: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counts as JSON (the field names; the two about still moments say so)."""
        return {_COUNT_KEYS.get(f.name, f.name): getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True, slots=True, kw_only=True)
class Selection:
    """The chosen samples (time order), their flange speeds by index, and the counts."""

    chosen: tuple[Sample, ...]
    speeds: dict[int, tuple[float, float]]
    counts: SelectionCounts


def _speeds(
    tf: TfBuffer, parent: str, child: str, start_s: float, end_s: float, step_s: float
) -> tuple[float, float] | None:
    try:
        tf.lookup(parent, child, start_s)
        return tf.max_speeds(parent, child, start_s, end_s, step_s=step_s)
    except TransformUnavailableError:
        return None


def select_still(
    tf: TfBuffer,
    samples: Sequence[Sample],
    *,
    base_frame: str,
    flange_frame: str,
    criteria: StillnessCriteria,
    one_per_moment: bool = True,
    available: Callable[[float], bool] | None = None,
) -> Selection:
    """Keep the samples taken while the robot was still.

    Args:
        tf: The recorded transforms.
        samples: Candidate samples (any order).
        base_frame: Robot base TF frame.
        flange_frame: Robot tool TF frame.
        criteria: Speed limits and the window.
        one_per_moment: Keep the middle sample of each still moment (else every still one).
        available: Extra check per sample time (e.g. the tracker's TF exists); False counts
            the sample as without TF.

    Returns:
        The selection; `counts.samples`, `moving`, `no_tf`, `same_moment` and `moments` are set.
    """
    counts = SelectionCounts(samples=len(samples))
    still: list[Sample] = []
    speeds: dict[int, tuple[float, float]] = {}
    for sample in sorted(samples, key=lambda s: s.time_s):
        t = sample.time_s
        result = _speeds(
            tf,
            base_frame,
            flange_frame,
            t - criteria.window_s,
            t + criteria.window_s,
            criteria.step_s,
        )
        if result is None or (available is not None and not available(t)):
            counts.no_tf += 1
        elif not criteria.is_still(result):
            counts.moving += 1
        else:
            still.append(sample)
            speeds[sample.index] = result
    groups: list[list[Sample]] = []
    for sample in still:
        if groups:
            between = _speeds(
                tf, base_frame, flange_frame, groups[-1][-1].time_s, sample.time_s, criteria.step_s
            )
            if between is not None and criteria.is_still(between):
                groups[-1].append(sample)
                continue
        groups.append([sample])
    counts.moments = len(groups)
    chosen = [g[len(g) // 2] for g in groups] if one_per_moment else still
    counts.same_moment = len(still) - len(chosen)
    return Selection(chosen=tuple(chosen), speeds=speeds, counts=counts)


__all__ = [
    "DEFAULT_MAX_ANGULAR_SPEED_RAD_PER_S",
    "DEFAULT_MAX_SPEED_M_PER_S",
    "DEFAULT_STEP_S",
    "DEFAULT_WINDOW_S",
    "Sample",
    "Selection",
    "SelectionCounts",
    "StillnessCriteria",
    "select_still",
]
