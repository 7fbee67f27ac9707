"""Kinematic calibration maths: parameter twists, identifiability, the determined split, exports."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.geometry import Pose
from handeye.io.exporters.kinematics import joint_origins, kinematics_yaml
from handeye.kinematics import PANDA, UR5E, ArmModel
from handeye.kinematics.corrections import (
    KinematicSet,
    RobotCalibration,
    body_twists,
    candidate_parameters,
    corrected_model,
    determined_split,
    identifiable,
    parameter_axes,
    parameter_names,
    rotational_mask,
)

ARMS = [UR5E, PANDA]


def _random_joints(arm: ArmModel, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    return [rng.uniform(-2.0, 2.0, arm.n_joints) for _ in range(n)]


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: a.name)
def test_parameter_twists_match_finite_differences_of_the_forward_kinematics(arm: ArmModel) -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.0, 1.0, arm.n_joints)
    axes, points, tip = parameter_axes(arm, q)
    twists = body_twists(axes, points, rotational_mask(arm.n_joints), tip[:3, :3], tip[:3, 3])
    eps = 1e-7
    for k in range(4 * arm.n_joints):
        delta = np.zeros(4 * arm.n_joints)
        delta[k] = eps
        moved = Pose.from_matrix(tip).inverse() @ corrected_model(arm, delta).flange_pose(q)
        numeric = np.concatenate([moved.rotvec, moved.translation]) / eps
        assert np.allclose(twists[:, k], numeric, atol=1e-6), parameter_names(arm.n_joints)[k]


def test_identifiable_entries_leave_out_the_gauge_and_parallel_axis_trade_offs() -> None:
    rng = np.random.default_rng(1)
    names = parameter_names(6)
    joints = _random_joints(UR5E, rng, 20)
    free = {names[k] for k in identifiable(UR5E, joints, candidate_parameters(KinematicSet.DH, 6))}
    # First link before its joint (zero, d) and last link after it (zero, d, a, alpha): gauge.
    for gauge in ("joint1.theta_offset_rad", "joint1.d_m", "joint6.theta_offset_rad", "joint6.d_m"):
        assert gauge not in free
    assert "joint6.a_m" not in free
    assert "joint6.alpha_rad" not in free
    # Joints 2-4 are parallel: only one of d2, d3, d4 acts (the first in priority order).
    assert len(free & {"joint2.d_m", "joint3.d_m", "joint4.d_m"}) == 1
    assert len(free) == 16
    offsets = identifiable(UR5E, joints, candidate_parameters(KinematicSet.JOINT_OFFSETS, 6))
    assert [names[k] for k in offsets] == [f"joint{j}.theta_offset_rad" for j in (2, 3, 4, 5)]
    panda = identifiable(
        PANDA, _random_joints(PANDA, rng, 20), candidate_parameters(KinematicSet.DH, 7)
    )
    assert len(panda) == 4 * 7 - 6  # no parallel axes: only the six gauge entries go


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: a.name)
def test_determined_split_reproduces_the_true_arm(arm: ArmModel) -> None:
    rng = np.random.default_rng(2)
    true = arm.with_dh_errors(rng=rng, length_sigma_m=1e-3, angle_sigma_rad=1e-3)
    before, after, seen = determined_split(arm, true)
    for q in _random_joints(arm, rng, 10):
        product = before @ seen.flange_pose(q) @ after
        assert product.is_close(true.flange_pose(q), rot_tol_rad=1e-12, trans_tol_m=1e-12)
    # The split is not trivial: the DH error moves both constant parts.
    assert np.linalg.norm(before.translation) > 1e-5
    assert np.linalg.norm(after.translation) > 1e-6


def test_corrected_flange_keeps_a_tool_offset_on_top_of_the_reported_pose() -> None:
    rng = np.random.default_rng(3)
    free = identifiable(
        UR5E, _random_joints(UR5E, rng, 20), candidate_parameters(KinematicSet.DH, 6)
    )
    values = rng.normal(0.0, 1e-3, len(free))
    calibration = RobotCalibration(
        model=UR5E,
        kind=KinematicSet.DH,
        parameters=free,
        values=values,
        covariance=np.eye(len(free)) * 1e-8,
    )
    tool = Pose.from_rotvec([0.1, 0.0, 0.2], [0.0, 0.01, 0.15])
    q = rng.uniform(-1.0, 1.0, 6)
    reported = UR5E.flange_pose(q) @ tool
    expected = calibration.corrected_model().flange_pose(q) @ tool
    assert calibration.corrected_flange(reported, q).is_close(
        expected, rot_tol_rad=1e-12, trans_tol_m=1e-12
    )
    doc = calibration.as_dict()
    assert doc["joint_offsets_rad"][0] == 0.0
    assert doc["std_rad"][0] is None
    assert doc["joint_offsets_rad"][1] == pytest.approx(values[0])
    assert len(doc["dh"]) == 6
    assert doc["convention"] == "standard"


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: a.name)
def test_urdf_joint_origins_compose_to_the_forward_kinematics(arm: ArmModel) -> None:
    rng = np.random.default_rng(4)
    model = arm.with_dh_errors(rng=rng, length_sigma_m=1e-3, angle_sigma_rad=1e-3)
    origins, flange = joint_origins(model)
    for q in _random_joints(arm, rng, 5):
        pose = Pose.identity()
        for origin, angle in zip(origins, q, strict=True):
            pose = pose @ origin @ Pose.from_rotvec([0.0, 0.0, angle], [0.0, 0.0, 0.0])
        assert (pose @ flange).is_close(model.flange_pose(q), rot_tol_rad=1e-12, trans_tol_m=1e-12)


def test_ur_calibration_yaml_uses_ur_description_names_and_nominal_values() -> None:
    text = kinematics_yaml(UR5E, model_name="ur5e", source="test")
    lines = text.splitlines()
    for name in ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3"):
        assert f"  {name}:" in lines
    # The nominal UR5e gives ur_description's default values: shoulder z = d1, forearm x = a2.
    shoulder = lines.index("  shoulder:")
    assert lines[shoulder + 3] == "    z: 0.1625"
    forearm = lines.index("  forearm:")
    assert lines[forearm + 1] == "    x: -0.425"
    assert any(line.startswith("  hash: calib_handeye_") for line in lines)
    panda = kinematics_yaml(PANDA, model_name="panda", source="test")
    assert "  joint7:" in panda
    assert "  flange:" in panda
