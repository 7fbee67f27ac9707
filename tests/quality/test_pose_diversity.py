"""Pose-set diversity: reference numbers of the Viam OpenCV module, golden cases, edge cases."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.io.quality_json import diversity_to_dict
from handeye.quality import compute_pose_diversity
from handeye.quality.diversity import FEEDBACK_OK, axis_angle, axis_distance

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "diversity.json"


def _about(
    axis: int, angle_deg: float, translation: tuple[float, float, float] = (0, 0, 0)
) -> Pose:
    return Pose.from_rotvec(np.eye(3)[axis] * np.deg2rad(angle_deg), translation)


def test_compute_pose_diversity_single_axis_reference_numbers() -> None:
    # Contract §2.8: rotations about z of 0, 20, ..., 100° -> c_t inf, direction +z, 46.67°.
    report = compute_pose_diversity([_about(2, a) for a in range(0, 101, 20)])
    assert report.n_poses == 6
    assert report.n_pairs == 15
    assert report.translation_condition_number == math.inf
    np.testing.assert_allclose(report.clustered_axis_direction, [0.0, 0.0, 1.0], atol=1e-12)
    assert np.degrees(report.mean_rotation_angle_rad) == pytest.approx(46.6667, abs=1e-4)
    assert report.warnings == ("translation condition number is inf (poorly conditioned, > 100)",)
    assert report.feedback == (
        "Rotation axes are clustered along [+0.00, +0.00, +1.00] in the input frame. "
        "Add motions whose rotation axis is perpendicular to this."
    )


def test_compute_pose_diversity_three_axes_reference_numbers() -> None:
    # Contract §2.8: 9 poses about x, y, z at 0/40/80° -> c_t 1.3089, 61.66°, ratio 1.263.
    report = compute_pose_diversity([_about(k, a) for k in range(3) for a in (0, 40, 80)])
    assert report.translation_condition_number == pytest.approx(1.3089, abs=1e-4)
    assert np.degrees(report.mean_rotation_angle_rad) == pytest.approx(61.66, abs=5e-3)
    assert report.axis_density_ratio == pytest.approx(1.263, abs=5e-4)
    assert report.warnings == ()
    assert report.feedback == FEEDBACK_OK


def test_compute_pose_diversity_fewer_than_three_poses_returns_early() -> None:
    report = compute_pose_diversity([_about(0, 10), _about(1, 20)])
    assert report.n_pairs == 0
    assert report.mean_rotation_angle_rad is None
    assert report.translation_condition_number is None
    assert report.warnings == ("need at least 3 poses for diagnostics, got 2",)
    assert report.feedback == "Provide at least 3 poses to run diagnostics."
    assert set(diversity_to_dict(report)) == {"n_poses", "n_pairs", "warnings", "feedback"}


def test_compute_pose_diversity_identical_rotations_skip_axis_analysis() -> None:
    poses = [_about(2, 30, (0.1 * k, 0.0, 0.0)) for k in range(4)]
    report = compute_pose_diversity(poses)
    assert report.n_pairs == 6
    assert report.max_rotation_angle_rad == pytest.approx(0.0, abs=1e-7)
    assert report.max_pair_translation_m == pytest.approx(0.3)
    assert report.translation_condition_number is None
    assert report.clustered_axis_direction is None
    assert report.warnings == ("not enough non-trivial rotations to evaluate axis spread",)
    assert "Tsai's Golden Rule 2" in report.feedback
    assert "translation_condition_number" not in diversity_to_dict(report)


def test_compute_pose_diversity_small_rotations_warn_golden_rule_2() -> None:
    poses = [_about(0, 5), _about(1, 6), _about(2, 7), Pose.identity()]
    report = compute_pose_diversity(poses)
    assert report.warnings[0].startswith("mean inter-pose rotation is ")
    assert report.warnings[0].endswith("— Tsai's Golden Rule 2 wants ≥ 30°")
    assert report.feedback.startswith(
        "Increase the angular variation between poses (Tsai's Golden Rule 2)."
    )


def test_axis_angle_rules() -> None:
    axis, angle = axis_angle(np.eye(3))
    assert angle == 0.0
    np.testing.assert_array_equal(axis, [0.0, 0.0, 1.0])
    half_turn = Pose.from_rotvec([0.0, np.pi, 0.0], np.zeros(3)).rotation
    axis, angle = axis_angle(half_turn)
    assert angle == pytest.approx(np.pi)
    assert abs(axis[1]) == pytest.approx(1.0)
    axis, angle = axis_angle(Pose.from_rotvec([0.3, 0.0, 0.4], np.zeros(3)).rotation)
    assert angle == pytest.approx(0.5)
    np.testing.assert_allclose(axis, [0.6, 0.0, 0.8], atol=1e-12)
    assert axis_distance(np.array([1.0, 0, 0]), np.array([-1.0, 0, 0])) == pytest.approx(0.0)
    assert axis_distance(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])) == pytest.approx(np.pi / 2)


def test_compute_pose_diversity_validates_inputs() -> None:
    with pytest.raises(InvalidInputError, match=r"poses\[1\]: expected a Pose, got ndarray"):
        compute_pose_diversity([Pose.identity(), np.eye(4), Pose.identity()])  # type: ignore[list-item]
    with pytest.raises(InvalidInputError, match="density_bandwidth_rad: expected a positive"):
        compute_pose_diversity([Pose.identity()] * 3, density_bandwidth_rad=0.0)


def test_compute_pose_diversity_quarter_turns_about_x_and_y_derived_by_hand() -> None:
    # Identity, 90 deg about x, 90 deg about y, at (0,0,0), (0.3,0,0), (0,0.4,0) m. Every
    # number below is derived on paper from the module's stated definitions, not by the code:
    # - pairs: Rx(90) (axis x, 90 deg), Ry(90) (axis y, 90 deg) and Ry(90) Rx(90)^T, whose
    #   trace is 0, so 120 deg, about vee(M - M^T) / (2 sin 120) = (-1, 1, 1) / sqrt 3;
    # - distances 0.3, 0.4, 0.5 m;
    # - H = 2 (I - x x^T) + 2 (I - y y^T) + 3 (I - u u^T) = [[4,1,1],[1,4,-1],[1,-1,6]], with
    #   characteristic polynomial (l - 5)(l^2 - 9 l + 16): eigenvalues 5 and (9 +- sqrt 17)/2,
    #   c_t = (9 + sqrt 17) / (9 - sqrt 17), the smallest one's eigenvector along
    #   (-(1 + a), 1 + a, a^2 - 1) with a = (sqrt 17 - 1) / 2;
    # - axis distances 90 deg (x, y) and arccos(1 / sqrt 3) twice (x or y against u);
    # - densities with sigma 0.3 rad: 1 + g(90 deg) + g(d) for x and y, 1 + 2 g(d) for u,
    #   g(t) = exp(-t^2 / (2 sigma^2)).
    poses = [
        Pose.identity(),
        _about(0, 90.0, (0.3, 0.0, 0.0)),
        _about(1, 90.0, (0.0, 0.4, 0.0)),
    ]
    report = diversity_to_dict(compute_pose_diversity(poses, density_bandwidth_rad=0.3))
    r17 = math.sqrt(17.0)
    a = (r17 - 1.0) / 2.0
    direction = np.array([-(1.0 + a), 1.0 + a, a * a - 1.0])
    direction /= np.linalg.norm(direction)
    d = math.acos(1.0 / math.sqrt(3.0))

    def g(t: float) -> float:
        return math.exp(-(t**2) / (2.0 * 0.3**2))

    density = [1.0 + g(math.pi / 2) + g(d)] * 2 + [1.0 + 2.0 * g(d)]
    expected = {
        "n_poses": 3,
        "n_pairs": 3,
        "mean_rotation_angle_deg": 100.0,
        "min_rotation_angle_deg": 90.0,
        "max_rotation_angle_deg": 120.0,
        "mean_pair_translation_mm": 400.0,
        "max_pair_translation_mm": 500.0,
        "translation_condition_number": (9.0 + r17) / (9.0 - r17),
        "mean_axis_pair_angle_deg": (90.0 + 2.0 * math.degrees(d)) / 3.0,
        "min_axis_pair_angle_deg": math.degrees(d),
        "max_axis_pair_angle_deg": 90.0,
        "mean_axis_density": float(np.mean(density)),
        "max_axis_density": max(density),
        "axis_density_ratio": max(density) / float(np.mean(density)),
    }
    for key, value in expected.items():
        if key.endswith("_deg"):
            assert report[key] == pytest.approx(value, abs=DEG_TOL), key
        elif key.endswith("_mm"):
            assert report[key] == pytest.approx(value, abs=MM_TOL), key
        else:
            assert report[key] == pytest.approx(value, rel=1e-9), key
    # x and y enter alike, so the eigenvector's two largest components tie and its sign is
    # not determined: the axis, not its sign, is checked.
    assert abs(float(np.dot(report["clustered_axis_direction"], direction))) == pytest.approx(
        1.0, abs=UNIT_TOL
    )
    assert report["warnings"] == []
    assert report["feedback"] == FEEDBACK_OK


def test_compute_pose_diversity_frame_invariant_condition_number() -> None:
    rng = np.random.default_rng(5)
    poses = [Pose.from_rotvec(rng.normal(0, 0.6, 3), rng.uniform(-0.2, 0.2, 3)) for _ in range(10)]
    moved = [Pose.from_rotvec([0.4, -1.0, 0.3], [1.0, 2.0, 3.0]) @ p for p in poses]
    a, b = compute_pose_diversity(poses), compute_pose_diversity(moved)
    assert a.translation_condition_number == pytest.approx(b.translation_condition_number)
    assert a.mean_rotation_angle_rad == pytest.approx(b.mean_rotation_angle_rad)


DEG_TOL = 1e-5
"""Angles: far below any physical meaning, far above rounding noise (see the golden _meta)."""
MM_TOL = 1e-5
UNIT_TOL = 1e-9


def _close(key: str, actual: object, expected: object) -> bool:
    if isinstance(expected, list) and isinstance(actual, list):
        return len(actual) == len(expected) and all(
            _close(key, a, e) for a, e in zip(actual, expected, strict=True)
        )
    if isinstance(expected, float) and isinstance(actual, float):
        if key.endswith("_deg"):
            return abs(actual - expected) <= DEG_TOL
        if key.endswith("_mm"):
            return abs(actual - expected) <= MM_TOL
        if key == "clustered_axis_direction":
            return abs(actual - expected) <= UNIT_TOL
        return math.isclose(actual, expected, rel_tol=1e-9, abs_tol=1e-12)
    return actual == expected


GOLDEN_CASES = json.loads(GOLDEN.read_text())["cases"]


@pytest.mark.parametrize("name", sorted(GOLDEN_CASES))
def test_compute_pose_diversity_matches_golden(name: str) -> None:
    case = GOLDEN_CASES[name]
    poses = [Pose.from_rotvec(p["rotvec_rad"], p["translation_m"]) for p in case["poses"]]
    report = compute_pose_diversity(poses, density_bandwidth_rad=case["density_bandwidth_rad"])
    got = diversity_to_dict(report)
    expected = case["expected"]
    undetermined = case.get("undetermined", {})
    assert [k for k in got if k not in undetermined] == list(expected)
    for key, value in expected.items():
        assert _close(key, got[key], value), (key, got[key], value)
    for key, rule in undetermined.items():
        vector = np.asarray(got[key])
        assert np.linalg.norm(vector) == pytest.approx(1.0, abs=UNIT_TOL)
        assert abs(float(vector @ np.asarray(rule["orthogonal_to"]))) <= UNIT_TOL, rule["why"]


def test_golden_diversity_has_meta_block() -> None:
    meta = json.loads(GOLDEN.read_text())["_meta"]
    assert {"description", "source", "conventions", "regenerate"} <= set(meta)


def test_compute_pose_diversity_samples_axes_of_large_sets_with_stable_estimates() -> None:
    from handeye.quality.diversity import EXACT_AXES_MAX

    rng = np.random.default_rng(11)
    poses = [Pose.from_rotvec(rng.normal(0, 0.6, 3), rng.uniform(-0.2, 0.2, 3)) for _ in range(120)]
    big = compute_pose_diversity(poses)  # 7140 motions: sampled
    small = compute_pose_diversity(poses[:60])  # 1770 motions: exact
    assert big.axis_sample_size == EXACT_AXES_MAX
    assert small.axis_sample_size is None
    assert "axis_sample_size" in diversity_to_dict(big)
    assert "axis_sample_size" not in diversity_to_dict(small)
    # The same distribution of poses: the sampled estimates agree with the exact ones.
    assert np.degrees(big.mean_axis_pair_angle_rad) == pytest.approx(
        np.degrees(small.mean_axis_pair_angle_rad), abs=2.0
    )
    assert big.axis_density_ratio == pytest.approx(small.axis_density_ratio, rel=0.15)
    assert big.n_pairs == 120 * 119 // 2
    again = compute_pose_diversity(poses)  # a fixed sample: the same numbers every time
    assert again.mean_axis_pair_angle_rad == big.mean_axis_pair_angle_rad
