"""The look-at sampler: the reference module's draw order, rules, messages and numbers."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.planning import (
    PoseSamplingConfig,
    WorkspaceBounds,
    look_at_rotation,
    sample_look_at_pose,
    sample_pose_set,
)
from handeye.quality.diversity import compute_pose_diversity

README_BOUNDS = WorkspaceBounds.from_limits((0.2, 0.6), (-0.3, 0.3), (0.2, 0.5))
README_LOOK_AT = np.array([0.4, 0.0, 0.0])
DIVERSITY_BOUNDS = WorkspaceBounds.from_limits((0.1, 0.4), (-0.15, 0.15), (0.2, 0.5))
DIVERSITY_LOOK_AT = np.array([0.25, 0.0, 0.0])


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_sampler_reproduces_the_reference_first_position() -> None:
    poses = sample_pose_set(12, README_BOUNDS, README_LOOK_AT, rng=np.random.default_rng(42))
    assert len(poses) == 12
    assert np.allclose(poses[0].translation, [0.50958, -0.03667, 0.45758], atol=1e-5)
    # Draw order x, y, z, then roll: the first three uniforms are the position.
    u = np.random.default_rng(42).uniform(size=3)
    expected = README_BOUNDS.lower_m + u * (README_BOUNDS.upper_m - README_BOUNDS.lower_m)
    assert np.allclose(poses[0].translation, expected, atol=1e-15)


@pytest.mark.parametrize(
    ("roll_range_rad", "c_t", "density_ratio"),
    [((-np.pi, np.pi), 8.1429, 1.7024), ((0.0, 0.0), 47.66, None)],
    ids=["full-roll", "no-roll"],
)
def test_sampler_reference_diversity_numbers(
    roll_range_rad: tuple[float, float], c_t: float, density_ratio: float | None
) -> None:
    poses = sample_pose_set(
        15,
        DIVERSITY_BOUNDS,
        DIVERSITY_LOOK_AT,
        rng=np.random.default_rng(7),
        roll_range_rad=roll_range_rad,
    )
    report = compute_pose_diversity(list(poses))
    assert report.translation_condition_number == pytest.approx(c_t, abs=0.01)
    if density_ratio is not None:
        assert report.axis_density_ratio == pytest.approx(density_ratio, abs=1e-4)


def test_sampler_poses_look_at_the_point_from_inside_the_bounds() -> None:
    poses = sample_pose_set(50, README_BOUNDS, README_LOOK_AT, rng=np.random.default_rng(1))
    for pose in poses:
        assert README_BOUNDS.contains(pose.translation)
        direction = README_LOOK_AT - pose.translation
        assert np.allclose(pose.rotation[:, 2], direction / np.linalg.norm(direction), atol=1e-12)
        assert np.allclose(pose.rotation.T @ pose.rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(pose.rotation) == pytest.approx(1.0)


def test_sampler_roll_turns_only_the_x_and_y_axes() -> None:
    p, target = np.array([0.3, 0.2, 0.4]), np.array([0.4, 0.0, 0.0])
    r0 = look_at_rotation(p, target, 0.0)
    r1 = look_at_rotation(p, target, 0.7)
    assert np.allclose(r0[:, 2], r1[:, 2])
    assert np.allclose(r0.T @ r1, _rz(0.7), atol=1e-12)
    # Per-pose roll 0: x = normalize(world_up x z).
    x_ref = np.cross([0.0, 0.0, 1.0], r0[:, 2])
    assert np.allclose(r0[:, 0], x_ref / np.linalg.norm(x_ref))


def test_sampler_vertical_look_direction_falls_back_to_world_x() -> None:
    r = look_at_rotation([0.4, 0.0, 0.5], [0.4, 0.0, 0.0], 0.0)
    assert np.allclose(r[:, 2], [0.0, 0.0, -1.0])
    expected_x = np.cross([1.0, 0.0, 0.0], [0.0, 0.0, -1.0])
    assert np.allclose(r[:, 0], expected_x)


def test_sampler_anchored_roll_does_not_flip_across_the_target() -> None:
    target = np.array([0.4, 0.0, 0.0])
    left, right = np.array([0.2, 0.0, 0.3]), np.array([0.6, 0.0, 0.3])
    per_pose = [look_at_rotation(p, target, 0.0)[:, 0] for p in (left, right)]
    anchored = [
        look_at_rotation(p, target, 0.0, roll_reference=[0.0, 1.0, 0.0])[:, 0]
        for p in (left, right)
    ]
    assert float(per_pose[0] @ per_pose[1]) < -0.9  # the per-pose reference flips
    assert float(anchored[0] @ anchored[1]) > 0.9  # the anchored one does not
    assert np.allclose(anchored[0], [0.0, 1.0, 0.0])


def test_sampler_anchored_roll_range_bounds_the_wrist_twist() -> None:
    ref = np.array([1.0, 0.0, 0.0])
    limit = np.deg2rad(30.0)
    poses = sample_pose_set(
        40,
        README_BOUNDS,
        README_LOOK_AT,
        rng=np.random.default_rng(3),
        roll_range_rad=(-limit, limit),
        roll_reference=ref,
    )
    for pose in poses:
        z = pose.rotation[:, 2]
        x_ref = ref - (ref @ z) * z
        x_ref /= np.linalg.norm(x_ref)
        angle = np.arccos(np.clip(pose.rotation[:, 0] @ x_ref, -1.0, 1.0))
        assert angle <= limit + 1e-9


def test_sampler_rejects_degenerate_references_and_positions() -> None:
    with pytest.raises(InvalidInputError, match="coincides with look-at target"):
        look_at_rotation([0.4, 0.0, 0.0], [0.4, 0.0, 0.0], 0.0)
    with pytest.raises(InvalidInputError, match="roll_reference must be a non-zero vector"):
        look_at_rotation([0.4, 0.0, 0.3], [0.4, 0.0, 0.0], 0.0, roll_reference=[0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="too parallel to the optical axis"):
        look_at_rotation([0.4, 0.0, 0.3], [0.4, 0.0, 0.0], 0.0, roll_reference=[0.0, 0.0, 1.0])
    # Every look direction is nearly vertical: a vertical reference exhausts the retries.
    column = WorkspaceBounds.from_limits((0.399, 0.401), (-0.001, 0.001), (0.3, 0.5))
    with pytest.raises(InvalidInputError, match="after 32 attempts"):
        sample_look_at_pose(
            column, README_LOOK_AT, rng=np.random.default_rng(0), roll_reference=[0.0, 0.0, 1.0]
        )
    with pytest.raises(InvalidInputError, match="n_poses must be >= 1"):
        sample_pose_set(0, README_BOUNDS, README_LOOK_AT, rng=np.random.default_rng(0))
    with pytest.raises(InvalidInputError, match=r"roll_range_rad min > max"):
        sample_look_at_pose(
            README_BOUNDS, README_LOOK_AT, rng=np.random.default_rng(0), roll_range_rad=(1.0, 0.0)
        )


def test_sampler_rejects_parallel_positions_then_succeeds() -> None:
    # Half the box looks nearly along the reference; those draws are rejected and redrawn.
    bounds = WorkspaceBounds.from_limits((0.0, 0.8), (-0.01, 0.01), (-0.01, 0.01))
    pose = sample_look_at_pose(
        bounds, [0.4, 0.0, 0.3], rng=np.random.default_rng(0), roll_reference=[0.0, 0.0, 1.0]
    )
    assert abs(float(pose.rotation[:, 2] @ [0.0, 0.0, 1.0])) <= 0.99


def test_sampler_is_deterministic_for_a_seed() -> None:
    a = sample_pose_set(5, README_BOUNDS, README_LOOK_AT, rng=np.random.default_rng(9))
    b = sample_pose_set(5, README_BOUNDS, README_LOOK_AT, rng=np.random.default_rng(9))
    assert all(p.is_close(q, rot_tol_rad=0.0, trans_tol_m=0.0) for p, q in zip(a, b, strict=True))


def test_sampler_config_validates_in_si() -> None:
    with pytest.raises(InvalidInputError, match=r"workspace_bounds\['y'\]: expected min < max"):
        WorkspaceBounds.from_limits((0.0, 1.0), (0.5, 0.5), (0.0, 1.0))
    config = PoseSamplingConfig(bounds=README_BOUNDS, look_at_point_m=README_LOOK_AT, seed=42)
    assert config.n_poses == 20
    assert config.max_attempts == 60
    assert config.roll_range_rad == (-np.pi, np.pi)
    assert config.rng().uniform() == np.random.default_rng(42).uniform()
    with pytest.raises(InvalidInputError, match="n_poses: expected >= 1"):
        PoseSamplingConfig(bounds=README_BOUNDS, look_at_point_m=README_LOOK_AT, n_poses=0)
    with pytest.raises(InvalidInputError, match="roll_reference: expected a non-zero vector"):
        PoseSamplingConfig(
            bounds=README_BOUNDS, look_at_point_m=README_LOOK_AT, roll_reference=np.zeros(3)
        )
    with pytest.raises(InvalidInputError, match="roll_range_rad: expected finite min <= max"):
        PoseSamplingConfig(
            bounds=README_BOUNDS, look_at_point_m=README_LOOK_AT, roll_range_rad=(1.0, -1.0)
        )
