"""Rotation conversions: Viam orientation vectors, URDF rpy, chordal mean, SVD projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from handeye.errors import InvalidInputError
from handeye.geometry import (
    chordal_mean,
    matrix_from_orientation_vector,
    matrix_from_rpy,
    orientation_vector_from_matrix,
    project_to_rotation,
    rotation_angle,
    rpy_from_matrix,
)
from handeye.geometry.rotations import (
    OV_POLE_TOL,
    SMALL_ROTATION_RAD,
    matrices_from_quats_xyzw,
    matrix_from_quat_xyzw,
    matrix_from_rotvec,
    quat_xyzw_from_matrix,
    quats_xyzw_from_matrices,
    rotvec_from_matrix,
    rotvecs_from_matrices,
)

MAX_ANGLE_RAD = np.pi - 1e-3
TOL = 1e-9

_unit = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def rotvecs(draw: st.DrawFn) -> np.ndarray:
    """Axis-angle vectors with |theta| < pi."""
    axis = np.array([draw(_unit), draw(_unit), draw(_unit)])
    norm = float(np.linalg.norm(axis))
    if norm < 1e-3:
        axis, norm = np.array([0.0, 0.0, 1.0]), 1.0
    return axis / norm * draw(st.floats(0.0, MAX_ANGLE_RAD))


rotations = rotvecs().map(lambda rv: Rotation.from_rotvec(rv).as_matrix())
thetas = st.floats(-np.pi + 1e-6, np.pi, allow_nan=False)


@st.composite
def unit_axes(draw: st.DrawFn) -> np.ndarray:
    axis = np.array([draw(_unit), draw(_unit), draw(_unit)])
    assume(np.linalg.norm(axis) > 1e-3)
    return axis / np.linalg.norm(axis)


def _rx(angle_rad: float) -> np.ndarray:
    return Rotation.from_rotvec([angle_rad, 0.0, 0.0]).as_matrix()


def _rz(angle_rad: float) -> np.ndarray:
    return Rotation.from_rotvec([0.0, 0.0, angle_rad]).as_matrix()


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


# ---- Viam orientation vector ----------------------------------------------------------------
@given(rotations)
def test_orientation_vector_matrix_round_trip_away_from_poles(rotation: np.ndarray):
    assume(1.0 - abs(rotation[2, 2]) > OV_POLE_TOL)
    axis, theta = orientation_vector_from_matrix(rotation)
    np.testing.assert_allclose(np.linalg.norm(axis), 1.0, atol=1e-12)
    np.testing.assert_allclose(axis, rotation[:, 2], atol=1e-12)  # OV axis = body +Z
    np.testing.assert_allclose(matrix_from_orientation_vector(axis, theta), rotation, atol=TOL)


@given(unit_axes(), thetas)
def test_orientation_vector_from_ov_round_trip(axis: np.ndarray, theta: float):
    assume(1.0 - abs(axis[2]) > OV_POLE_TOL)
    rotation = matrix_from_orientation_vector(axis, theta)
    back_axis, back_theta = orientation_vector_from_matrix(rotation)
    np.testing.assert_allclose(back_axis, axis, atol=1e-12)
    assert _angle_diff(back_theta, theta) < TOL


@given(unit_axes(), thetas, st.floats(0.1, 10.0))
def test_orientation_vector_axis_length_is_ignored(axis: np.ndarray, theta: float, scale: float):
    np.testing.assert_allclose(
        matrix_from_orientation_vector(axis * scale, theta),
        matrix_from_orientation_vector(axis, theta),
        atol=1e-7,  # acos(o_z) near a pole amplifies the normalisation's rounding
    )


@pytest.mark.parametrize("theta", [0.0, 0.3, -2.0, math.pi])
def test_orientation_vector_pole_up_is_twist_about_z(theta: float):
    rotation = matrix_from_orientation_vector((0.0, 0.0, 1.0), theta)
    np.testing.assert_allclose(rotation, _rz(theta), atol=1e-12)
    axis, back = orientation_vector_from_matrix(rotation)
    np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], atol=1e-12)
    assert _angle_diff(back, theta) < 1e-12


@pytest.mark.parametrize("theta", [0.0, 0.3, -2.0, math.pi / 2])
def test_orientation_vector_pole_down_round_trips(theta: float):
    rotation = matrix_from_orientation_vector((0.0, 0.0, -1.0), theta)
    # Body +Z points down; R = Ry(pi) @ Rz(theta).
    expected = Rotation.from_rotvec([0.0, math.pi, 0.0]).as_matrix() @ _rz(theta)
    np.testing.assert_allclose(rotation, expected, atol=1e-12)
    np.testing.assert_allclose(rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    axis, back = orientation_vector_from_matrix(rotation)
    np.testing.assert_allclose(axis, [0.0, 0.0, -1.0], atol=1e-12)
    assert _angle_diff(back, theta) < 1e-12


@pytest.mark.parametrize("oz_sign", [1.0, -1.0])
@pytest.mark.parametrize("theta", [0.5, -1.5])
@pytest.mark.parametrize("lon", [0.0, 2.0, -0.7])
def test_orientation_vector_inside_pole_band_drops_longitude(
    oz_sign: float, theta: float, lon: float
):
    # rdk (Go) ToQuat: within 1 - |o_z| <= 1e-4 of either pole, lon := 0 and
    # R = Ry(acos(o_z)) @ Rz(theta). The round trip is then exact only up to O(lat^2).
    oz = oz_sign * (1.0 - OV_POLE_TOL / 2.0)
    r = math.sqrt(1.0 - oz * oz)
    axis = np.array([r * math.cos(lon), r * math.sin(lon), oz])
    rotation = matrix_from_orientation_vector(axis, theta)
    ry = Rotation.from_rotvec([0.0, math.acos(oz), 0.0]).as_matrix()
    np.testing.assert_allclose(rotation, ry @ _rz(theta), atol=1e-12)
    back_axis, back_theta = orientation_vector_from_matrix(rotation)
    back = matrix_from_orientation_vector(back_axis, back_theta)
    assert rotation_angle(back.T @ rotation) < OV_POLE_TOL


def test_orientation_vector_south_pole_ignores_signed_zero():
    # (-0, 0, -1) and (0, 0, -1) are the same axis; atan2(0, -0) = pi must not leak in.
    np.testing.assert_allclose(
        matrix_from_orientation_vector((-0.0, 0.0, -1.0), 0.7),
        matrix_from_orientation_vector((0.0, 0.0, -1.0), 0.7),
        atol=1e-15,
    )


def test_orientation_vector_rdk_example_is_45_deg_about_x():
    s = math.sqrt(0.5)
    rotation = matrix_from_orientation_vector((0.0, -s, s), math.radians(90.0))
    np.testing.assert_allclose(rotation, _rx(math.radians(45.0)), atol=1e-12)
    axis, theta = orientation_vector_from_matrix(_rx(math.radians(45.0)))
    np.testing.assert_allclose(axis, [0.0, -s, s], atol=1e-12)
    assert theta == pytest.approx(math.radians(90.0), abs=1e-12)


@pytest.mark.parametrize(
    ("axis", "theta", "match"),
    [
        ((0.0, 0.0, 0.0), 0.0, r"expected a non-zero \(o_x, o_y, o_z\)"),
        ((0.0, np.nan, 1.0), 0.0, r"expected 3 finite values"),
        ((0.0, 0.0, 1.0), np.inf, r"finite theta"),
        ((0.0, 1.0), 0.0, r"expected 3 finite values"),
    ],
)
def test_matrix_from_orientation_vector_rejects_invalid(
    axis: tuple[float, ...], theta: float, match: str
):
    with pytest.raises(InvalidInputError, match=match):
        matrix_from_orientation_vector(axis, theta)


def _viam_matrix(spatialmath: object, axis: np.ndarray, theta: float) -> np.ndarray:
    ov = spatialmath.OrientationVector(*axis, theta)  # type: ignore[attr-defined]
    elements = ov.to_quaternion().to_rotation_matrix().elements  # row-major
    return np.array(elements, dtype=float).reshape(3, 3)


def test_orientation_vector_matches_viam_spatialmath():
    spatialmath = pytest.importorskip("viam.spatialmath")
    rng = np.random.default_rng(20240501)
    # A non-symmetric case first, so a transposed layout cannot pass.
    axis0 = np.array([0.3, 0.5, 0.7]) / np.linalg.norm([0.3, 0.5, 0.7])
    np.testing.assert_allclose(
        _viam_matrix(spatialmath, axis0, 0.4),
        matrix_from_orientation_vector(axis0, 0.4),
        atol=1e-12,
    )
    compared = 0
    while compared < 500:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        if 1.0 - abs(axis[2]) <= OV_POLE_TOL:
            # viam-sdk 0.85.1 (Rust FFI) keeps the longitude near the south pole where rdk (Go)
            # and this module drop it; the pole cases are compared separately below.
            continue
        compared += 1
        theta = float(rng.uniform(-math.pi, math.pi))
        ours = matrix_from_orientation_vector(axis, theta)
        np.testing.assert_allclose(_viam_matrix(spatialmath, axis, theta), ours, atol=1e-9)

        # Reverse direction: Viam's quaternion -> OV of the same rotation.
        q_xyzw = Rotation.from_matrix(ours).as_quat()
        quat = spatialmath.Quaternion(q_xyzw[3], *q_xyzw[:3])
        viam_ov = quat.to_orientation_vector()
        our_axis, our_theta = orientation_vector_from_matrix(ours)
        np.testing.assert_allclose([viam_ov.o_x, viam_ov.o_y, viam_ov.o_z], our_axis, atol=1e-9)
        assert _angle_diff(viam_ov.theta, our_theta) < 1e-9


@pytest.mark.parametrize("oz", [1.0, -1.0])
@pytest.mark.parametrize("theta", [0.0, 1.0, -2.5])
def test_orientation_vector_poles_match_viam_spatialmath(oz: float, theta: float):
    spatialmath = pytest.importorskip("viam.spatialmath")
    axis = np.array([0.0, 0.0, oz])
    ours = matrix_from_orientation_vector(axis, theta)
    np.testing.assert_allclose(_viam_matrix(spatialmath, axis, theta), ours, atol=1e-12)


# ---- quaternions and rotation vectors (numpy; scipy is the reference) ---------------------
EDGE_ROTVECS = [
    np.zeros(3),
    np.array([1e-9, 0.0, 0.0]),
    np.array([0.0, 0.5 * SMALL_ROTATION_RAD, 0.0]),
    np.array([0.0, 0.0, 2.0 * SMALL_ROTATION_RAD]),
    np.array([math.pi, 0.0, 0.0]),
    np.array([0.0, math.pi, 0.0]),
    np.array([0.0, 0.0, math.pi]),
    np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0) * (math.pi - 1e-7),
    np.array([0.3, -2.0, 0.7]),
]


def _same_rotvec(a: np.ndarray, b: np.ndarray) -> None:
    """Equal as rotations (a half turn has two rotation vectors, +-axis * pi)."""
    np.testing.assert_allclose(
        Rotation.from_rotvec(a).as_matrix(), Rotation.from_rotvec(b).as_matrix(), atol=1e-12
    )
    assert np.linalg.norm(a) <= math.pi + 1e-12


@pytest.mark.parametrize("rotvec", EDGE_ROTVECS, ids=lambda v: f"{np.linalg.norm(v):.3g}rad")
def test_rotvec_conversions_match_scipy_at_the_edges(rotvec: np.ndarray):
    reference = Rotation.from_rotvec(rotvec)
    np.testing.assert_allclose(matrix_from_rotvec(rotvec), reference.as_matrix(), atol=1e-15)
    _same_rotvec(rotvec_from_matrix(reference.as_matrix()), reference.as_rotvec())
    expected = reference.as_quat()
    expected = -expected if expected[3] < 0 else expected
    ours = quat_xyzw_from_matrix(reference.as_matrix())
    assert ours[3] >= 0.0
    if abs(expected[3]) < 1e-12:  # half turn: q and -q are both w = 0
        ours = ours * np.sign(ours @ expected)
    np.testing.assert_allclose(ours, expected, atol=1e-15)


@given(rotvecs())
def test_rotvec_conversions_match_scipy(rotvec: np.ndarray):
    reference = Rotation.from_rotvec(rotvec)
    np.testing.assert_allclose(matrix_from_rotvec(rotvec), reference.as_matrix(), atol=1e-14)
    np.testing.assert_allclose(rotvec_from_matrix(reference.as_matrix()), rotvec, atol=1e-12)
    expected = reference.as_quat()
    np.testing.assert_allclose(
        quat_xyzw_from_matrix(reference.as_matrix()),
        -expected if expected[3] < 0 else expected,
        atol=1e-14,
    )


@given(st.tuples(_unit, _unit, _unit, _unit))
def test_quaternion_round_trip_normalises(q: tuple[float, float, float, float]):
    assume(np.linalg.norm(q) > 1e-3)
    rotation = matrix_from_quat_xyzw(q)
    np.testing.assert_allclose(rotation, Rotation.from_quat(q).as_matrix(), atol=1e-14)
    unit = np.asarray(q) / np.linalg.norm(q)
    ours = quat_xyzw_from_matrix(rotation)
    np.testing.assert_allclose(np.abs(ours @ unit), 1.0, atol=1e-12)


def test_batched_conversions_match_scipy_on_every_branch() -> None:
    # Random rotations plus the half turns, where each of x, y, z, w is the largest component.
    rng = np.random.default_rng(7)
    reference = Rotation.concatenate(
        [Rotation.random(500, random_state=rng), Rotation.from_rotvec(np.array(EDGE_ROTVECS))]
    )
    mats = reference.as_matrix().reshape(-1, 1, 3, 3)  # an extra batch axis is kept
    quats = quats_xyzw_from_matrices(mats)
    assert quats.shape == (len(reference), 1, 4)
    expected = reference.as_quat()
    expected[expected[:, 3] < 0] *= -1.0
    # q and -q are the same rotation; compare up to that sign (only ambiguous at w = 0).
    signs = np.sign(np.einsum("ki,ki->k", quats[:, 0], expected))
    np.testing.assert_allclose(quats[:, 0] * signs[:, None], expected, atol=1e-14)
    np.testing.assert_allclose(matrices_from_quats_xyzw(quats)[:, 0], mats[:, 0], atol=1e-14)
    rotvecs = rotvecs_from_matrices(mats)[:, 0]
    np.testing.assert_allclose(Rotation.from_rotvec(rotvecs).as_matrix(), mats[:, 0], atol=1e-12)
    assert np.all(np.linalg.norm(rotvecs, axis=1) <= math.pi + 1e-12)


# ---- URDF rpy -------------------------------------------------------------------------------
@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
@pytest.mark.parametrize("roll", [0.0, 0.4, -2.0])
def test_rpy_at_gimbal_lock_round_trips_with_zero_yaw(pitch: float, roll: float):
    rotation = matrix_from_rpy([roll, pitch, 0.7])
    rpy = rpy_from_matrix(rotation)
    assert rpy[2] == 0.0
    np.testing.assert_allclose(matrix_from_rpy(rpy), rotation, atol=1e-12)


@given(rotations)
def test_rpy_matches_scipy_fixed_axis_xyz(rotation: np.ndarray):
    expected = Rotation.from_matrix(rotation).as_euler("xyz")
    assume(abs(abs(expected[1]) - math.pi / 2) > 1e-6)
    ours = rpy_from_matrix(rotation)
    # Equal angle by angle, up to the +-pi wrap (both are the same angle).
    assert max(_angle_diff(a, b) for a, b in zip(ours, expected, strict=True)) < 1e-9


@given(rotations)
def test_rpy_matrix_round_trip(rotation: np.ndarray):
    rpy = rpy_from_matrix(rotation)
    assert rpy.shape == (3,)
    np.testing.assert_allclose(matrix_from_rpy(rpy), rotation, atol=TOL)


@given(
    st.floats(-3.0, 3.0, allow_nan=False),
    st.floats(-1.5, 1.5, allow_nan=False),
    st.floats(-3.0, 3.0, allow_nan=False),
)
def test_rpy_from_rpy_round_trip(roll: float, pitch: float, yaw: float):
    np.testing.assert_allclose(
        rpy_from_matrix(matrix_from_rpy([roll, pitch, yaw])), [roll, pitch, yaw], atol=1e-8
    )


def test_rpy_yaw_quarter_turn_is_90_deg_about_z():
    np.testing.assert_allclose(
        matrix_from_rpy([0.0, 0.0, math.pi / 2]),
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        atol=1e-15,
    )


def test_rpy_is_fixed_axis_xyz_order():
    # roll 90 about X, then yaw 90 about the fixed Z: R = Rz(90) @ Rx(90), worked by hand.
    rotation = matrix_from_rpy([math.pi / 2, 0.0, math.pi / 2])
    expected = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(rotation, expected, atol=1e-15)
    # The other order gives a different rotation, so the check discriminates.
    other = _rx(math.pi / 2) @ _rz(math.pi / 2)
    assert np.abs(other - expected).max() > 0.5
    # Full composition with pitch: Rz(yaw) @ Ry(pitch) @ Rx(roll).
    roll, pitch, yaw = 0.3, -0.4, 1.1
    ry = Rotation.from_rotvec([0.0, pitch, 0.0]).as_matrix()
    np.testing.assert_allclose(
        matrix_from_rpy([roll, pitch, yaw]), _rz(yaw) @ ry @ _rx(roll), atol=1e-15
    )


@pytest.mark.parametrize("rpy", [[0.0, 0.0], [0.0, np.nan, 0.0], [np.inf, 0.0, 0.0]])
def test_matrix_from_rpy_rejects_invalid(rpy: list[float]):
    with pytest.raises(InvalidInputError, match=r"rpy: expected 3 finite angles in radians"):
        matrix_from_rpy(rpy)


# ---- chordal mean and projection ------------------------------------------------------------
@given(rotations, st.lists(rotvecs().map(lambda rv: rv * 0.3), min_size=1, max_size=5))
def test_chordal_mean_of_symmetric_set_is_centre(centre: np.ndarray, deltas: list[np.ndarray]):
    # R0 exp(+d) and R0 exp(-d) average (chordally) to R0.
    members = []
    for d in deltas:
        members.append(centre @ Rotation.from_rotvec(d).as_matrix())
        members.append(centre @ Rotation.from_rotvec(-d).as_matrix())
    np.testing.assert_allclose(chordal_mean(members), centre, atol=1e-9)


@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(0.0, 5.0), st.floats(0.1, 5.0))
def test_chordal_mean_weights_about_one_axis(a: float, b: float, wa: float, wb: float):
    # Rotations about one axis: the weighted chordal mean angle is atan2 of the weighted sums.
    expected = math.atan2(wa * math.sin(a) + wb * math.sin(b), wa * math.cos(a) + wb * math.cos(b))
    mean = chordal_mean([_rz(a), _rz(b)], weights=[wa, wb])
    np.testing.assert_allclose(mean, _rz(expected), atol=1e-9)


def test_chordal_mean_zero_weight_ignores_member():
    a, b = _rz(0.4), _rx(1.0)
    np.testing.assert_allclose(chordal_mean([a, b], weights=[1.0, 0.0]), a, atol=1e-12)
    np.testing.assert_allclose(chordal_mean([a]), a, atol=1e-12)


@pytest.mark.parametrize(
    ("rotations_", "weights", "match"),
    [
        ([], None, r"expected at least one rotation, got none"),
        ([np.eye(3), np.eye(3)], [1.0], r"expected 2 non-negative weights"),
        ([np.eye(3), np.eye(3)], [1.0, -1.0], r"expected 2 non-negative weights"),
        ([np.eye(3), np.eye(3)], [0.0, 0.0], r"expected 2 non-negative weights"),
    ],
)
def test_chordal_mean_rejects_invalid(
    rotations_: list[np.ndarray], weights: list[float] | None, match: str
):
    with pytest.raises(InvalidInputError, match=match):
        chordal_mean(rotations_, weights)


@given(rotations, st.floats(1e-6, 1e-2))
def test_project_to_rotation_returns_nearby_proper_rotation(rotation: np.ndarray, eps: float):
    noisy = rotation + eps * np.arange(9.0).reshape(3, 3) / 9.0
    projected = project_to_rotation(noisy)
    np.testing.assert_allclose(projected.T @ projected, np.eye(3), atol=1e-12)
    assert np.linalg.det(projected) == pytest.approx(1.0, abs=1e-12)
    assert rotation_angle(projected.T @ rotation) < 3.0 * eps


def test_project_to_rotation_of_reflection_has_positive_det():
    projected = project_to_rotation(np.diag([1.0, 1.0, -1.0]))
    assert np.linalg.det(projected) == pytest.approx(1.0)
