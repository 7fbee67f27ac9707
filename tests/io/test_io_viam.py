"""The `pose_sampling` block (mm, degrees): validation messages and the generate_poses reply."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest

from handeye.errors import ConfigError
from handeye.geometry import Pose, matrix_from_orientation_vector
from handeye.io.viam import generate_poses, parse_pose_sampling, pose_to_viam_dict
from helpers.viam_sim import REFERENCE_POSE_SAMPLING

BLOCK: dict[str, Any] = {**REFERENCE_POSE_SAMPLING, "roll_range_deg": [-180, 180]}


def _with(**changes: Any) -> dict[str, Any]:
    block = copy.deepcopy(BLOCK)
    block.update(changes)
    return block


def test_pose_sampling_block_converts_to_si() -> None:
    config = parse_pose_sampling(
        _with(roll_range_deg=[-90, 45], roll_reference=[1, 0, 0], max_attempts=80)
    )
    assert np.allclose(config.bounds.lower_m, [0.2, -0.3, 0.2])
    assert np.allclose(config.bounds.upper_m, [0.6, 0.3, 0.5])
    assert np.allclose(config.look_at_point_m, [0.4, 0.0, 0.0])
    assert config.roll_range_rad == pytest.approx((-np.pi / 2, np.pi / 4))
    assert config.n_poses == 12
    assert config.max_attempts == 80
    assert config.seed == 42
    assert np.allclose(config.roll_reference, [1.0, 0.0, 0.0])
    defaults = parse_pose_sampling(
        {"workspace_bounds": BLOCK["workspace_bounds"], "look_at_point": [0, 0, 0]}
    )
    assert (defaults.n_poses, defaults.max_attempts, defaults.seed) == (20, 60, None)
    assert defaults.roll_range_rad == pytest.approx((-np.pi, np.pi))
    assert defaults.roll_reference is None


@pytest.mark.parametrize(
    ("block", "message"),
    [
        (
            _with(workspace_bounds=None),
            r"'pose_sampling.workspace_bounds' must be a dict with x/y/z keys",
        ),
        (
            _with(workspace_bounds={"x": {"min": 0, "max": 1}, "y": {"min": 0, "max": 1}}),
            r"'pose_sampling.workspace_bounds' missing 'z' axis",
        ),
        (
            _with(
                workspace_bounds={"x": [0, 1], "y": {"min": 0, "max": 1}, "z": {"min": 0, "max": 1}}
            ),
            r"workspace_bounds\['x'\]' must be a dict with 'min' and 'max' keys",
        ),
        (
            _with(
                workspace_bounds={
                    "x": {"min": 0, "max": 1},
                    "y": {"min": 1, "max": 1},
                    "z": {"min": 0, "max": 1},
                }
            ),
            r"workspace_bounds\['y'\]' must have min < max",
        ),
        (
            _with(look_at_point=[1, 2]),
            r"'pose_sampling.look_at_point' must be a length-3 list \[x, y, z\]",
        ),
        (
            _with(roll_range_deg=[10]),
            r"'pose_sampling.roll_range_deg' must be \[min_deg, max_deg\]",
        ),
        (_with(roll_range_deg=[10, -10]), r"'pose_sampling.roll_range_deg' must have min <= max"),
        (_with(roll_reference=[1, 0]), r"'pose_sampling.roll_reference' must be a length-3 vector"),
        (
            _with(roll_reference=[0, 0, 0]),
            r"'pose_sampling.roll_reference' must be a non-zero vector",
        ),
        (_with(n_poses=0), r"n_poses must be >= 1, got 0"),
        (_with(n_poses=2.5), r"'pose_sampling.n_poses' must be an integer"),
        ("not a dict", r"expected a dict with 'workspace_bounds' and 'look_at_point'"),
    ],
)
def test_pose_sampling_block_messages(block: Any, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_pose_sampling(block)


def test_pose_sampling_generate_poses_reply() -> None:
    reply = generate_poses(BLOCK)
    assert len(reply["poses"]) == 12
    first = reply["poses"][0]
    assert [first["x"], first["y"], first["z"]] == pytest.approx([509.58, -36.67, 457.58], abs=0.01)
    assert reply["diversity"]["n_poses"] == 12
    assert generate_poses(BLOCK) == reply  # seeded: the same reply every time


def test_pose_sampling_viam_dict_round_trips_the_pose() -> None:
    pose = Pose.from_rotvec([0.3, -1.2, 2.0], [0.1, -0.2, 0.3])
    d = pose_to_viam_dict(pose)
    assert [d["x"], d["y"], d["z"]] == pytest.approx([100.0, -200.0, 300.0])
    rotation = matrix_from_orientation_vector(
        [d["o_x"], d["o_y"], d["o_z"]], np.deg2rad(d["theta"])
    )
    assert np.allclose(rotation, pose.rotation, atol=1e-12)


def test_io_viam_refuses_metres_where_millimetres_belong() -> None:
    from handeye.errors import InputMistakeError
    from handeye.findings import Code
    from handeye.io.viam import check_millimetres, parse_pose_sampling, poses_from_viam_dicts

    metres = [{"x": 0.4, "y": 0.1, "z": 0.3, "o_x": 0, "o_y": 0, "o_z": 1, "theta": 0}] * 3
    with pytest.raises(
        InputMistakeError, match=r"^poses: every value is within 0.4 mm of zero"
    ) as info:
        poses_from_viam_dicts(metres)
    assert [f.code for f in info.value.findings] == [Code.UNITS_METRES_AS_MILLIMETRES]
    assert "multiply by 1000" in info.value.findings[0].fix
    millimetres = [{**p, "x": 400.0, "y": 100.0, "z": 300.0} for p in metres]
    assert len(poses_from_viam_dicts(millimetres)) == 3
    check_millimetres([0.0, 0.0, 0.0], what="poses")  # all at the origin: not a unit mistake
    block = {
        "workspace_bounds": {"x": {"min": 0.2, "max": 0.6}, "y": {"min": -0.3, "max": 0.3},
                             "z": {"min": 0.2, "max": 0.5}},
        "look_at_point": [0.4, 0.0, 0.0],
    }  # fmt: skip
    with pytest.raises(InputMistakeError, match=r"pose_sampling.workspace_bounds: every value"):
        parse_pose_sampling(block)


@pytest.mark.parametrize(
    ("entry", "missing"),
    [
        ({"x": 1, "y": 2}, "missing z, o_z;"),
        ({"x": 400.0, "y": 100.0, "o_z": 1, "theta": 30}, "missing z;"),
        ({"x": 400.0, "y": 100.0, "z": 300.0, "o_y": 1, "theta": 30}, "missing o_z;"),
    ],
)
def test_io_viam_pose_dicts_without_a_position_or_o_z_are_refused(
    entry: dict[str, float], missing: str
) -> None:
    from handeye.errors import InvalidInputError
    from handeye.io.viam import poses_from_viam_dicts

    good = {"x": 400.0, "y": 100.0, "z": 300.0, "o_z": 1, "theta": 0}
    with pytest.raises(InvalidInputError, match=rf"^poses\[1\]: {missing}") as info:
        poses_from_viam_dicts([good, entry, good])
    assert "x, y, z (mm) and o_x, o_y, o_z, theta" in str(info.value)
    # what both readings fill alike is accepted: o_x, o_y and theta absent are 0
    pose = poses_from_viam_dicts([{"x": 400.0, "y": 1.0, "z": 300.0, "o_y": 1.0, "o_z": 0.0}])[0]
    assert np.allclose(pose.rotation[:, 2], [0.0, 1.0, 0.0], atol=1e-12)
