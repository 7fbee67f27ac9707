"""Kinematic calibration inside the bundle: simulated arms with DH error, scored on the truth.

Cells come from `handeye.sim.cells.kinematic_cell` (UR5e, 20 poses, 0.02 px corners,
repeatability 10 um / 2e-5 rad, DH error 0.1 mm / 0.01 deg per entry) and are scored against
the mount the data determine. Measured at the commit of this test (seed 0): nominal kinematics
0.38 mm / 0.015 deg from it, kinematic calibration 0.09 mm / 0.006 deg with a reported 1-sigma
of 0.07 mm / 0.005 deg; the Cramér-Rao bound of the model with kinematic entries is 0.08 mm.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest
from scipy import stats

from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.kinematics import PANDA, UR5E, UR10E, ArmModel
from handeye.kinematics.corrections import (
    ARM_SCALE_STD,
    KinematicSet,
    corrected_model,
    determined_split,
    prior_std,
)
from handeye.sim.cells import KinematicCell, kinematic_cell
from handeye.sim.noise import RobotNoise
from handeye.solvers.bundle import BundleOptions, BundleResult, solve_bundle
from handeye.solvers.bundle._lm import global_prior
from handeye.solvers.bundle._model import (
    ModelState,
    build_data,
    intrinsics_vector,
    kinematic_data,
    linearize,
)
from helpers.crb import chain_information, mount_error

PIXEL_PX = 0.02
"""The cells' corner noise (kinematic_cell's default)."""

START_ERROR = Pose.from_rotvec([0.01, -0.005, 0.0], [0.003, 0.0, -0.002])
"""The start is 0.6 deg and 4 mm off the truth (a closed form is closer)."""


def _solve(
    cell: KinematicCell,
    *,
    joints: bool,
    kinematics: str = "auto",
    poses: Sequence[Pose] | None = None,
    robot: ArmModel | None = None,
    joints_rad: Sequence[Any] | None = None,
) -> BundleResult:
    """The cell's bundle, with or without its joints; `poses`, `robot` and `joints_rad`
    replace the cell's reported poses, its arm model and its joints."""
    return solve_bundle(
        setup=cell.setup,
        base_T_flange=cell.base_T_flange if poses is None else poses,
        observations=cell.detections,
        camera=cell.camera,
        init_mount=cell.mount @ START_ERROR,
        options=BundleOptions(kinematics=kinematics),
        robot=(robot or cell.scene.robot.model) if joints else None,
        joints_rad=(cell.joints_rad if joints_rad is None else joints_rad) if joints else None,
    )


def _errors_mm_deg(result: BundleResult, cell: KinematicCell) -> tuple[float, float]:
    return (
        1e3 * result.mount.translation_distance_to(cell.mount),
        float(np.degrees(result.mount.rotation_angle_to(cell.mount))),
    )


PRIOR_STD = (1e-2, 5e-3)
"""The bound's prior on the DH entries (rad, m): the documented weak prior, a constant here so
that the bound does not move with the solver's own. It holds the two entries these poses leave
open (of the 18 the truth moves, the bundle identifies 16; the bound over those 16 alone is the
same, 0.078 mm RSS on the seed-0 cell)."""

CHI2_6_999 = 22.458
"""The 0.999 quantile of chi-square with 6 degrees of freedom."""


