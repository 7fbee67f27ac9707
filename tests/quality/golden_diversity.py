"""Generate tests/golden/diversity.json: pose sets and their diversity reports (contract keys).

Run from the repository root: `.venv/bin/python tests/quality/golden_diversity.py`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import scipy

from handeye import __version__
from handeye.geometry import Pose
from handeye.io.quality_json import diversity_to_dict
from handeye.quality.diversity import DEFAULT_DENSITY_BANDWIDTH_RAD, compute_pose_diversity

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "diversity.json"


def _pose(rotvec: list[float], translation: list[float]) -> dict[str, list[float]]:
    return {
        "rotvec_rad": [float(v) for v in rotvec],
        "translation_m": [float(v) for v in translation],
    }


BANDWIDTH_RAD = {"z_axis_over_represented_sigma_0.1": 0.1}
"""Cases run with a non-default density bandwidth."""

DEG_DECIMALS = 6
"""Angles are stored to 1e-6 deg: below that a value is rounding noise (arccos near 1)."""

MM_DECIMALS = 6
"""Lengths are stored to 1e-6 mm."""

UNDETERMINED = {
    "xyz_axes_0_40_80_deg": {
        "clustered_axis_direction": {
            "orthogonal_to": [float(v) for v in np.ones(3) / np.sqrt(3.0)],
            "why": (
                "the pose set is symmetric under the cyclic permutation x -> y -> z, so the "
                "smallest eigenvalue of the translation normal matrix is double: any unit "
                "vector orthogonal to (1, 1, 1) is a valid answer and LAPACK picks one"
            ),
        }
    }
}
"""Outputs their input does not determine, with the property that it does determine."""


def _rounded(expected: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in expected.items():
        if isinstance(value, float) and key.endswith("_deg"):
            value = round(value, DEG_DECIMALS) + 0.0
        elif isinstance(value, float) and key.endswith("_mm"):
            value = round(value, MM_DECIMALS) + 0.0
        out[key] = value
    return out


def cases() -> dict[str, list[dict[str, list[float]]]]:
    """The input pose sets, keyed by case name."""
    deg = np.deg2rad
    out: dict[str, list[dict[str, list[float]]]] = {}
    out["z_axis_0_to_100_deg"] = [
        _pose([0.0, 0.0, deg(a)], [0.0, 0.0, 0.0]) for a in range(0, 101, 20)
    ]
    out["xyz_axes_0_40_80_deg"] = [
        _pose(list(np.eye(3)[k] * deg(a)), [0.0, 0.0, 0.0]) for k in range(3) for a in (0, 40, 80)
    ]
    out["two_poses"] = [
        _pose([0.1, 0.0, 0.0], [0.0, 0.0, 0.0]),
        _pose([0.0, 0.2, 0.0], [0.1, 0.0, 0.0]),
    ]
    out["identical_rotations"] = [
        _pose([0.2, -0.1, 0.3], [0.1 * k, -0.05 * k, 0.02 * k]) for k in range(4)
    ]
    out["half_turn_about_x"] = [
        _pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        _pose([np.pi, 0.0, 0.0], [0.2, 0.0, 0.0]),
        _pose([0.0, deg(60.0), 0.0], [0.0, 0.3, 0.0]),
        _pose([0.0, 0.0, deg(45.0)], [0.0, 0.0, 0.4]),
    ]
    rng = np.random.default_rng(7)
    random_set = []
    for _ in range(12):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        random_set.append(
            _pose(list(axis * rng.uniform(0.0, 1.0)), list(rng.uniform(-0.3, 0.3, 3)))
        )
    out["random_seed_7"] = random_set
    wobble = []
    for k in range(8):  # small rotations, mostly about z: Golden Rule 2 and c_t warnings
        tilt = rng.normal(0.0, deg(0.5), 2)
        wobble.append(_pose([tilt[0], tilt[1], deg(3.0 * k)], list(rng.uniform(-0.2, 0.2, 3))))
    out["small_rotations_about_z"] = wobble
    over = [_pose([0.0, 0.0, deg(40.0 * k)], [0.0, 0.0, 0.0]) for k in range(8)]
    rng = np.random.default_rng(3)
    for _ in range(10):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        over.append(_pose(list(axis * rng.uniform(0.5, 2.5)), [0.0, 0.0, 0.0]))
    out["z_axis_over_represented_sigma_0.1"] = over
    return out


def poses_of(case: list[dict[str, list[float]]]) -> list[Pose]:
    """Build poses from a case's serialised inputs."""
    return [Pose.from_rotvec(p["rotvec_rad"], p["translation_m"]) for p in case]


def build() -> dict[str, Any]:
    """The golden document."""
    doc: dict[str, Any] = {
        "_meta": {
            "description": (
                "Pose-diversity reports (Viam OpenCV module semantics, contract section 2.8) "
                "for fixed pose sets; expected values converted with "
                "handeye.io.quality_json.diversity_to_dict."
            ),
            "source": (
                f"handeye {__version__} compute_pose_diversity; numpy {np.__version__}, scipy "
                f"{scipy.__version__}, opencv {cv2.__version__}. Cross-checked against the "
                "reference implementation's formulas (same outputs to 1e-9)."
            ),
            "conventions": (
                "inputs: rotvec_rad = axis * angle (radians, active rotation, base_T_pose), "
                "translation_m in metres; outputs: degrees and millimetres as the keys say; "
                "an infinite translation_condition_number is written as null; "
                "clustered_axis_direction is a unit vector in the input frame."
            ),
            "tolerances": (
                "angles (keys ending _deg) abs 1e-5 deg, lengths (_mm) abs 1e-5 mm, "
                "unit vectors abs 1e-9, other numbers rel 1e-9; angles and lengths are stored "
                "rounded to 1e-6 of their unit, since below that they are rounding noise"
            ),
            "undetermined": (
                "a case's 'undetermined' block names outputs that its input does not fix "
                "(a degenerate eigenvalue); the test checks the stated property instead"
            ),
            "regenerate": ".venv/bin/python tests/quality/golden_diversity.py",
        },
        "cases": {},
    }
    for name, case in cases().items():
        bandwidth = BANDWIDTH_RAD.get(name, DEFAULT_DENSITY_BANDWIDTH_RAD)
        report = compute_pose_diversity(poses_of(case), density_bandwidth_rad=bandwidth)
        expected = _rounded(diversity_to_dict(report))
        undetermined = UNDETERMINED.get(name, {})
        for key in undetermined:
            expected.pop(key)
        doc["cases"][name] = {
            "density_bandwidth_rad": bandwidth,
            "poses": case,
            "expected": expected,
            **({"undetermined": undetermined} if undetermined else {}),
        }
    return doc


if __name__ == "__main__":
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text(json.dumps(build(), indent=1, ensure_ascii=False, allow_nan=False) + "\n")
