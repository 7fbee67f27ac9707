"""The one data path: options, stages, labels and the frame rule (`handeye.calibration`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import handeye
from handeye.calibration import (
    MIN_FRAMES,
    CalibrationOptions,
    NotEnoughFramesError,
    Solver,
    calibrate_dataset,
    calibrate_prepared,
    fit_prepared,
    require_frames,
)
from handeye.calibration.prepare import prepare_frames
from handeye.choices import Method
from handeye.data import Dataset, Frame
from handeye.errors import DegenerateMotionError, InvalidInputError
from handeye.io.options import flag_name, options_from_values, options_to_values
from handeye.io.results import calibration_document
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers.bundle import BundleOptions
from handeye.targets import Chessboard


def _prepared(scene):  # type: ignore[no-untyped-def]
    """The corner frames of a synthetic scene (its 9x6 board of 30 mm squares)."""
    return prepare_frames(
        setup=scene.setup,
        target=Chessboard((9, 6), 0.03),
        camera=scene.camera,
        base_T_flange=scene.base_T_flange,
        corners=scene.detections,
    )


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return make_scene(SceneConfig(n_frames=12, pixel_noise_px=0.3), rng=np.random.default_rng(8))


@pytest.fixture(scope="module")
def prepared(scene):  # type: ignore[no-untyped-def]
    return _prepared(scene)


def test_options_default_is_the_bundle_from_the_most_central_method() -> None:
    options = CalibrationOptions()
    assert options.solver is Solver.BUNDLE
    assert options.method is None
    assert options.method_name == "all"
    assert options.bundle == BundleOptions()
    assert CalibrationOptions(solver="opencv", method="calib_hand_eye_park").method is Method.PARK
    assert CalibrationOptions(method="all").method is None


def test_options_reject_a_method_of_the_other_family_and_bad_values() -> None:
    with pytest.raises(
        InvalidInputError, match=r"^method: SHAH is a robot-world method, but"
    ) as err:
        CalibrationOptions(solver="opencv", method="SHAH")
    assert err.value.field == "method"
    with pytest.raises(InvalidInputError, match=r"^method: TSAI is a hand-eye method, but solver"):
        CalibrationOptions(solver="robot-world", method="TSAI")
    with pytest.raises(InvalidInputError, match=r"^solver: expected one of bundle, opencv") as bad:
        CalibrationOptions(solver="magic")
    assert bad.value.field == "solver"
    with pytest.raises(InvalidInputError, match=r"^workers: expected an integer >= 1, got 0"):
        CalibrationOptions(workers=0)
    assert Solver.names()[0] == "bundle"


def test_edge_options_convert_units_once_and_name_the_flag() -> None:
    options = options_from_values(
        {
            "solver": "bundle",
            "method": "PARK",
            "robot_noise_mm": 0.2,
            "robot_noise_deg": 0.02,
            "pixel_noise_px": 0.4,
            "keep_outliers": True,
            "workers": 3,
        },
        name=flag_name,
    )
    assert options.bundle.robot_trans_noise_m == pytest.approx(2e-4)
    assert options.bundle.robot_rot_noise_rad == pytest.approx(math.radians(0.02))
    assert options.bundle.pixel_noise_px == 0.4
    assert options.bundle.reject_outliers is False
    assert options.workers == 3
    values = options_to_values(options)
    assert values["robot_noise_mm"] == pytest.approx(0.2)
    assert options_from_values(values) == options
    with pytest.raises(
        InvalidInputError, match=r"^--robot-noise-deg: expected a number in degrees"
    ):
        options_from_values({"robot_noise_deg": "lots"}, name=flag_name)
    with pytest.raises(InvalidInputError, match=r"^--pixel-noise-px: expected > 0 pixels, got 0"):
        options_from_values({"pixel_noise_px": 0}, name=flag_name)
    with pytest.raises(InvalidInputError, match=r"^--method: SHAH is a robot-world method") as err:
        options_from_values({"solver": "opencv", "method": "SHAH"}, name=flag_name)
    assert err.value.field == "--method"


def test_the_frame_rule_is_one_rule() -> None:
    require_frames(MIN_FRAMES, what="frames", n_total=5)
    with pytest.raises(
        NotEnoughFramesError, match=r"^s: expected >= 3 kept frames, got 2 of 9 \(a; b\); go$"
    ):
        require_frames(2, what="kept frames", context="s", n_total=9, reasons=["a", "b"], hint="go")
    with pytest.raises(NotEnoughFramesError) as caught:
        require_frames(1, what="frames", n_total=4)
    assert (caught.value.n_used, caught.value.n_total) == (1, 4)
    assert isinstance(caught.value, DegenerateMotionError)
    assert isinstance(caught.value, InvalidInputError)


def test_calibrate_prepared_labels_the_result_and_the_start(prepared) -> None:  # type: ignore[no-untyped-def]
    bundle = calibrate_prepared(prepared)
    assert bundle.solver is Solver.BUNDLE
    assert bundle.start_method is bundle.method is not None
    assert bundle.result_label == "bundle"
    doc = calibration_document(bundle)
    assert (doc["result"], doc["solver"], doc["start_method"]) == (
        "bundle",
        "bundle",
        bundle.method.value,
    )
    assert doc["options"]["solver"] == "bundle"
    assert doc["covariance_inflation"] == {
        "rotation": bundle.refinement.covariance_inflation[0],
        "translation": bundle.refinement.covariance_inflation[1],
    }
    park = calibrate_prepared(prepared, CalibrationOptions(solver="opencv", method="PARK"))
    assert park.start_method is None
    assert park.result_label == "PARK (opencv)"
    assert calibration_document(park)["start_method"] is None
    assert park.mount.is_close(
        park.comparison.outcome(Method.PARK).result.mount, rot_tol_rad=0.0, trans_tol_m=0.0
    )
    assert not bundle.mount.is_close(park.mount, rot_tol_rad=1e-6, trans_tol_m=1e-6)


def test_calibrate_prepared_is_fit_then_assess(prepared) -> None:  # type: ignore[no-untyped-def]
    options = CalibrationOptions(bundle=BundleOptions(robot_trans_noise_m=1e-4))
    fit = fit_prepared(prepared, options)
    cal = calibrate_prepared(prepared, options)
    assert cal.options is options
    assert cal.mount.is_close(fit.mount, rot_tol_rad=1e-12, trans_tol_m=1e-12)
    assert cal.refinement.noise.robot_trans_noise_m == pytest.approx(1e-4)
    assert "robot_trans_noise_m" not in cal.refinement.noise_estimated


def test_calibrate_dataset_is_the_front_ends_call(scene) -> None:  # type: ignore[no-untyped-def]
    dataset = Dataset(
        setup=scene.setup,
        target=Chessboard((9, 6), 0.03),
        camera=scene.camera,
        frames=tuple(
            Frame(base_T_flange=g, corners=d)
            for g, d in zip(scene.base_T_flange, scene.detections, strict=True)
        ),
    )
    cal = calibrate_dataset(dataset, CalibrationOptions(solver="opencv", method="TSAI"))
    assert cal.method is Method.TSAI
    assert cal.mount.translation_distance_to(scene.mount) < 5e-3
    small = dataclasses.replace(dataset, frames=dataset.frames[:2])
    with pytest.raises(NotEnoughFramesError, match=r"expected >= 3 usable frames, got 2 of 2"):
        calibrate_dataset(small)


def test_facade_method_alone_returns_that_method(scene) -> None:  # type: ignore[no-untyped-def]
    kwargs = {
        "base_T_flange": scene.base_T_flange,
        "corners": scene.detections,
        "target": "chessboard:9x6:0.03",
        "camera": scene.camera,
    }
    park = handeye.calibrate(method="PARK", **kwargs)
    assert (park.solver, park.method) == (Solver.OPENCV, Method.PARK)
    shah = handeye.calibrate(method="SHAH", **kwargs)
    assert shah.solver is Solver.ROBOT_WORLD
    started = handeye.calibrate(method="PARK", solver="bundle", **kwargs)
    assert (started.solver, started.start_method) == (Solver.BUNDLE, Method.PARK)
    assert handeye.calibrate(**kwargs).solver is Solver.BUNDLE
    with pytest.raises(InvalidInputError, match="either options or solver/method"):
        handeye.calibrate(method="PARK", options=CalibrationOptions(), **kwargs)


def test_setup_names_read_the_mount_and_refuse_the_other_setup(prepared) -> None:  # type: ignore[no-untyped-def]
    cal = calibrate_prepared(prepared, CalibrationOptions(solver="opencv", method="PARK"))
    assert cal.flange_T_camera is cal.mount
    assert cal.base_T_target is cal.target_pose
    with pytest.raises(InvalidInputError, match=r"^base_T_camera: not defined for an eye-in-hand"):
        _ = cal.base_T_camera
    with pytest.raises(InvalidInputError, match=r"^flange_T_target: not defined for an eye-in-h"):
        _ = cal.flange_T_target
    assert "camera pose of an eye-in-hand" in (type(cal).flange_T_camera.__doc__ or "")


def test_closed_form_starts_use_at_most_start_max_frames_and_results_use_all() -> None:
    from handeye.solvers.chain import START_MAX_FRAMES, spread_indices

    assert spread_indices(5, 10) == [0, 1, 2, 3, 4]
    spread = spread_indices(1000)
    assert len(spread) == START_MAX_FRAMES
    assert spread[0] == 0
    assert spread[-1] == 999
    assert max(np.diff(spread)) - min(np.diff(spread)) <= 1  # evenly spread
    big = make_scene(SceneConfig(n_frames=130, pixel_noise_px=0.3), rng=np.random.default_rng(9))
    frames = _prepared(big)
    # A refining solver starts from closed forms on 100 frames, then refines on all 130.
    hybrid = fit_prepared(frames, CalibrationOptions(solver=Solver.HYBRID))
    assert hybrid.comparison.n_frames == START_MAX_FRAMES
    assert sum(hybrid.in_fit) == 130
    assert hybrid.mount.translation_distance_to(big.mount) < 1e-3
    # A closed form that is the result uses every frame.
    park = fit_prepared(frames, CalibrationOptions(solver=Solver.OPENCV, method=Method.PARK))
    assert park.comparison.n_frames == 130


def test_verdict_checks_held_out_frames_against_the_error_bar() -> None:
    """GOOD needs the held-out corners to agree with what the noise model predicts."""
    from handeye.calibration import assess
    from handeye.calibration.assess import HELDOUT_AGREEMENT_MAX

    scene = make_scene(
        SceneConfig(n_frames=12, pixel_noise_px=0.3, robot_trans_noise_m=2e-4),
        rng=np.random.default_rng(3),
    )
    prepared = _prepared(scene)
    fit = fit_prepared(prepared)
    bundle = fit.refinement
    # Random robot noise: the held-out corners agree with the prediction (a ratio near 1).
    ratio = (bundle.heldout_rmse_px / bundle.expected_heldout_rmse_px) ** 2
    assert 0.5 < ratio < 2.0
    good = assess(prepared, fit)
    assert "held-out corners" in good.verdict
    assert "explained by the noise model" in good.verdict
    # Independent robot noise: the correlated model finds no error shared by neighbours, and
    # the verdict says that an error common to every pose would not show.
    assert bundle.robot_error_field is not None
    assert bundle.robot_error_field.weight < 0.5
    assert "an error common to every pose would not show" in good.verdict
    # Held-out corners far worse than predicted make the verdict CHECK.
    worse = bundle.expected_heldout_rmse_px * math.sqrt(HELDOUT_AGREEMENT_MAX * 1.5)
    bad_fit = dataclasses.replace(
        fit, refinement=dataclasses.replace(bundle, heldout_rmse_px=worse)
    )
    bad = assess(prepared, bad_fit)
    assert bad.verdict.startswith("CHECK")
    assert "held-out frames disagree more than the error bar allows" in bad.verdict