def _kinematic_bound(cell: KinematicCell) -> np.ndarray:
    """The mount's Cramér-Rao bound with the arm's DH entries estimated, computed in the test.

    Finite differences of the corners' projection through the nominal arm's forward
    kinematics with a DH correction (helpers.crb; none of the bundle's model code), at the
    determined truth: the mount, the target pose and every DH entry the truth moves (all but
    the gauge entries hand-eye data cannot separate from the mount and the target). Pixel
    noise and repeatability are the cell's.
    """
    nominal, true = cell.scene.robot.model, cell.scene.robot.true_model
    _, _, seen = determined_split(nominal, true)
    kinds = ("theta_offset_rad", "d_m", "a_m", "alpha_rad")
    truth = np.concatenate([getattr(seen, k) - getattr(nominal, k) for k in kinds])
    free = np.flatnonzero(truth != 0.0)
    n = nominal.n_joints
    rotational = np.repeat([True, False, False, True], n)[free]

    def flange_at(q: np.ndarray) -> Callable[[np.ndarray], Pose]:
        def flange(extra: np.ndarray) -> Pose:
            delta = truth.copy()
            delta[free] += extra
            return corrected_model(nominal, delta).flange_pose(q)

        return flange

    noise = RobotNoise()
    information = chain_information(
        cell.setup,
        cell.camera,
        np.asarray(cell.detections[0].object_points),
        [flange_at(q) for q in cell.joints_rad],
        len(free),
        cell.mount,
        cell.target_pose,
        pixel_px=PIXEL_PX,
        robot_trans_m=noise.repeatability_trans_sigma_m,
        robot_rot_rad=noise.repeatability_rot_sigma_rad,
    )
    information[12:, 12:] += np.diag(1.0 / np.where(rotational, *PRIOR_STD) ** 2)
    return np.asarray(np.linalg.inv(information)[:6, :6])


@pytest.fixture(scope="module")
def dh_cell() -> KinematicCell:
    return kinematic_cell(rng=np.random.default_rng(0), robot_model=UR5E, n_poses=20)


def test_joints_let_the_bundle_calibrate_the_arm_and_find_the_determined_mount(
    dh_cell: KinematicCell,
) -> None:
    nominal = _solve(dh_cell, joints=False)
    calibrated = _solve(dh_cell, joints=True)
    nominal_mm, _ = _errors_mm_deg(nominal, dh_cell)
    err_mm, err_deg = _errors_mm_deg(calibrated, dh_cell)
    assert calibrated.kinematics is not None
    assert calibrated.kinematics.chosen in (KinematicSet.JOINT_OFFSETS, KinematicSet.DH)
    # Against the Cramér-Rao bound of the model with DH entries, computed in the test (0.078 mm
    # / 0.006 deg RSS here): within 2 of its RSS (measured 1.15 / 1.05) and chi-square 6 in its
    # metric below the 0.999 quantile (measured 8.2).
    bound = _kinematic_bound(dh_cell)
    err = mount_error(calibrated.mount, dh_cell.mount)
    assert err_mm <= 2.0 * 1e3 * np.sqrt(np.trace(bound[3:, 3:]))
    assert err_deg <= 2.0 * np.degrees(np.sqrt(np.trace(bound[:3, :3])))
    assert float(err @ np.linalg.solve(bound, err)) < CHI2_6_999
    assert err_mm < 0.5 * nominal_mm
    # The reported 1-sigma (root sum of the axes) covers the error.
    assert err_mm <= 2.0 * 1e3 * float(np.linalg.norm(calibrated.std_trans_m))
    assert err_deg <= 2.0 * float(np.degrees(np.linalg.norm(calibrated.std_rot_rad)))
    assert calibrated.rejected_frames == ()
    # The corrections are reported with their standard deviations, gauge entries left out.
    rc = calibrated.robot_calibration
    assert rc is not None
    assert "joint1.theta_offset_rad" not in rc.names
    assert "joint6.theta_offset_rad" not in rc.names
    assert np.all(rc.std > 0.0)


HELD_OUT_SEEDS = range(100, 108)
"""UR5e cells of no other test or benchmark seed range (the bench's are 0..19)."""


