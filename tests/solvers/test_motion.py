"""Motion classes, unobservable parameters and priors on simulated SCARA and gantry cells.

Cells come from `handeye.sim.cells.motion_cell` (Epson GX4-C351S SCARA or a desktop gantry,
20 views of an 8x5 chessboard, 0.05 px corners, repeatability 0.0033 mm / 0.01 deg per axis).
Measured at the commit of this test over 20 seeds (`benchmarks/bench_scara.py`): SCARA
eye-in-hand determined translations 0.02 / 0.05 mm RMS (x / y), rotation 0.016 deg, with a
0.05 mm prior on the target height the full mount 0.074 mm; eye-to-hand 0.023 mm / 0.004 deg;
97-99 % of the errors within 2 reported sigma. Tolerances below are about 5x the RMS (one seed
each; seed 0 is the worst of the first four: 0.17 mm in y, at 3.5 sigma), in physical units.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from handeye.calibration import CalibrationOptions, calibrate_dataset
from handeye.calibration.fit import fit_options
from handeye.calibration.prepare import prepare_dataset
from handeye.choices import Setup
from handeye.data import Dataset, Frame, dataset_from_dict, dataset_to_dict
from handeye.data.priors import ParameterPrior
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.io.options import (
    flag_name,
    options_from_values,
    options_to_values,
    prior_from_text,
    priors_from_values,
)
from handeye.io.results import calibration_document
from handeye.kinematics.scara import DESKTOP_GANTRY, EPSON_GX4_C351S, GantryModel, ScaraModel
from handeye.sim.cells import KinematicCell, motion_cell
from handeye.sim.planar import planar_board
from handeye.solvers.bundle import BundleOptions, BundleResult
from handeye.solvers.motion import MotionClass, classify_motion

BOARD = planar_board()

TRANS_TOL_M = 0.25e-3
"""Largest translation error of one seed (determined axes; with the prior, the full mount)."""

ROT_TOL_RAD = float(np.deg2rad(0.08))
"""Largest rotation error of one seed."""

SIGMA_BOUND = 4.0
"""An error against its own reported 1-sigma, per axis (a normal error exceeds 4 sigma with
probability 6e-5)."""


def _cell(setup: Setup, robot: ScaraModel | GantryModel, seed: int = 0) -> KinematicCell:
    return motion_cell(rng=np.random.default_rng(seed), setup=setup, robot=robot)


def _dataset(cell: KinematicCell, priors: tuple[ParameterPrior, ...] = ()) -> Dataset:
    frames = tuple(
        Frame(base_T_flange=p, corners=d)
        for p, d in zip(cell.base_T_flange, cell.detections, strict=True)
    )
    return Dataset(setup=cell.setup, target=BOARD, camera=cell.camera, frames=frames, priors=priors)


def _errors(mount: Pose, truth: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Rotation error (rad about the parent axes) and translation error (m) of a mount."""
    w = Pose(mount.rotation @ truth.rotation.T, np.zeros(3)).rotvec
    return w, np.asarray(mount.translation - truth.translation)


def test_motion_class_detected_with_robot_noise() -> None:
    # The true flange poses carry 0.01 deg of rotation noise per axis per move.
    scara = _cell(Setup.EYE_IN_HAND, EPSON_GX4_C351S)
    one = classify_motion(Setup.EYE_IN_HAND, scara.true_base_T_flange)
    assert one.motion_class is MotionClass.ONE_AXIS
    assert abs(abs(float(one.axis[2])) - 1.0) < 1e-3  # the flange z axis
    gantry = _cell(Setup.EYE_IN_HAND, DESKTOP_GANTRY)
    assert (
        classify_motion(Setup.EYE_IN_HAND, gantry.true_base_T_flange).motion_class
        is MotionClass.TRANSLATION
    )
    rng = np.random.default_rng(3)
    six = [Pose.from_rotvec(rng.normal(0.0, 0.3, 3), rng.normal(0.0, 0.1, 3)) for _ in range(8)]
    six_dof = classify_motion(Setup.EYE_IN_HAND, six)
    assert six_dof.motion_class is MotionClass.SIX_DOF
    assert not six_dof.motion_class.degenerate


