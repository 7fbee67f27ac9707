"""Quality reports as the Viam OpenCV module's dicts (degrees, millimetres, JSON-safe)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.io.quality_json import diversity_to_dict, residuals_to_dict
from handeye.quality import compute_pose_diversity, target_residuals

CONTRACT_KEYS = [
    "n_poses",
    "n_pairs",
    "mean_rotation_angle_deg",
    "min_rotation_angle_deg",
    "max_rotation_angle_deg",
    "mean_pair_translation_mm",
    "max_pair_translation_mm",
    "translation_condition_number",
    "clustered_axis_direction",
    "mean_axis_pair_angle_deg",
    "min_axis_pair_angle_deg",
    "max_axis_pair_angle_deg",
    "mean_axis_density",
    "max_axis_density",
    "axis_density_ratio",
    "warnings",
    "feedback",
]


def test_diversity_to_dict_full_report_has_contract_keys_and_units() -> None:
    poses = [
        Pose.from_rotvec(np.eye(3)[k] * np.deg2rad(a), [0.1 * k, 0.0, 0.0])
        for k in range(3)
        for a in (0, 40, 80)
    ]
    report = compute_pose_diversity(poses)
    out = diversity_to_dict(report)
    assert list(out) == CONTRACT_KEYS
    assert out["mean_rotation_angle_deg"] == pytest.approx(
        np.degrees(report.mean_rotation_angle_rad)
    )
    assert out["max_pair_translation_mm"] == pytest.approx(200.0)
    assert isinstance(out["clustered_axis_direction"], list)
    json.dumps(out, allow_nan=False)


def test_diversity_to_dict_infinite_condition_number_is_null() -> None:
    poses = [Pose.from_rotvec([0.0, 0.0, np.deg2rad(a)], np.zeros(3)) for a in range(0, 101, 20)]
    out = diversity_to_dict(compute_pose_diversity(poses))
    assert out["translation_condition_number"] is None
    assert json.loads(json.dumps(out, allow_nan=False))["translation_condition_number"] is None


def test_residuals_to_dict_matches_reference_block() -> None:
    flanges = [Pose.from_rotvec([0.0, 0.0, 0.1 * k], [0.1 * k, 0.0, 0.5]) for k in range(4)]
    mount = Pose.from_rotvec([0.1, 0.2, 0.0], [0.0, 0.0, 0.05])
    target = Pose.from_rotvec([np.pi, 0.0, 0.0], [0.5, 0.0, 0.0])
    cams = [(f @ mount).inverse() @ target for f in flanges]
    cams[2] = cams[2] @ Pose(np.eye(3), [0.003, 0.0, 0.0])  # 3 mm off in frame 3 (1-based)
    res = target_residuals(flanges, cams, setup=Setup.EYE_IN_HAND, mount=mount)
    out = residuals_to_dict(res)
    assert set(out) == {"summary", "per_pose"}
    assert set(out["summary"]) == {
        "translation_mean_mm",
        "translation_max_mm",
        "rotation_mean_deg",
        "rotation_max_deg",
    }
    assert [p["pose_index"] for p in out["per_pose"]] == [1, 2, 3, 4]
    worst = max(out["per_pose"], key=lambda p: p["translation_residual_mm"])
    assert worst["pose_index"] == 3
    assert worst["translation_residual_mm"] == pytest.approx(2.25, abs=1e-9)  # 3 mm x 3/4
    assert out["summary"]["translation_max_mm"] == pytest.approx(2.25, abs=1e-9)
    assert out["summary"]["rotation_max_deg"] == pytest.approx(0.0, abs=1e-9)
    json.dumps(out, allow_nan=False)