@pytest.mark.slow
def test_kinematic_calibration_errors_follow_the_cramer_rao_bound() -> None:
    # Over 8 held-out cells, the errors in the bound's metric: the sum of z^2 is chi-square
    # with 48 degrees of freedom when the bundle attains the bound (measured 53.3). Its 99 %
    # band rejects errors 2x the bound's sigma with probability > 0.99 (asserted); a bundle
    # that kept every 4th corner gave 91.6.
    z2 = []
    for seed in HELD_OUT_SEEDS:
        cell = kinematic_cell(rng=np.random.default_rng(seed), robot_model=UR5E, n_poses=20)
        result = _solve(cell, joints=True)
        err = mount_error(result.mount, cell.mount)
        z2.append(float(err @ np.linalg.solve(_kinematic_bound(cell), err)))
    dof = 6 * len(HELD_OUT_SEEDS)
    low, high = stats.chi2.ppf([0.005, 0.995], dof)
    assert stats.chi2.cdf(high / 4.0, dof) < 0.01
    assert low < sum(z2) < high, [round(v, 1) for v in z2]


def test_held_out_frames_choose_the_kinematics_and_a_random_only_robot_gets_none() -> None:
    cell = kinematic_cell(
        rng=np.random.default_rng(1),
        robot_model=UR5E,
        n_poses=20,
        robot_noise=RobotNoise(dh_length_sigma_m=0.0, dh_angle_sigma_rad=0.0),
    )
    result = _solve(cell, joints=True)
    assert result.kinematics is not None
    assert result.kinematics.chosen is KinematicSet.NONE
    assert result.robot_calibration is not None
    assert result.robot_calibration.parameters == ()
    scores = {c.kind: c.heldout_rmse_px for c in result.kinematics.candidates}
    assert set(scores) == {KinematicSet.NONE, KinematicSet.JOINT_OFFSETS, KinematicSet.DH}


def test_a_requested_set_is_fitted_and_missing_joints_turn_calibration_off(
    dh_cell: KinematicCell,
) -> None:
    offsets = _solve(dh_cell, joints=True, kinematics="joint-offsets")
    assert offsets.kinematics is not None
    assert offsets.kinematics.folds == 0
    assert offsets.robot_calibration is not None
    assert offsets.robot_calibration.names == tuple(
        f"joint{j}.theta_offset_rad" for j in (2, 3, 4, 5)
    )
    joints = list(dh_cell.joints_rad)
    joints[3] = None  # type: ignore[call-overload]
    result = _solve(dh_cell, joints=True, robot=UR5E, joints_rad=joints)
    assert result.robot_calibration is None
    assert result.kinematics is None


def test_joints_that_do_not_give_the_reported_poses_are_refused_with_a_warning(
    dh_cell: KinematicCell,
) -> None:
    # The wrong arm model, or the joints in another order: the tool between the model's
    # forward kinematics and the reported pose varies from frame to frame.
    for robot, joints in (
        (UR10E, list(dh_cell.joints_rad)),
        (UR5E, [q[::-1] for q in dh_cell.joints_rad]),
    ):
        result = _solve(dh_cell, joints=True, robot=robot, joints_rad=joints)
        assert result.kinematics is None
        assert any(
            w.startswith(f"kinematics not calibrated: base_T_flange is not the {robot.name} model")
            for w in result.warnings
        )


def test_an_outlier_frame_does_not_switch_the_kinematic_calibration_off(
    dh_cell: KinematicCell,
) -> None:
    # Frame 5's robot reading belongs to another instant than its image: its joints (and the
    # pose the controller computes from them) moved 0.002 rad on joint 2.
    joints = [np.array(q) for q in dh_cell.joints_rad]
    joints[5] = joints[5] + np.array([0.0, 0.002, 0.0, 0.0, 0.0, 0.0])
    poses = list(dh_cell.base_T_flange)
    poses[5] = UR5E.flange_pose(joints[5])
    result = _solve(dh_cell, joints=True, poses=poses, robot=UR5E, joints_rad=joints)
    assert 5 in result.rejected_frames
    assert result.kinematics is not None
    assert result.kinematics.chosen is not KinematicSet.NONE
    err_mm, _ = _errors_mm_deg(result, dh_cell)
    assert err_mm <= 0.15
    assert err_mm <= 2.0 * 1e3 * float(np.linalg.norm(result.std_trans_m))


