"""Perturbation pose sets: counts, magnitudes, pivots, easy_handeye's 17 movements."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.planning import easy_handeye_poses, perturbation_poses

HOME = Pose.from_rotvec([np.pi, 0.0, 0.3], [0.35, 0.1, 0.5])


def _angle(a: Pose, b: Pose) -> float:
    return a.rotation_angle_to(b)


def test_perturbation_default_set_counts_and_magnitudes() -> None:
    poses = perturbation_poses(HOME)
    assert len(poses) == 1 + 6 * 3 + 6 * 2
    assert poses[0] is HOME
    rotations, translations = poses[1:19], poses[19:]
    expected = np.deg2rad([5.0, 5.0, 10.0, 10.0, 15.0, 15.0] * 3)
    assert np.allclose([_angle(HOME, p) for p in rotations], expected, atol=1e-12)
    assert all(p.translation_distance_to(HOME) < 1e-12 for p in rotations)
    assert np.allclose(
        [p.translation_distance_to(HOME) for p in translations], [0.025, 0.025, 0.05, 0.05] * 3
    )
    assert all(_angle(HOME, p) < 1e-12 for p in translations)
    # One axis at a time: rotation i turns about flange axis x, then y, then z.
    for k, axis in enumerate(np.eye(3)):
        relative = HOME.inverse() @ rotations[6 * k]
        assert np.allclose(relative.rotvec / np.linalg.norm(relative.rotvec), axis)
        offset = translations[4 * k].translation - HOME.translation
        assert np.allclose(offset / np.linalg.norm(offset), axis)


def test_perturbation_pivot_keeps_the_pivot_fixed() -> None:
    pivot = np.array([0.0, 0.0, 0.4])  # e.g. the target on the optical axis
    for pose in perturbation_poses(HOME, translation_steps=0, pivot_m=pivot, include_home=False):
        assert np.allclose(pose.apply(pivot), HOME.apply(pivot), atol=1e-12)
    assert (
        len(perturbation_poses(HOME, rotation_steps=1, translation_steps=0, include_home=False))
        == 6
    )


def test_perturbation_validates_its_arguments() -> None:
    with pytest.raises(InvalidInputError, match="rotation_rad >= 0"):
        perturbation_poses(HOME, rotation_rad=-0.1)
    with pytest.raises(InvalidInputError, match="translation_steps to be an integer >= 0"):
        perturbation_poses(HOME, translation_steps=-1)


def test_perturbation_easy_handeye_preset_has_17_poses() -> None:
    poses = easy_handeye_poses(HOME)
    assert len(poses) == 17
    angles = [_angle(HOME, p) for p in poses[:12]]
    assert np.allclose(angles, np.deg2rad([25.0] * 6 + [12.5] * 6), atol=1e-12)
    # Interleaved +x, -x, +y, -y, +z, -z about the flange axes.
    first, second = HOME.inverse() @ poses[0], HOME.inverse() @ poses[1]
    assert np.allclose(first.rotvec, [np.deg2rad(25.0), 0.0, 0.0])
    assert np.allclose(second.rotvec, [-np.deg2rad(25.0), 0.0, 0.0])
    offsets = [p.translation - HOME.translation for p in poses[12:]]
    expected = [[0.05, 0, 0], [-0.05, 0, 0], [0, 0.1, 0], [0, -0.1, 0], [0, 0, 0.1 / 3]]
    assert np.allclose(offsets, expected)
