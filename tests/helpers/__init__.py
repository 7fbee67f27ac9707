"""Helpers the tests share, in one place (pytest puts `tests/` on the path: `from helpers import ...`).

- this module: where the shared real data sets are (`shared_data` skips when absent) and
  `assert_pose_close` (tolerances in radians and metres);
- `viam_sim`: a simulated Viam cell (arm, camera, motion, trackers) and config builders;
- `viam_parent`: that cell served as a Viam parent on a unix socket, for module tests;
- `rosbag_sim`: ROS bags written from a simulated capture;
- `report_cases`: solved cases the report tests render;
- `target_views`: warped, textured views of the boards for the detector tests;
- `docs_blocks`: the harness that re-runs the output blocks of README.md and docs/;
- `read_only`: a folder that refuses writes (EACCES) as for a user, even as root.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from handeye.geometry import Pose

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = Path(os.environ.get("HANDEYE_SHARED_DATA", REPO.parent / "shared" / "data"))


def shared_data(name: str) -> Path:
    """Path of a real data set under ../shared/data; skip the test when it is absent."""
    path = SHARED_DATA / name
    if not path.is_dir():
        pytest.skip(f"shared data set {name} not found at {path}")
    return path


def assert_pose_close(
    actual: Pose, expected: Pose, *, rot_tol_rad: float, trans_tol_m: float
) -> None:
    """Assert two poses agree within a rotation (radians) and a translation (metres)."""
    angle = actual.rotation_angle_to(expected)
    dist = actual.translation_distance_to(expected)
    assert angle <= rot_tol_rad, f"rotation differs by {angle:.3e} rad (tol {rot_tol_rad:.1e})"
    assert dist <= trans_tol_m, f"translation differs by {dist:.3e} m (tol {trans_tol_m:.1e})"