def test_one_frame_whose_pose_disagrees_with_its_joints_is_named_not_fatal(
    dh_cell: KinematicCell,
) -> None:
    poses = list(dh_cell.base_T_flange)
    poses[7] = poses[7] @ Pose.from_rotvec([0.0, 0.0, 0.0], [3e-4, 0.0, 0.0])
    result = _solve(dh_cell, joints=True, poses=poses, robot=UR5E)
    assert result.kinematics is not None
    assert result.kinematics.chosen is not KinematicSet.NONE
    assert any(w.startswith("frames 7: base_T_flange disagrees") for w in result.warnings)


@pytest.mark.parametrize("setup", [Setup.EYE_IN_HAND, Setup.EYE_TO_HAND], ids=lambda s: s.value)
@pytest.mark.parametrize("arm", [UR5E, PANDA], ids=lambda a: a.name)
def test_kinematic_columns_of_the_jacobian_match_finite_differences(arm, setup) -> None:  # type: ignore[no-untyped-def]
    """Every global column (mount, target, intrinsics, DH entries) at a state with nonzero robot
    corrections and kinematic values, through a tool offset on the reported poses."""
    rng = np.random.default_rng(7)
    cell = kinematic_cell(rng=rng, setup=setup, robot_model=arm, n_poses=6)
    tool = Pose.from_rotvec([0.2, -0.1, 0.3], [0.01, 0.02, 0.12])
    reported = [p @ tool for p in cell.base_T_flange]
    data = build_data(
        setup,
        reported,
        cell.detections,
        cell.camera,
        kinematic_data(arm, cell.joints_rad, reported),
    )
    state = (
        ModelState.from_poses(
            cell.mount, cell.target_pose, data.n_frames, intrinsics_vector(cell.camera)
        )
        .with_kinematics(range(4 * arm.n_joints), rng.normal(0.0, 2e-2, 4 * arm.n_joints))
        .with_delta(rng.normal(0.0, 0.05, (data.n_frames, 6)))
    )
    lin = linearize(data, state)
    assert lin.pix_jg is not None
    assert state.kin_slice == slice(21, 21 + 4 * arm.n_joints)
    zero_local = np.zeros_like(state.delta)
    for j in range(state.n_global):
        eps = 1e-4 if state.intrinsics_slice.start <= j < state.intrinsics_slice.stop else 1e-6
        step = np.zeros(state.n_global)
        step[j] = eps
        plus = linearize(data, state.retract(step, zero_local), jacobian=False).pix_res
        minus = linearize(data, state.retract(-step, zero_local), jacobian=False).pix_res
        numeric = (plus - minus) / (2.0 * eps)
        scale = max(float(np.max(np.abs(numeric))), 1e-9)
        assert float(np.max(np.abs(numeric - lin.pix_jg[:, :, j]))) <= 1e-6 * scale, j


