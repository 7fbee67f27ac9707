"""Tests of the misspecification-robust bundle covariance (`handeye.solvers.bundle._honesty`)."""

from __future__ import annotations

import math

import numpy as np
from test_bundle import _scene, _solve

from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.solvers.bundle import BundleResult
from handeye.solvers.bundle._honesty import (
    JACKKNIFE_MIN_RATIO,
    MIN_JACKKNIFE_FRAMES,
    SPATIAL_BLOCKS,
    block_jackknife_covariance,
    honest_covariance,
    inflation_factors,
    jackknife_covariance,
    spatial_groups,
)


def _linear_blocks(rng: np.random.Generator, n: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Frames of a linear model with unit information each and gradients of std `scale`."""
    si = np.repeat(np.eye(12)[None], n, axis=0)
    bi = scale * rng.standard_normal((n, 12))
    bi -= bi.mean(axis=0)  # the optimum: sum_i b_i = 0
    return si, bi


def test_jackknife_covariance_matches_the_sandwich_of_a_linear_model(
    rng: np.random.Generator,
) -> None:
    si, bi = _linear_blocks(rng, 40, 1.0)
    jk = jackknife_covariance(si, bi)
    n = len(bi)
    # Delete-one steps are b_i / (n - 1); their scatter is the sandwich up to (n/(n-1)).
    expected = bi.T @ bi / (n * (n - 1))
    np.testing.assert_allclose(jk, expected, rtol=1e-9, atol=1e-15)


def test_block_jackknife_is_the_exact_delete_a_block_refit_of_a_linear_model(
    rng: np.random.Generator,
) -> None:
    """Least squares y = A theta: deleting block G moves the fit exactly by (S - S_G)^-1 b_G
    (b_i = -A_i^T r_i); the block jackknife is the scatter of those refits."""
    n, rows, dim = 30, 8, 12
    a = rng.standard_normal((n, rows, dim))
    y = rng.standard_normal((n, rows))
    theta, *_ = np.linalg.lstsq(a.reshape(-1, dim), y.reshape(-1), rcond=None)
    residual = y - a @ theta
    si = np.einsum("nri,nrj->nij", a, a)
    bi = -np.einsum("nri,nr->ni", a, residual)
    groups = rng.integers(0, 5, n)
    refits = []
    for g in np.unique(groups):
        keep = groups != g
        fit, *_ = np.linalg.lstsq(a[keep].reshape(-1, dim), y[keep].reshape(-1), rcond=None)
        refits.append(fit - theta)
    steps = np.array(refits)
    m = len(steps)
    expected = (m - 1) / m * (steps - steps.mean(0)).T @ (steps - steps.mean(0))
    np.testing.assert_allclose(block_jackknife_covariance(si, bi, groups), expected, atol=1e-12)


def test_spatial_blocks_see_an_error_shared_by_neighbouring_frames(
    rng: np.random.Generator,
) -> None:
    """Frames in five regions, each region's gradients sharing one draw: one frame at a time
    the scatter looks like the model's, a region at a time it does not."""
    centres = rng.uniform(-1.0, 1.0, (SPATIAL_BLOCKS, 3)) * 5.0
    region = np.repeat(np.arange(SPATIAL_BLOCKS), 8)
    positions = centres[region] + 0.1 * rng.standard_normal((len(region), 3))
    groups = spatial_groups(positions)
    assert len(set(groups.tolist())) == SPATIAL_BLOCKS
    assert all(len(set(groups[region == r].tolist())) == 1 for r in range(SPATIAL_BLOCKS))
    si = np.repeat(np.eye(12)[None], len(region), axis=0)
    shared = 3.0 * rng.standard_normal((SPATIAL_BLOCKS, 12))
    bi = rng.standard_normal((len(region), 12)) + shared[region]
    bi -= bi.mean(axis=0)
    model = np.eye(6) / len(region)
    _, frames_only = honest_covariance(model, (si, bi))
    _, with_blocks = honest_covariance(model, (si, bi), positions)
    assert with_blocks[0] > 2.0 * frames_only[0]
    assert with_blocks[1] > 2.0 * frames_only[1]


def test_honest_covariance_keeps_a_model_that_explains_the_scatter(
    rng: np.random.Generator,
) -> None:
    si, bi = _linear_blocks(rng, 400, 1.0)
    model = np.eye(6) / 400.0
    cov, factors = honest_covariance(model, (si, bi))
    assert factors == (1.0, 1.0)
    np.testing.assert_array_equal(cov, model)


def test_honest_covariance_scales_blocks_by_the_jackknife_ratio(rng: np.random.Generator) -> None:
    si, bi = _linear_blocks(rng, 400, 3.0)
    model = np.eye(6) / 400.0
    cov, (f_rot, f_trans) = honest_covariance(model, (si, bi))
    assert 6.0 < f_rot < 12.0
    assert 6.0 < f_trans < 12.0
    jk = jackknife_covariance(si, bi)[:6, :6]
    assert inflation_factors(model, jk) == (f_rot, f_trans)
    np.testing.assert_allclose(np.trace(cov[:3, :3]), np.trace(jk[:3, :3]), rtol=1e-12)


def test_honest_covariance_needs_enough_frames(rng: np.random.Generator) -> None:
    si, bi = _linear_blocks(rng, MIN_JACKKNIFE_FRAMES - 1, 10.0)
    model = np.eye(6)
    cov, factors = honest_covariance(model, (si, bi))
    assert factors == (1.0, 1.0)
    assert cov is model
    assert honest_covariance(model, None)[1] == (1.0, 1.0)


def test_inflation_factors_ignore_ratios_below_the_threshold() -> None:
    model = np.eye(6)
    jk = np.diag([JACKKNIFE_MIN_RATIO * 0.99] * 3 + [JACKKNIFE_MIN_RATIO * 2.0] * 3)
    f_rot, f_trans = inflation_factors(model, jk)
    assert f_rot == 1.0
    assert np.isclose(f_trans, 2.0 * JACKKNIFE_MIN_RATIO)


def test_bundle_iid_noise_inflates_covariance_at_most_mildly() -> None:
    scene = _scene(
        Setup.EYE_IN_HAND,
        43,
        n_frames=20,
        pixel_noise_px=0.5,
        robot_trans_noise_m=2e-4,
        robot_rot_noise_rad=float(np.deg2rad(0.02)),
    )
    result = _solve(scene)
    # The jackknife ratio scatters about 1 (~30 % with 20 frames): no large inflation.
    assert max(result.covariance_inflation) < 2.0


def _scaled_workspace_fit(**options: object) -> tuple[BundleResult, float, float, float]:
    """The bundle on a cell whose reported flange positions are 1.5 % too far from the centre
    of the poses (link lengths): the result, the mount translation error (m) and the RSS
    1-sigma of the translation with and without the jackknife's inflation (m)."""
    scene = _scene(Setup.EYE_IN_HAND, 32, n_frames=25, pixel_noise_px=0.2)
    centre = np.mean([p.translation for p in scene.base_T_flange_true], axis=0)
    flange = [
        Pose(p.rotation, p.translation + 0.015 * (p.translation - centre))
        for p in scene.base_T_flange_true
    ]
    result = _solve(scene, base_T_flange=flange, **options)
    err_m = result.mount.translation_distance_to(scene.mount)
    inflated = float(np.sqrt(np.trace(result.covariance[3:, 3:])))
    model = inflated / math.sqrt(result.covariance_inflation[1])
    return result, err_m, inflated, model


def test_bundle_inflates_covariance_under_systematic_robot_error() -> None:
    # With the target's size taken as exact, only the frames' disagreement can show the error.
    result, err_m, inflated, model = _scaled_workspace_fit(target_scale_std=0.0)
    # Whichever robot model the cross-validation picks, the error bar must grow ...
    assert max(result.covariance_inflation) > JACKKNIFE_MIN_RATIO
    assert result.rejected_frames == ()
    # ... because the model's own would be far too small: the error is many of its sigma
    # (measured: 8.7 mm against 0.09 mm) and the jackknife's bar is larger (0.53 mm).
    assert err_m > 2.0 * model, (err_m, model)
    assert inflated > 2.0 * model, (inflated, model)


def test_bundle_error_bar_covers_a_workspace_scale_the_target_size_conflicts_with() -> None:
    # With a printed target's tolerance (0.2 %), the 1.5 % workspace scale is a scale the
    # target and the robot disagree on, by more than the target can be off: the bar holds
    # the whole difference (measured: error 2.4 mm, 1-sigma 6.5 mm RSS; 8.7 mm against
    # 0.53 mm with the target taken as exact, above).
    result, err_m, inflated, _ = _scaled_workspace_fit()
    scale = result.target_scale
    assert scale is not None
    assert scale.conflicts_prior
    assert abs(scale.measured - 1.015) < 3.0 * scale.measured_std + 0.001
    assert err_m <= 2.0 * inflated, (err_m, inflated)
    assert any("robot's lengths may be" in w for w in result.warnings)
