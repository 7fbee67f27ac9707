"""The bundle's tail probabilities and constants, checked against scipy (the solver avoids it)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special, stats

from handeye.solvers.bundle._noise import CHI2_3_MEDIAN, huber_consistency
from handeye.solvers.bundle._robust import chi2_logsf_even


@pytest.mark.parametrize("dof", [2, 6, 40, 102, 1000])
def test_chi2_tail_matches_scipy_where_scipy_is_finite(dof: int) -> None:
    x = np.array([0.0, 1e-3, 0.5, 1.0, dof / 2, dof, 3 * dof, 200.0, 1000.0])
    expected = stats.chi2.logsf(x, dof)
    ours = chi2_logsf_even(x, dof)
    np.testing.assert_allclose(ours, expected, rtol=1e-10, atol=1e-12)


def test_chi2_tail_stays_finite_and_ordered_far_out() -> None:
    # scipy underflows to -inf here, so two gross outliers would tie; the closed form orders them.
    x = np.array([1e4, 1e5])
    assert np.all(np.isneginf(stats.chi2.logsf(x, 6)))
    ours = chi2_logsf_even(x, 6)
    assert np.all(np.isfinite(ours))
    assert ours[1] < ours[0] < -4900.0


def test_chi2_tail_of_an_infinite_statistic_is_minus_infinity() -> None:
    out = chi2_logsf_even(np.array([np.inf, 4.0]), 6)
    assert np.isneginf(out[0])
    assert out[1] == pytest.approx(stats.chi2.logsf(4.0, 6), rel=1e-10)


def test_chi2_tail_takes_a_dof_per_element_and_refuses_odd_dof() -> None:
    x = np.array([3.0, 3.0, 50.0])
    dof = np.array([2, 8, 94])
    np.testing.assert_allclose(
        chi2_logsf_even(x, dof), stats.chi2.logsf(x, dof), rtol=1e-10, atol=1e-12
    )
    with pytest.raises(ValueError, match="even dof"):
        chi2_logsf_even(x, np.array([2, 3, 4]))


def test_bundle_constants_match_scipy() -> None:
    assert pytest.approx(float(special.chdtri(3, 0.5)), rel=1e-15) == CHI2_3_MEDIAN
    # huber_consistency uses the normal tail through math.erfc: at k = 1.345 it is the textbook
    # efficiency constant; a large k approaches the plain Gaussian value 1.
    k = 1.345
    tail = math.exp(-0.5 * k * k)
    inner = 2.0 - (k * k + 2.0) * tail
    outer = k * (k * tail + math.sqrt(2.0 * math.pi) * float(stats.norm.sf(k)))
    assert huber_consistency(k) == pytest.approx(0.5 * (inner + outer), rel=1e-14)
    assert huber_consistency(50.0) == pytest.approx(1.0, abs=1e-12)