def test_panda_eye_to_hand_calibrates_its_kinematics_and_the_prior_is_in_the_fit() -> None:
    cell = kinematic_cell(
        rng=np.random.default_rng(0), setup=Setup.EYE_TO_HAND, robot_model=PANDA, n_poses=20
    )
    nominal = _solve(cell, joints=False)
    calibrated = _solve(cell, joints=True)
    assert calibrated.kinematics is not None
    assert calibrated.kinematics.chosen is KinematicSet.DH
    err_mm, err_deg = _errors_mm_deg(calibrated, cell)
    assert err_mm <= 0.1
    assert err_deg <= 0.01
    assert err_mm < 0.5 * _errors_mm_deg(nominal, cell)[0]
    # Plumbing: the prior on the corrections is part of the objective and the normal
    # equations (the same constant on both sides; that it is weak against the data is
    # test_the_dh_prior_is_weak_against_the_data).
    rc = calibrated.robot_calibration
    assert rc is not None
    kin = kinematic_data(PANDA, cell.joints_rad, cell.base_T_flange)
    data = build_data(cell.setup, cell.base_T_flange, cell.detections, cell.camera, kin)
    state = ModelState.from_poses(
        calibrated.mount, calibrated.target_pose, data.n_frames
    ).with_kinematics(rc.parameters, rc.full_correction())
    info, grad = global_prior(data, state)
    # Independent entries plus the arm's common length scale: s = sum(L_j d_j) / sum(L_j^2)
    # over the free lengths L_j (nominal d and a), known to ARM_SCALE_STD.
    free = list(rc.parameters)
    n = PANDA.n_joints
    lengths = np.concatenate([np.zeros(n), PANDA.d_m, PANDA.a_m, np.zeros(n)])[free]
    w = lengths / np.sum(lengths**2)
    expected = np.diag(1.0 / prior_std(n)[free] ** 2) + np.outer(w, w) / ARM_SCALE_STD**2
    k = state.kin_slice
    assert np.any(w != 0.0)
    assert np.allclose(info[k, k], expected)
    assert np.allclose(grad[state.kin_slice], expected @ rc.values)


def test_the_dh_prior_is_weak_against_the_data() -> None:
    # The prior only holds the corrections the data leave nearly open; it must not pull the
    # fit. Every fitted correction's posterior std is below 0.1 of its prior std, i.e. the
    # prior adds under 1 % of its information (measured: 0.003-0.010). A prior as tight as the
    # arm's true DH error (0.1 mm / 0.01 deg) would not be. Seed 2361: no other test's.
    cell = kinematic_cell(rng=np.random.default_rng(2361), robot_model=UR5E, n_poses=20)
    fitted = solve_bundle(
        setup=cell.setup,
        base_T_flange=cell.base_T_flange,
        observations=cell.detections,
        camera=cell.camera,
        init_mount=cell.mount @ START_ERROR,
        options=BundleOptions(kinematics="dh", select_robot_model=False),
        robot=cell.scene.robot.model,
        joints_rad=cell.joints_rad,
    )
    rc = fitted.robot_calibration
    assert rc is not None
    assert len(rc.parameters) >= 12  # the identifiable DH entries of a 6-joint arm
    ratio = rc.std / prior_std(UR5E.n_joints)[list(rc.parameters)]
    assert np.all(ratio < 0.1), dict(zip(rc.names, ratio.round(3), strict=True))
    err_m = fitted.mount.translation - cell.mount.translation
    assert np.all(np.abs(err_m) < 4.0 * fitted.std_trans_m), err_m / fitted.std_trans_m


@pytest.mark.parametrize(("seed", "why"), [(7623, "predicts held-out"), (7624, "Hausman")])
def test_a_smaller_set_whose_mount_the_dh_table_contradicts_is_not_kept(
    seed: int, why: str
) -> None:
    """At 0.2 px a DH error of 0.2 mm / 0.02 deg per entry can fail the held-out tests: the
    joint zeros alone (seed 7623: within 10 % of the DH table's held-out score) or the nominal
    arm (7624: no set qualified) had been kept, and put the mount 3.3 and 4.3 of their sigma
    off. The DH table predicts held-out corners best (7623), or the nominal arm's mount differs
    from the DH table's by more than the two error bars allow (Hausman, 7624): the DH table is
    estimated, and its sigma covers."""
    cell = kinematic_cell(
        rng=np.random.default_rng(seed),
        robot_model=UR5E,
        n_poses=20,
        pixel_noise_px=0.2,
        robot_noise=RobotNoise(dh_length_sigma_m=2e-4, dh_angle_sigma_rad=float(np.deg2rad(0.02))),
    )
    result = _solve(cell, joints=True)
    assert result.kinematics is not None
    assert result.kinematics.chosen is KinematicSet.DH
    assert why in result.kinematics.reason
    error = result.mount.translation_distance_to(cell.mount)
    assert error <= 2.0 * float(np.sqrt(np.sum(result.std_trans_m**2)))