@pytest.mark.parametrize(
    ("setup", "mount_z", "partner"),
    [
        (Setup.EYE_IN_HAND, "flange_T_camera.translation_z", "base_T_target.translation_z"),
        (Setup.EYE_TO_HAND, "base_T_camera.translation_z", "flange_T_target.translation_z"),
    ],
)
def test_scara_without_prior_solves_what_is_determined_and_names_the_rest(
    setup: Setup, mount_z: str, partner: str
) -> None:
    cell = _cell(setup, EPSON_GX4_C351S)
    cal = calibrate_dataset(_dataset(cell))
    ref = cal.refinement
    assert isinstance(ref, BundleResult)
    assert ref.motion_class is MotionClass.ONE_AXIS
    w, t = _errors(cal.mount, cell.mount)
    assert np.linalg.norm(w) < ROT_TOL_RAD
    assert np.all(np.abs(t[:2]) < TRANS_TOL_M)
    # The determined parameters have honest stds; the open one has none.
    assert np.all(np.abs(t[:2]) < 4.0 * ref.std_trans_m[:2])
    assert np.isnan(ref.std_trans_m[2])
    (open_,) = ref.unobservable
    assert open_.parameter == mount_z
    assert open_.moves_with == (partner,)
    assert f"--prior {partner}=VALUE+-STD" in open_.fix
    assert "one fixed axis" in open_.why
    doc = json.loads(json.dumps(calibration_document(cal)))
    assert doc["motion_class"] == "one-axis"
    assert [u["parameter"] for u in doc["unobservable"]] == [mount_z]
    assert doc["std"]["translation_mm"][2] is None
    assert doc["std"]["translation_mm"][0] > 0.0
    assert doc["method"] is None
    assert all(m["failed"] for m in doc["methods"].values()) if doc["methods"] else True
    assert cal.level.value == "CHECK"


@pytest.mark.parametrize(
    ("setup", "prior_name"),
    [
        (Setup.EYE_IN_HAND, "base_T_target.translation_z"),
        (Setup.EYE_TO_HAND, "flange_T_target.translation_z"),
    ],
)
def test_scara_with_prior_gives_the_full_mount_and_the_std_covers(
    setup: Setup, prior_name: str
) -> None:
    cell = _cell(setup, EPSON_GX4_C351S)
    std = 5e-5
    truth = float(cell.target_pose.translation[2])
    prior = ParameterPrior(parameter=prior_name, value=truth + 3e-5, std=std)
    cal = calibrate_dataset(_dataset(cell, (prior,)))
    ref = cal.refinement
    assert isinstance(ref, BundleResult)
    assert ref.unobservable == ()
    assert ref.priors == (prior,)
    w, t = _errors(cal.mount, cell.mount)
    assert np.linalg.norm(t) < TRANS_TOL_M
    assert np.linalg.norm(w) < ROT_TOL_RAD
    # The mount's z std includes the prior's (it is all the data have along the axis).
    assert std * 0.95 < ref.std_trans_m[2] < 3.0 * std
    assert np.all(np.abs(t) < 4.0 * ref.std_trans_m)
    doc = calibration_document(cal)
    assert doc["options"]["priors"] == [
        {"parameter": prior_name, "value_m": truth + 3e-5, "std_m": std}
    ]
    assert doc["unobservable"] == []


def test_gantry_names_every_mount_translation_and_solves_the_rotation() -> None:
    cell = _cell(Setup.EYE_IN_HAND, DESKTOP_GANTRY)
    cal = calibrate_dataset(_dataset(cell))
    ref = cal.refinement
    assert isinstance(ref, BundleResult)
    assert ref.motion_class is MotionClass.TRANSLATION
    assert [u.parameter for u in ref.unobservable] == [
        f"flange_T_camera.translation_{a}" for a in "xyz"
    ]
    w, _ = _errors(cal.mount, cell.mount)
    assert np.linalg.norm(w) < ROT_TOL_RAD
    assert np.all(np.isnan(ref.std_trans_m))
    assert np.all(np.isfinite(ref.std_rot_rad))
    # The rotation is right within its own 1-sigma (measured 0.2-1.3 sigma per parent axis).
    assert np.all(np.abs(w) < SIGMA_BOUND * cal.std_rotation_rad), w / cal.std_rotation_rad
    # Priors on the target's three translations fix the mount's.
    priors = tuple(
        ParameterPrior(
            parameter=f"base_T_target.translation_{a}",
            value=float(cell.target_pose.translation[k]),
            std=5e-5,
        )
        for k, a in enumerate("xyz")
    )
    fixed = calibrate_dataset(_dataset(cell, priors))
    assert isinstance(fixed.refinement, BundleResult)
    assert fixed.refinement.unobservable == ()
    # Each translation is right within 4 of its reported 1-sigma (0.07 / 0.16 / 0.06 mm: the
    # prior's 0.05 mm and the rotation's lever; measured 0.24-0.32 sigma).
    _, t = _errors(fixed.mount, cell.mount)
    assert np.all(np.abs(t) < SIGMA_BOUND * fixed.std_translation_m), t / fixed.std_translation_m


