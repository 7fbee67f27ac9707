"""Properties and validation of Pose and FramedPose."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from handeye.errors import FrameMismatchError, InvalidInputError
from handeye.geometry import FramedPose, Pose, poses_from_matrices, rotation_angle
from helpers import assert_pose_close

MAX_ANGLE_RAD = np.pi - 1e-3
"""Rotation angles drawn strictly below pi (rotvec is ambiguous in sign at pi)."""

TRANSLATION_BOUND_M = 10.0
ROUND_TRIP_TOL = 1e-9

_unit = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def rotvecs(draw: st.DrawFn) -> np.ndarray:
    """Axis-angle vectors with |theta| < pi."""
    axis = np.array([draw(_unit), draw(_unit), draw(_unit)])
    norm = float(np.linalg.norm(axis))
    if norm < 1e-3:
        axis, norm = np.array([0.0, 0.0, 1.0]), 1.0
    return axis / norm * draw(st.floats(0.0, MAX_ANGLE_RAD))


translations = st.lists(
    st.floats(-TRANSLATION_BOUND_M, TRANSLATION_BOUND_M, allow_nan=False), min_size=3, max_size=3
).map(np.array)


@st.composite
def poses(draw: st.DrawFn) -> Pose:
    return Pose.from_rotvec(draw(rotvecs()), draw(translations))


points3 = st.lists(
    st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=3, max_size=3),
    min_size=1,
    max_size=8,
).map(np.array)


# ---- round trips ----------------------------------------------------------------------------
@given(poses())
def test_pose_matrix_round_trip(p: Pose):
    back = Pose.from_matrix(p.as_matrix())
    assert_pose_close(back, p, rot_tol_rad=ROUND_TRIP_TOL, trans_tol_m=ROUND_TRIP_TOL)
    np.testing.assert_allclose(back.as_matrix(), p.as_matrix(), atol=1e-12)


@given(rotvecs(), translations)
def test_pose_rotvec_round_trip(rotvec: np.ndarray, translation: np.ndarray):
    p = Pose.from_rotvec(rotvec, translation)
    np.testing.assert_allclose(p.rotvec, rotvec, atol=1e-9)
    np.testing.assert_array_equal(p.translation, translation)
    assert rotation_angle(p.rotation) == pytest.approx(np.linalg.norm(rotvec), abs=1e-9)


@given(poses())
def test_pose_quat_wxyz_round_trip_with_nonnegative_w(p: Pose):
    q = p.quat_wxyz
    assert q[0] >= 0.0
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    back = Pose.from_quat_wxyz(q, p.translation)
    assert_pose_close(back, p, rot_tol_rad=ROUND_TRIP_TOL, trans_tol_m=0.0)
    # The opposite sign is the same rotation.
    flipped = Pose.from_quat_wxyz(-q, p.translation)
    assert_pose_close(flipped, p, rot_tol_rad=ROUND_TRIP_TOL, trans_tol_m=0.0)


@given(poses())
def test_pose_quat_xyzw_round_trip_and_layout(p: Pose):
    q = p.quat_xyzw
    assert q[3] >= 0.0
    np.testing.assert_array_equal(q, np.roll(p.quat_wxyz, -1))
    back = Pose.from_quat_xyzw(q, p.translation)
    assert_pose_close(back, p, rot_tol_rad=ROUND_TRIP_TOL, trans_tol_m=0.0)


def test_pose_quaternion_known_value():
    # 90 degrees about +z: w = cos(45 deg), z = sin(45 deg).
    p = Pose.from_rotvec([0.0, 0.0, np.pi / 2], [1.0, 2.0, 3.0])
    s = np.sqrt(0.5)
    np.testing.assert_allclose(p.quat_wxyz, [s, 0.0, 0.0, s], atol=1e-15)
    np.testing.assert_allclose(p.quat_xyzw, [0.0, 0.0, s, s], atol=1e-15)
    np.testing.assert_allclose(p.apply([1.0, 0.0, 0.0]), [1.0, 3.0, 3.0], atol=1e-15)


# ---- algebra --------------------------------------------------------------------------------
@given(poses(), poses(), poses())
def test_pose_composition_is_associative(a: Pose, b: Pose, c: Pose):
    left, right = (a @ b) @ c, a @ (b @ c)
    assert_pose_close(left, right, rot_tol_rad=1e-9, trans_tol_m=1e-9)


@given(poses())
def test_pose_times_inverse_is_identity(p: Pose):
    identity = Pose.identity()
    assert_pose_close(p @ p.inverse(), identity, rot_tol_rad=1e-9, trans_tol_m=1e-9)
    assert_pose_close(p.inverse() @ p, identity, rot_tol_rad=1e-9, trans_tol_m=1e-9)
    np.testing.assert_allclose(p.inverse().as_matrix(), np.linalg.inv(p.as_matrix()), atol=1e-9)


@given(poses(), poses())
def test_pose_composition_matches_matrix_product(a: Pose, b: Pose):
    np.testing.assert_allclose((a @ b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-9)


@given(poses(), points3)
def test_pose_apply_matches_homogeneous_matrix(p: Pose, points: np.ndarray):
    homogeneous = np.column_stack([points, np.ones(len(points))])
    expected = (p.as_matrix() @ homogeneous.T).T[:, :3]
    np.testing.assert_allclose(p.apply(points), expected, atol=1e-9)
    np.testing.assert_allclose(p.apply(points[0]), expected[0], atol=1e-9)
    assert p.apply(points[0]).shape == (3,)


@given(poses(), poses(), points3)
def test_pose_apply_of_composition_chains(a: Pose, b: Pose, points: np.ndarray):
    np.testing.assert_allclose((a @ b).apply(points), a.apply(b.apply(points)), atol=1e-8)


@given(poses(), poses(), poses())
def test_framed_pose_inner_frames_cancel(a: Pose, b: Pose, c: Pose):
    base_T_flange = FramedPose("base", "flange", a)
    flange_T_camera = FramedPose("flange", "camera", b)
    camera_T_target = FramedPose("camera", "target", c)

    base_T_target = base_T_flange @ flange_T_camera @ camera_T_target

    assert (base_T_target.parent, base_T_target.child) == ("base", "target")
    assert_pose_close(base_T_target.pose, a @ b @ c, rot_tol_rad=1e-9, trans_tol_m=1e-9)
    round_trip = base_T_target @ base_T_target.inverse()
    assert (round_trip.parent, round_trip.child) == ("base", "base")
    assert_pose_close(round_trip.pose, Pose.identity(), rot_tol_rad=1e-9, trans_tol_m=1e-8)


def test_framed_pose_mismatch_raises():
    base_T_flange = FramedPose("base", "flange", Pose.identity())
    camera_T_target = FramedPose("camera", "target", Pose.identity())
    with pytest.raises(
        FrameMismatchError,
        match=r"base_T_flange with camera_T_target: expected inner frames to match, got 'flange' and 'camera'",
    ):
        base_T_flange @ camera_T_target


def test_framed_pose_inverse_swaps_frames():
    p = Pose.from_rotvec([0.1, 0.2, 0.3], [1.0, 2.0, 3.0])
    inv = FramedPose("base", "camera", p).inverse()
    assert (inv.parent, inv.child) == ("camera", "base")
    assert_pose_close(inv.pose, p.inverse(), rot_tol_rad=0.0, trans_tol_m=0.0)


def test_pose_matmul_rejects_other_types():
    with pytest.raises(TypeError):
        Pose.identity() @ np.eye(4).tolist()  # type: ignore[operator]
    with pytest.raises(TypeError):
        FramedPose("a", "b", Pose.identity()) @ Pose.identity()  # type: ignore[operator]


def test_pose_is_close_detects_rotation_and_translation_differences():
    p = Pose.from_rotvec([0.0, 0.0, 0.5], [1.0, 0.0, 0.0])
    rotated = Pose.from_rotvec([0.0, 0.0, 0.5 + 1e-3], [1.0, 0.0, 0.0])
    moved = Pose.from_rotvec([0.0, 0.0, 0.5], [1.0, 0.0, 1e-3])
    assert p.is_close(p)
    assert not p.is_close(rotated, rot_tol_rad=1e-4, trans_tol_m=1.0)
    assert p.is_close(rotated, rot_tol_rad=2e-3, trans_tol_m=0.0)
    assert not p.is_close(moved, rot_tol_rad=1.0, trans_tol_m=1e-4)
    assert p.rotation_angle_to(rotated) == pytest.approx(1e-3, abs=1e-12)
    assert p.translation_distance_to(moved) == pytest.approx(1e-3, abs=1e-15)


def test_pose_is_immutable_with_readonly_arrays():
    p = Pose.from_rotvec([0.1, 0.2, 0.3], [1.0, 2.0, 3.0])
    assert not p.rotation.flags.writeable
    assert not p.translation.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        p.translation[0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.translation = np.zeros(3)  # type: ignore[misc]
    source = np.array([1.0, 2.0, 3.0])
    q = Pose(np.eye(3), source)
    source[0] = 99.0
    assert q.translation[0] == 1.0  # stored a copy


def test_pose_reorthonormalises_small_deviation():
    noisy = Pose.from_rotvec([0.3, -0.2, 0.1], np.zeros(3)).rotation + 1e-8
    p = Pose(noisy, np.zeros(3))
    np.testing.assert_allclose(p.rotation.T @ p.rotation, np.eye(3), atol=1e-14)


# ---- validators -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("rotation", "translation", "match"),
    [
        (np.eye(2), np.zeros(3), r"rotation: expected a 3x3 matrix, got shape \(2, 2\)"),
        (np.eye(3), np.zeros(4), r"translation: expected 3 values, got shape \(4,\)"),
        (np.full((3, 3), np.nan), np.zeros(3), r"rotation: expected a 3x3 matrix of finite values"),
        (np.eye(3), [0.0, np.inf, 0.0], r"translation: expected finite values"),
        (np.diag([1.0, 1.0, -1.0]), np.zeros(3), r"expected det = \+1 .*reflection"),
        (np.diag([1.0, 2.0, 1.0]), np.zeros(3), r"expected an orthonormal matrix"),
        (np.eye(3) + 1e-3, np.zeros(3), r"orthonormal .* got deviation"),
    ],
)
def test_pose_rejects_invalid_values(rotation: object, translation: object, match: str):
    with pytest.raises(InvalidInputError, match=match):
        Pose(rotation, translation)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("matrix", "match"),
    [
        (np.eye(3), r"expected a 4x4 matrix, got shape \(3, 3\)"),
        (np.full((4, 4), np.inf), r"finite values"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), r"det = \+1"),
        (np.vstack([np.eye(4)[:3], [0.0, 0.0, 1.0, 1.0]]), r"expected last row \[0, 0, 0, 1\]"),
        (2.0 * np.eye(4), r"last row|orthonormal"),
    ],
)
def test_pose_from_matrix_rejects_invalid(matrix: np.ndarray, match: str):
    with pytest.raises(InvalidInputError, match=match):
        Pose.from_matrix(matrix)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: Pose.from_rotvec([0.0, 0.0], np.zeros(3)), r"rotvec: expected 3 values"),
        (lambda: Pose.from_rotvec([0.0, np.nan, 0.0], np.zeros(3)), r"rotvec: expected finite"),
        (lambda: Pose.from_quat_wxyz([1.0, 0.0, 0.0], np.zeros(3)), r"quat_wxyz: expected 4"),
        (lambda: Pose.from_quat_xyzw([0.0, 0.0, 0.0, 2.0], np.zeros(3)), r"unit norm"),
        (lambda: Pose.identity().apply(np.zeros((4, 2))), r"points: expected shape \(N, 3\)"),
    ],
)
def test_pose_constructors_reject_invalid(call: object, match: str):
    with pytest.raises(InvalidInputError, match=match):
        call()  # type: ignore[operator]


def test_poses_from_matrices_names_the_bad_index():
    good = np.eye(4)
    bad = np.diag([1.0, 1.0, -1.0, 1.0])
    assert len(poses_from_matrices([good, good])) == 2
    with pytest.raises(InvalidInputError, match=r"^pose 2: .*det = \+1"):
        poses_from_matrices([good, good, bad])
