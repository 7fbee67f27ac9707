"""TF buffer: chain lookup through intermediate frames, interpolation, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.ros.tf import TfBuffer, TransformUnavailableError
from helpers import assert_pose_close


def _add(buf: TfBuffer, parent: str, child: str, t: float, pose: Pose, *, static: bool = False):
    buf.add(
        parent=parent,
        child=child,
        time_s=t,
        translation=pose.translation,
        quat_xyzw=pose.quat_xyzw,
        static=static,
    )


def _chain(rng: np.random.Generator) -> tuple[TfBuffer, Pose, Pose, Pose, Pose]:
    buf = TfBuffer(max_gap_s=2.0)
    base_T_a = Pose.from_rotvec(rng.normal(size=3), rng.normal(size=3) * 0.1)
    b0 = Pose.from_rotvec([0.0, 0.0, 0.2], [0.3, 0.0, 0.5])
    b1 = Pose.from_rotvec([0.0, 0.0, 1.0], [0.5, 0.2, 0.5])
    b_T_tool = Pose.from_rotvec([math.pi / 2, 0.0, 0.0], [0.0, 0.0, 0.1])
    _add(buf, "/base_link", "a", 0.0, base_T_a, static=True)
    _add(buf, "a", "b", 10.0, b0)
    _add(buf, "a", "b", 11.0, b1)
    _add(buf, "b", "tool0", 0.0, b_T_tool, static=True)
    return buf, base_T_a, b0, b1, b_T_tool


def test_tf_lookup_composes_static_and_dynamic_edges(rng: np.random.Generator) -> None:
    buf, base_T_a, b0, b1, b_T_tool = _chain(rng)
    assert_pose_close(
        buf.lookup("base_link", "tool0", 10.0),
        base_T_a @ b0 @ b_T_tool,
        rot_tol_rad=1e-12,
        trans_tol_m=1e-12,
    )
    # The inverse direction and a lookup between two frames below a common ancestor.
    assert_pose_close(
        buf.lookup("tool0", "a", 11.0),
        (b1 @ b_T_tool).inverse(),
        rot_tol_rad=1e-12,
        trans_tol_m=1e-12,
    )


def test_tf_lookup_interpolates_lerp_and_slerp(rng: np.random.Generator) -> None:
    buf, _, b0, b1, _ = _chain(rng)
    middle = buf.lookup("a", "b", 10.25)
    # b0 and b1 rotate about the same z axis: slerp at 1/4 is 0.2 + 0.25 * 0.8 rad.
    expected = Pose.from_rotvec(
        [0.0, 0.0, 0.4], b0.translation + 0.25 * (b1.translation - b0.translation)
    )
    assert_pose_close(middle, expected, rot_tol_rad=1e-12, trans_tol_m=1e-12)


def test_tf_lookup_refuses_extrapolation_gaps_and_unknown_frames(rng: np.random.Generator) -> None:
    buf, *_ = _chain(rng)
    with pytest.raises(TransformUnavailableError, match=r"no data at t = 12\.000 s"):
        buf.lookup("base_link", "tool0", 12.0)
    gappy = TfBuffer(max_gap_s=0.5)
    _add(gappy, "a", "b", 0.0, Pose.identity())
    _add(gappy, "a", "b", 2.0, Pose.identity())
    with pytest.raises(TransformUnavailableError, match=r"gap of 2\.000 s"):
        gappy.lookup("a", "b", 1.0)
    with pytest.raises(TransformUnavailableError, match="unknown frame 'camera'"):
        buf.lookup("base_link", "camera", 10.0)
    _add(buf, "world", "other", 0.0, Pose.identity(), static=True)
    with pytest.raises(TransformUnavailableError, match="no path from base_link to other"):
        buf.lookup("base_link", "other", 10.0)


def test_tf_add_rejects_bad_quaternions_and_cycles() -> None:
    buf = TfBuffer()
    with pytest.raises(InvalidInputError, match="unit quaternion"):
        buf.add(
            parent="a",
            child="b",
            time_s=0.0,
            translation=[0, 0, 0],
            quat_xyzw=[0, 0, 0, 2],
            static=True,
        )
    _add(buf, "a", "b", 0.0, Pose.identity(), static=True)
    with pytest.raises(InvalidInputError, match="own ancestor"):
        _add(buf, "b", "a", 0.0, Pose.identity(), static=True)


def test_tf_max_speeds_and_stamps(rng: np.random.Generator) -> None:
    buf, *_ = _chain(rng)
    np.testing.assert_allclose(buf.stamps("base_link", "tool0"), [10.0, 11.0])
    linear, angular = buf.max_speeds("a", "b", 10.0, 11.0, step_s=0.05)
    assert linear == pytest.approx(math.hypot(0.2, 0.2), rel=1e-9)
    assert angular == pytest.approx(0.8, rel=1e-9)
    assert buf.is_static("base_link", "a")
    assert not buf.is_static("base_link", "tool0")