def test_a_prior_on_six_dof_data_pulls() -> None:
    cell = _cell(Setup.EYE_IN_HAND, EPSON_GX4_C351S)
    # Tilt every flange pose about its own x and y axes: the motions become 6-DOF.
    rng = np.random.default_rng(5)
    tilted = [
        p @ Pose.from_rotvec([*rng.normal(0.0, 0.2, 2), 0.0], np.zeros(3))
        for p in cell.base_T_flange
    ]
    cams = [
        Pose.from_rotvec(rng.normal(0.0, 2e-4, 3), rng.normal(0.0, 2e-4, 3))
        @ (p @ cell.mount).inverse()
        @ cell.target_pose
        for p in tilted
    ]
    frames = tuple(
        Frame(base_T_flange=p, camera_T_target=c) for p, c in zip(tilted, cams, strict=True)
    )
    dataset = Dataset(setup=Setup.EYE_IN_HAND, target=None, frames=frames)
    free = calibrate_dataset(dataset)
    assert isinstance(free.refinement, BundleResult)
    assert free.refinement.motion_class is MotionClass.SIX_DOF
    assert free.refinement.unobservable == ()
    value = float(cell.mount.translation[2]) + 0.01
    pulled = calibrate_dataset(
        dataset,
        CalibrationOptions(
            bundle=BundleOptions(
                priors=(
                    ParameterPrior(
                        parameter="flange_T_camera.translation_z", value=value, std=1e-6
                    ),
                )
            )
        ),
    )
    assert abs(float(pulled.mount.translation[2]) - value) < 1e-4
    assert abs(float(free.mount.translation[2]) - value) > 9e-3
    assert isinstance(pulled.refinement, BundleResult)
    assert pulled.refinement.std_trans_m[2] < 3e-6  # the prior, scaled by the jackknife


def test_prior_text_and_objects_parse_and_refuse_clearly() -> None:
    p = prior_from_text("base_T_target.translation_z=0.012+-0.0005")
    assert (p.parameter, p.value, p.std) == ("base_T_target.translation_z", 0.012, 0.0005)
    r = prior_from_text("flange_T_camera.rotation_x=-1.5+-0.1")
    assert r.value == pytest.approx(np.deg2rad(-1.5))
    assert r.std == pytest.approx(np.deg2rad(0.1))
    with pytest.raises(InvalidInputError, match=r"^--prior: expected NAME=VALUE\+-STD"):
        prior_from_text("base_T_target.translation_z=0.012")
    with pytest.raises(InvalidInputError, match=r"transform one of flange_T_camera.*got 'tool_T_x"):
        prior_from_text("tool_T_x.translation_z=0+-1")
    with pytest.raises(InvalidInputError, match=r"std_m: expected > 0, got -0.001"):
        prior_from_text("base_T_target.translation_z=0+--0.001")
    with pytest.raises(InvalidInputError, match=r"^priors\[0\].std_m: missing"):
        priors_from_values([{"parameter": "base_T_target.translation_z", "value_m": 0.01}])
    with pytest.raises(InvalidInputError, match=r"expected keys parameter, value_deg, std_deg"):
        priors_from_values([{"parameter": "base_T_target.rotation_z", "value_m": 0, "std_m": 1}])
    with pytest.raises(InvalidInputError, match=r"one prior per parameter, got .* twice"):
        priors_from_values(["base_T_target.translation_z=0+-1", "base_T_target.translation_z=0+-2"])
    with pytest.raises(InvalidInputError, match=r"prior parameter: expected <transform>"):
        ParameterPrior(parameter="base_T_target.translation_q", value=0.0, std=1.0)


def test_prior_of_the_other_setup_is_refused() -> None:
    cell = _cell(Setup.EYE_IN_HAND, EPSON_GX4_C351S)
    prior = ParameterPrior(parameter="flange_T_target.translation_z", value=0.0, std=1e-3)
    with pytest.raises(InvalidInputError, match=r"flange_T_target is not solved in a eye-in-hand"):
        calibrate_dataset(_dataset(cell, (prior,)))


def test_priors_in_the_data_set_and_on_the_command_line() -> None:
    cell = _cell(Setup.EYE_IN_HAND, EPSON_GX4_C351S)
    given = (
        ParameterPrior(parameter="base_T_target.translation_z", value=0.01, std=1e-3),
        ParameterPrior(parameter="base_T_target.translation_x", value=0.2, std=1e-3),
    )
    doc = dataset_to_dict(_dataset(cell, given))
    assert doc["priors"][0] == {
        "parameter": "base_T_target.translation_z",
        "value_m": 0.01,
        "std_m": 1e-3,
    }
    back = dataset_from_dict(doc, root=None)
    assert back.priors == given
    with pytest.raises(InvalidInputError, match=r"^priors\[0\].parameter: expected"):
        dataset_from_dict(
            {**doc, "priors": [{"parameter": "z", "value_m": 0, "std_m": 1}]}, root=None
        )
    # CLI priors override the data set's of the same name and add to the others.
    options = options_from_values(
        {"priors": ["base_T_target.translation_z=0.012+-0.0005"]}, name=flag_name
    )
    prepared = prepare_dataset(back)
    assert prepared.priors == given
    merged = fit_options(prepared, options).bundle.priors
    assert [(p.parameter, p.value) for p in merged] == [
        ("base_T_target.translation_x", 0.2),
        ("base_T_target.translation_z", 0.012),
    ]
    assert options_from_values(options_to_values(options)) == options
    with pytest.raises(InvalidInputError, match=r"^--prior\[0\]: expected NAME=VALUE"):
        options_from_values({"priors": ["nonsense"]}, name=flag_name)
