"""Time offset between a robot stream and camera frames: recovery, honesty of the std, real data."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from handeye.calibration import calibrate_dataset
from handeye.calibration.prepare import with_offset_covariance
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.data.streams import PoseStream, inverted, read_pose_stream
from handeye.geometry import Pose
from handeye.io.importers.streams import import_streams
from handeye.io.results import calibration_document
from handeye.solvers.time_offset import TimeOffset, estimate_time_offset
from helpers import shared_data
from helpers.streams_sim import make_streams

SIM_TOL_S = 1e-3
"""Simulated streams (1 mrad / 1 mm tracker noise, 10 Hz over 20 s): within 1 ms."""

ETH = "eth_asl_streams"
ETH_SIM = ("robot_arm_sim/robot_arm_sim_hand.csv", "robot_arm_sim/robot_arm_sim_camera.csv")
ETH_REAL = (
    "robot_arm_real/robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv",
    "robot_arm_real/robot_arm_complete_bag_color_and_ir_target_ir.csv",
)
ETH_STEP = 4
"""Every 4th camera row (about 7.5 Hz), as `handeye import streams` keeps about 300 frames."""


def _eth(files: tuple[str, str]) -> tuple[PoseStream, np.ndarray, list[Pose]]:
    root = shared_data(ETH)
    robot = read_pose_stream(root / files[0])
    camera = inverted(read_pose_stream(root / files[1]))  # the files hold target_T_camera
    rows = np.arange(0, len(camera), ETH_STEP)
    poses = [Pose.from_quat_xyzw(camera.quat_xyzw[i], camera.translations[i]) for i in rows]
    return robot, camera.times_s[rows], poses


@pytest.mark.parametrize(
    ("setup", "offset_s"), [(Setup.EYE_IN_HAND, 0.063), (Setup.EYE_TO_HAND, -0.041)]
)
def test_time_offset_recovered_on_simulated_streams(
    rng: np.random.Generator, setup: Setup, offset_s: float
) -> None:
    sim = make_streams(rng=rng, offset_s=offset_s, setup=setup)
    found = estimate_time_offset(sim.robot, sim.camera.times_s, sim.camera_T_target, setup=setup)
    assert abs(found.seconds - offset_s) < SIM_TOL_S
    assert abs(found.seconds - offset_s) < 3 * found.std_seconds
    assert abs(found.coarse_seconds - offset_s) < 0.01  # the correlation's peak is close already
    assert found.n_frames >= 0.95 * len(sim.camera_T_target)


def test_time_offset_coarse_search_finds_large_offsets(rng: np.random.Generator) -> None:
    # 0.45 s is several robot-motion time scales: a local search from 0 would lock elsewhere.
    sim = make_streams(rng=rng, offset_s=0.45)
    found = estimate_time_offset(
        sim.robot, sim.camera.times_s, sim.camera_T_target, setup=Setup.EYE_IN_HAND
    )
    assert abs(found.seconds - 0.45) < SIM_TOL_S


MC_TRIALS = 12
"""Trials of the std honesty check: enough for its 99 % band on mean z^2 to reject a std 3x too
small or 3x too large with probability >= 0.99 (asserted in the test from the chi-square law)."""

MC_SEEDS = range(2330, 2330 + MC_TRIALS)
"""Seeds of the Monte Carlo (used by no other test)."""


def _chi2_band(n: int, level: float = 0.99) -> tuple[float, float]:
    """Band holding `level` of mean z^2 over n trials when z ~ N(0, 1) (chi-square n / n)."""
    return (
        float(stats.chi2.ppf((1 - level) / 2, n)) / n,
        float(stats.chi2.ppf((1 + level) / 2, n)) / n,
    )


def test_time_offset_monte_carlo_band_tells_a_std_off_by_3x() -> None:
    low, high = _chi2_band(MC_TRIALS)
    # A std 3x too small multiplies z^2 by 9, one 3x too large divides it by 9.
    assert stats.chi2.cdf(high * MC_TRIALS / 9.0, MC_TRIALS) < 0.01
    assert stats.chi2.sf(low * MC_TRIALS * 9.0, MC_TRIALS) < 0.01


@pytest.mark.slow
def test_time_offset_std_is_honest_monte_carlo() -> None:
    z = []
    for seed in MC_SEEDS:
        rng = np.random.default_rng(seed)
        offset_s = float(rng.uniform(-0.1, 0.1))
        # 5 s of streams (44 frames): shorter than the other tests', so 12 trials stay cheap
        sim = make_streams(rng=rng, offset_s=offset_s, duration_s=5.0)
        found = estimate_time_offset(
            sim.robot, sim.camera.times_s, sim.camera_T_target, setup=Setup.EYE_IN_HAND
        )
        z.append((found.seconds - offset_s) / found.std_seconds)
    low, high = _chi2_band(MC_TRIALS)
    assert low < float(np.mean(np.square(z))) < high, z
    # No bias: the mean z of honest trials is N(0, 1 / n); 3.3 sigma is its 99.9 % bound.
    assert abs(float(np.mean(z))) < 3.3 / math.sqrt(MC_TRIALS), z


def test_time_offset_covariance_adds_the_offsets_share() -> None:
    g = (0.1, 0.0, 0.0, 0.0, 0.2, 0.0)
    offset = TimeOffset(
        seconds=0.01, std_seconds=0.002, coarse_seconds=0.0, n_frames=10, mount_sensitivity=g
    )
    base = np.eye(6) * 1e-8
    total = with_offset_covariance(base, offset)
    assert total is not None
    assert np.allclose(total - base, np.outer(g, g) * 0.002**2)
    assert with_offset_covariance(None, offset) is None


EQUIVARIANCE_TOL_S = 1e-5
"""Shifting the camera stamps by s moves the estimate by s: to 0.01 ms (measured 1e-7 s; the
estimate's own std is 0.3-0.9 ms)."""


@pytest.mark.slow
def test_time_offset_eth_sim_is_shift_equivariant() -> None:
    # No truth ships with the ETH pair (SOURCE.md): the test is what the data determine, that
    # an offset added to the camera stamps comes out added to the estimate. (The estimate
    # itself, -1.1 +- 0.3 ms, is not checked: the pair is not known to be synchronised.)
    robot, times, poses = _eth(ETH_SIM)
    found = {
        shift: estimate_time_offset(robot, times + shift, poses, setup=Setup.EYE_IN_HAND).seconds
        # 103.7 ms: no multiple of either stream's period (20 ms robot, ~33 ms camera), so a
        # pose read at the nearest robot sample instead of interpolated shows
        for shift in (0.0, 0.1037)
    }
    for shift, seconds in found.items():
        assert abs(seconds - found[0.0] - shift) < EQUIVARIANCE_TOL_S, (shift, seconds)


@pytest.mark.slow
def test_time_offset_eth_real_arm_halves_agree_and_the_offset_makes_the_chain_consistent(
    tmp_path: Path,
) -> None:
    # The real arm's offset is unknown; what the data determine: the two halves of the run
    # estimate the same offset within their stds (measured 15.3 +- 1.2 and 17.2 +- 1.4 ms,
    # z = -1.1), and the hand-eye chain fits better at the estimated offset than at none
    # (consistency mean 3.24 against 3.90 mm).
    robot, times, poses = _eth(ETH_REAL)
    half = len(times) // 2
    first = estimate_time_offset(robot, times[:half], poses[:half], setup=Setup.EYE_IN_HAND)
    second = estimate_time_offset(robot, times[half:], poses[half:], setup=Setup.EYE_IN_HAND)
    combined = math.hypot(first.std_seconds, second.std_seconds)
    assert abs(first.seconds - second.seconds) < 3.0 * combined, (first, second)
    root = shared_data(ETH)
    residual_mm = {}
    for estimate in (False, True):
        folder = tmp_path / f"estimate_{estimate}"
        import_streams(
            root / ETH_REAL[0], root / ETH_REAL[1], folder, estimate_time_offset=estimate
        )
        cal = calibrate_dataset(load_dataset(folder))
        assert (cal.time_offset is not None) is estimate
        summary = calibration_document(cal)["residuals"]["summary"]
        residual_mm[estimate] = summary["translation_mean_mm"]
    assert residual_mm[True] < residual_mm[False], residual_mm
