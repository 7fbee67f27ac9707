"""Shared fixtures: seeded rng, shared data paths, pose assertions."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from handeye.geometry import Pose

settings.register_profile("ci", derandomize=True, max_examples=200, deadline=None)
settings.register_profile("dev", max_examples=100, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("HANDEYE_SHARED_DATA", REPO.parent / "shared" / "data"))


def shared_data(name: str) -> Path:
    """Path of a real data set under ../shared/data; skip the test when it is absent."""
    path = SHARED_DATA / name
    if not path.is_dir():
        pytest.skip(f"shared data set {name} not found at {path}")
    return path


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def assert_pose_close(
    actual: Pose, expected: Pose, *, rot_tol_rad: float, trans_tol_m: float
) -> None:
    angle = actual.rotation_angle_to(expected)
    dist = actual.translation_distance_to(expected)
    assert angle <= rot_tol_rad, f"rotation differs by {angle:.3e} rad (tol {rot_tol_rad:.1e})"
    assert dist <= trans_tol_m, f"translation differs by {dist:.3e} m (tol {trans_tol_m:.1e})"
