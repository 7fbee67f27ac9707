"""Still-moment selection over a TF buffer."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.ros.stillness import Sample, StillnessCriteria, select_still
from handeye.ros.tf import TfBuffer


def _buffer() -> TfBuffer:
    """Flange still at x = 0 for t in [0, 2], moving to x = 0.1 m over [2, 3], still to t = 5."""
    buf = TfBuffer()
    for t in np.arange(0.0, 5.0001, 0.02):
        x = 0.0 if t <= 2.0 else min(0.1, 0.1 * (t - 2.0))
        buf.add(
            parent="base",
            child="tool",
            time_s=float(t),
            translation=[x, 0, 0],
            quat_xyzw=[0, 0, 0, 1],
            static=False,
        )
    return buf


def test_select_still_counts_moving_missing_and_moments() -> None:
    samples = [
        Sample(index=i, time_s=t)
        for i, t in enumerate([0.1, 0.5, 1.0, 1.5, 1.9, 2.5, 3.5, 4.0, 4.9])
    ]
    selection = select_still(
        _buffer(), samples, base_frame="base", flange_frame="tool", criteria=StillnessCriteria()
    )
    counts = selection.counts
    # 0.1 and 4.9: the window leaves the recording; 1.9, 2.5, 3.0+-: motion within 0.25 s.
    assert (counts.samples, counts.no_tf, counts.moving) == (9, 2, 2)
    assert counts.moments == 2
    assert [s.index for s in selection.chosen] == [
        2,
        7,
    ]  # the middle of (0.5, 1.0, 1.5), (3.5, 4.0)
    assert counts.same_moment == 3
    every = select_still(
        _buffer(),
        samples,
        base_frame="base",
        flange_frame="tool",
        criteria=StillnessCriteria(),
        one_per_moment=False,
        available=lambda t: t != 1.0,
    )
    assert [s.index for s in every.chosen] == [1, 3, 6, 7]
    assert every.counts.no_tf == 3


def test_stillness_criteria_validation() -> None:
    with pytest.raises(
        InvalidInputError, match=r"stillness\.max_speed_m_per_s: expected a positive number"
    ):
        StillnessCriteria(max_speed_m_per_s=0.0)
    with pytest.raises(InvalidInputError, match=r"stillness\.window_s: expected >= 0"):
        StillnessCriteria(window_s=-1.0)
