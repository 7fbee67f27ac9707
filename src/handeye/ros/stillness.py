"""Still moments of a recorded robot: which sample times to trust.

A sample is still when the flange's linear and angular speed in the base frame stay below
`StillnessCriteria` over +- `window_s` around its time (speeds are finite differences of TF
poses `step_s` apart, see `TfBuffer.max_speeds`). Consecutive still samples with the robot
still between them form one still moment; `select_still` keeps the middle sample of each
moment (or every still sample) and counts what it skipped.

With the time offset estimated (`select_moving`), moving samples are kept too, except those
whose image would be blurred: `BlurLimit` estimates the image speed of the target's corners as
`f (w + v / d)` (focal length f px, the flange's angular speed w rad/s and linear speed v m/s,
d the camera-to-target distance) and drops a sample when that speed times the exposure exceeds
`max_blur_px`. For example 8 ms of exposure, f = 600 px and a 1 px limit allow 0.21 rad/s
(12 deg/s) of rotation, or 0.10 m/s of translation at 0.5 m. The speeds are the flange's (the
camera's differ by the unknown lever arm), so this is an estimate, not a bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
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


DEFAULT_TARGET_DISTANCE_M = 0.5
"""Blur estimate: camera-to-target distance used for the linear speed's share, metres."""

DEFAULT_MAX_BLUR_PX = 1.0
"""Blur estimate: largest image motion of the corners during the exposure, pixels."""


@dataclass(frozen=True, slots=True, kw_only=True)
class BlurLimit:
    """When a frame taken while moving is too blurred to use.

    Attributes:
        exposure_s: The camera's exposure time, seconds.
        focal_px: Focal length, pixels.
        max_blur_px: Largest corner motion during the exposure, pixels.
        target_distance_m: Camera-to-target distance, metres.
    """

    exposure_s: float
    focal_px: float
    max_blur_px: float = DEFAULT_MAX_BLUR_PX
    target_distance_m: float = DEFAULT_TARGET_DISTANCE_M

    def __post_init__(self) -> None:
        for name in ("exposure_s", "focal_px", "max_blur_px", "target_distance_m"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                msg = f"blur.{name}: expected a positive number, got {value!r}"
                raise InvalidInputError(msg)

    def corner_speed_px_per_s(self, speeds: tuple[float, float]) -> float:
        """Image speed of the corners for (m/s, rad/s) flange speeds, pixels per second."""
        return self.focal_px * (speeds[1] + speeds[0] / self.target_distance_m)

    def is_blurred(self, speeds: tuple[float, float]) -> bool:
        """True when the corners move more than `max_blur_px` during the exposure."""
        return self.corner_speed_px_per_s(speeds) * self.exposure_s > self.max_blur_px

    def as_dict(self) -> dict[str, float]:
        """The limit as JSON (the field names, which carry the SI units)."""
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
    blurred: int = 0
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


def _with_speeds(
    tf: TfBuffer,
    samples: Sequence[Sample],
    *,
    base_frame: str,
    flange_frame: str,
    half_window_s: float,
    step_s: float,
    available: Callable[[float], bool] | None,
    counts: SelectionCounts,
) -> Iterator[tuple[Sample, tuple[float, float]]]:
    """Each sample (time order) with the flange's largest speeds over +- `half_window_s`.

    Samples without TF over that window, or that fail `available`, are counted in
    `counts.no_tf` and left out.
    """
    for sample in sorted(samples, key=lambda s: s.time_s):
        t = sample.time_s
        result = _speeds(tf, base_frame, flange_frame, t - half_window_s, t + half_window_s, step_s)
        if result is None or (available is not None and not available(t)):
            counts.no_tf += 1
        else:
            yield sample, result


def _split(
    with_speeds: Iterator[tuple[Sample, tuple[float, float]]],
    keep: Callable[[tuple[float, float]], bool],
) -> tuple[list[Sample], dict[int, tuple[float, float]], int]:
    """Split samples with their speeds by `keep`.

    Returns:
        The kept samples (in order), their speeds by index, and how many were refused.
    """
    kept: list[Sample] = []
    speeds: dict[int, tuple[float, float]] = {}
    n_refused = 0
    for sample, result in with_speeds:
        if keep(result):
            kept.append(sample)
            speeds[sample.index] = result
        else:
            n_refused += 1
    return kept, speeds, n_refused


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
    with_speeds = _with_speeds(
        tf,
        samples,
        base_frame=base_frame,
        flange_frame=flange_frame,
        half_window_s=criteria.window_s,
        step_s=criteria.step_s,
        available=available,
        counts=counts,
    )
    still, speeds, counts.moving = _split(with_speeds, criteria.is_still)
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


def select_moving(
    tf: TfBuffer,
    samples: Sequence[Sample],
    *,
    base_frame: str,
    flange_frame: str,
    step_s: float = DEFAULT_STEP_S,
    blur: BlurLimit | None = None,
    available: Callable[[float], bool] | None = None,
) -> Selection:
    """Keep every sample with TF around its time, still or moving, unless blurred.

    Args:
        tf: The recorded transforms.
        samples: Candidate samples (any order).
        base_frame: Robot base TF frame.
        flange_frame: Robot tool TF frame.
        step_s: The speeds are the largest over +- `step_s` around each sample.
        blur: When a moving sample is too blurred (None: no sample is).
        available: Extra check per sample time; False counts the sample as without TF.

    Returns:
        The selection (time order); `counts.samples`, `no_tf` and `blurred` are set.
    """
    counts = SelectionCounts(samples=len(samples))
    with_speeds = _with_speeds(
        tf,
        samples,
        base_frame=base_frame,
        flange_frame=flange_frame,
        half_window_s=step_s,
        step_s=step_s,
        available=available,
        counts=counts,
    )
    chosen, speeds, counts.blurred = _split(
        with_speeds, lambda result: blur is None or not blur.is_blurred(result)
    )
    return Selection(chosen=tuple(chosen), speeds=speeds, counts=counts)


__all__ = [
    "DEFAULT_MAX_ANGULAR_SPEED_RAD_PER_S",
    "DEFAULT_MAX_BLUR_PX",
    "DEFAULT_MAX_SPEED_M_PER_S",
    "DEFAULT_STEP_S",
    "DEFAULT_TARGET_DISTANCE_M",
    "DEFAULT_WINDOW_S",
    "BlurLimit",
    "Sample",
    "Selection",
    "SelectionCounts",
    "StillnessCriteria",
    "select_moving",
    "select_still",
]
