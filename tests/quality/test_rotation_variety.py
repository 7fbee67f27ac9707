"""Rotation variety of the robot motions and target consistency."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.quality import analyze_rotation_variety, target_consistency, target_residuals
from handeye.sim.synthetic import SceneConfig, make_scene


def _about(axis: int, angle_rad: float) -> Pose:
    return Pose.from_rotvec(np.eye(3)[axis] * angle_rad, [0.1 * axis, 0.0, 0.3])


@pytest.mark.parametrize("setup", list(Setup))
def test_analyze_rotation_variety_single_axis_has_zero_span(setup: Setup) -> None:
    variety = analyze_rotation_variety([_about(2, a) for a in np.linspace(0, 1.2, 6)], setup=setup)
    assert variety.n_pairs == 15
    assert variety.axis_span_ratio < 1e-9
    assert variety.max_angle_rad == pytest.approx(1.2)


def test_analyze_rotation_variety_three_axes_span_space() -> None:
    poses = [_about(k, a) for k in range(3) for a in (0.3, 0.7)]
    variety = analyze_rotation_variety(poses, setup=Setup.EYE_IN_HAND)
    assert variety.axis_span_ratio > 0.3
    assert list(variety.singular_values) == sorted(variety.singular_values, reverse=True)


def test_analyze_rotation_variety_synthetic_scene_is_well_spread() -> None:
    scene = make_scene(SceneConfig(), rng=np.random.default_rng(0))
    variety = analyze_rotation_variety(scene.base_T_flange, setup=Setup.EYE_IN_HAND)
    assert 0.2 < variety.axis_span_ratio <= 1.0


def test_analyze_rotation_variety_needs_two_poses() -> None:
    with pytest.raises(InvalidInputError, match="expected >= 2 poses for rotation variety, got 1"):
        analyze_rotation_variety([Pose.identity()], setup=Setup.EYE_IN_HAND)


def test_target_consistency_reports_worst_frames() -> None:
    scene = make_scene(SceneConfig(pixel_noise_px=0.0), rng=np.random.default_rng(8))
    cams = list(scene.camera_T_target_true)
    cams[4] = cams[4] @ Pose(np.eye(3), [0.0, 0.02, 0.0])
    cams[9] = cams[9] @ Pose.from_rotvec([0.05, 0.0, 0.0], np.zeros(3))
    stats = target_consistency(
        target_residuals(scene.base_T_flange, cams, setup=Setup.EYE_IN_HAND, mount=scene.mount)
    )
    assert stats.n_frames == 15
    assert stats.worst_translation_frame == 4
    assert stats.worst_rotation_frame == 9
    assert stats.max_rotation_rad == pytest.approx(0.05 * 14 / 15, rel=1e-3)
    assert stats.max_translation_m > 0.015
