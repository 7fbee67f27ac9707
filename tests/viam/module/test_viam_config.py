"""validate_config of the four models: every attribute missing, mistyped, out of range."""

from __future__ import annotations

import math
from typing import Any

import pytest

from handeye.calibration import Solver
from handeye.choices import Method, Setup
from handeye.errors import ConfigError
from handeye.viam.module.hand_eye_config import HandEyeConfig, PoseSelection
from handeye.viam.module.service import (
    CameraCalibration,
    CharucoTracker,
    ChessboardTracker,
    HandEyeCalibration,
)
from helpers.viam_sim import component_config, hand_eye_attributes, tracker_attributes

POSE = {"x": 100, "y": 200, "z": 300, "o_x": 0, "o_y": 0, "o_z": 1, "theta": 0}
SAMPLING = {
    "workspace_bounds": {
        "x": {"min": 200, "max": 600},
        "y": {"min": -300, "max": 300},
        "z": {"min": 200, "max": 500},
    },
    "look_at_point": [400, 0, 0],
}


def _validate(model: Any, attrs: dict[str, Any]) -> tuple[Any, Any]:
    api = (
        "rdk:component:pose_tracker"
        if model in (ChessboardTracker, CharucoTracker)
        else "rdk:service:generic"
    )
    return model.validate_config(component_config("x", api, str(model.MODEL), attrs))


def _without(attrs: dict[str, Any], key: str) -> dict[str, Any]:
    return {k: v for k, v in attrs.items() if k != key}


# ---- chessboard tracker -------------------------------------------------------------------


def test_config_chessboard_valid_returns_the_camera_dependency():
    assert _validate(ChessboardTracker, tracker_attributes()) == (["cam"], [])


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            {"camera_name": None},
            r"Missing required camera_name attribute\. Expected the camera component's name",
        ),
        ({"camera_name": 12}, r"'camera_name' must be a non-empty string .*, got 12\.0"),
        ({"pattern_size": None}, r"Missing required pattern_size attribute\."),
        ({"pattern_size": [9]}, r"'pattern_size' must be a list of 2 integers .*, got \[9\.0\]"),
        ({"pattern_size": "9x6"}, r"'pattern_size' must be a list of 2 integers .*, got '9x6'"),
        (
            {"pattern_size": [9.5, 6]},
            r"'pattern_size' must be a list of 2 integers .*, got \[9\.5, 6\.0\]",
        ),
        ({"pattern_size": [1, 6]}, r"'pattern_size' must have both counts >= 2 .*, got \[1, 6\]"),
        (
            {"square_size_mm": None},
            r"Missing required square_size_mm attribute\. Expected a number \(millimetres\)",
        ),
        ({"square_size_mm": -3}, r"'square_size_mm' must be > 0 \(millimetres\), got -3\.0"),
        (
            {"square_size_mm": "big"},
            r"'square_size_mm' must be a number \(millimetres\), got 'big'",
        ),
    ],
)
def test_config_chessboard_rejects(change, match):
    attrs = tracker_attributes()
    for key, value in change.items():
        if value is None:
            attrs.pop(key)
        else:
            attrs[key] = value
    with pytest.raises(ConfigError, match=match):
        _validate(ChessboardTracker, attrs)


GOOD_INTRINSICS = {
    "K": {"fx": 900, "fy": 900, "cx": 640, "cy": 360},
    "dist": {"k1": 0.0, "k2": 0.0, "k3": 0.0, "p1": 0.0, "p2": 0.0},
}


@pytest.mark.parametrize(
    ("intrinsics", "match"),
    [
        ("yes", r"'camera_intrinsics' must be a dict with K"),
        ({"dist": GOOD_INTRINSICS["dist"]}, r"Missing required K for camera intrinsics\."),
        (
            {"K": {"fy": 1, "cx": 1, "cy": 1}, "dist": GOOD_INTRINSICS["dist"]},
            r"Missing required key fx for K camera intrinsics\.",
        ),
        (
            {"K": {**GOOD_INTRINSICS["K"], "cy": "c"}, "dist": GOOD_INTRINSICS["dist"]},
            r"'camera_intrinsics\.K\.cy' must be a number \(pixels\), got 'c'",
        ),
        (
            {"K": {**GOOD_INTRINSICS["K"], "fx": 0}, "dist": GOOD_INTRINSICS["dist"]},
            r"'camera_intrinsics\.K\.fx' must be > 0 \(pixels\), got 0\.0",
        ),
        ({"K": GOOD_INTRINSICS["K"]}, r"Missing required dist for camera intrinsics\."),
        (
            {"K": GOOD_INTRINSICS["K"], "dist": {"k1": 0, "k2": 0, "p1": 0, "p2": 0}},
            r"Missing required key k3 for dist camera intrinsics\.",
        ),
        (
            {"K": GOOD_INTRINSICS["K"], "dist": {**GOOD_INTRINSICS["dist"], "p2": [1]}},
            r"'camera_intrinsics\.dist\.p2' must be a number, got \[1\.0\]",
        ),
    ],
)
def test_config_chessboard_camera_intrinsics_checks_every_key(intrinsics, match):
    with pytest.raises(ConfigError, match=match):
        _validate(ChessboardTracker, tracker_attributes(camera_intrinsics=intrinsics))


def test_config_chessboard_accepts_valid_intrinsics():
    assert _validate(ChessboardTracker, tracker_attributes(camera_intrinsics=GOOD_INTRINSICS)) == (
        ["cam"],
        [],
    )


# ---- ChArUco tracker ----------------------------------------------------------------------

CHARUCO = {
    "camera_name": "cam",
    "squares_x": 7,
    "squares_y": 5,
    "square_size_mm": 30,
    "marker_size_mm": 22,
}


def test_config_charuco_valid_and_defaults():
    assert _validate(CharucoTracker, CHARUCO) == (["cam"], [])


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"squares_x": None}, r"Missing required squares_x attribute\."),
        ({"squares_y": None}, r"Missing required squares_y attribute\."),
        ({"square_size_mm": None}, r"Missing required square_size_mm attribute\."),
        ({"marker_size_mm": None}, r"Missing required marker_size_mm attribute\."),
        ({"squares_x": 1}, r"'squares_x' must be >= 2 \(squares\), got 1\.0"),
        (
            {"marker_size_mm": 30},
            r"marker_size_mm must be smaller than square_size_mm\. Expected < 30 mm, got 30 mm",
        ),
        ({"dictionary": "DICT_9X9_1"}, r"'dictionary': .*DICT_9X9_1"),
        (
            {"squares_x": 12, "squares_y": 9},
            r"12x9 squares need 54 markers, DICT_4X4_50 has only 50",
        ),
        ({"legacy_pattern": "no"}, r"'legacy_pattern' must be true or false, got 'no'"),
    ],
)
def test_config_charuco_rejects(change, match):
    attrs = dict(CHARUCO)
    for key, value in change.items():
        if value is None:
            attrs.pop(key)
        else:
            attrs[key] = value
    with pytest.raises(ConfigError, match=match):
        _validate(CharucoTracker, attrs)


# ---- camera calibration -------------------------------------------------------------------


def test_config_camera_calibration_needs_pattern_and_square():
    assert _validate(CameraCalibration, {"pattern_size": [9, 6], "square_size_mm": 21}) == ([], [])
    with pytest.raises(ConfigError, match=r"Missing required pattern_size attribute\."):
        _validate(CameraCalibration, {"square_size_mm": 21})
    with pytest.raises(ConfigError, match=r"Missing required square_size_mm attribute\."):
        _validate(CameraCalibration, {"pattern_size": [9, 6]})


# ---- hand-eye -----------------------------------------------------------------------------


def _hand_eye(**overrides: Any) -> dict[str, Any]:
    return hand_eye_attributes(poses=[POSE, {**POSE, "theta": 45}], **overrides)


def test_config_hand_eye_valid_dependencies_and_parsing():
    assert _validate(HandEyeCalibration, _hand_eye(motion="motion")) == (
        ["arm", "tracker"],
        ["motion"],
    )
    config = HandEyeConfig.from_struct(
        component_config("h", "rdk:service:generic", "x:y:z", _hand_eye(solver="bundle")).attributes
    )
    assert config.calibration_type is Setup.EYE_IN_HAND
    assert config.method is Method.PARK
    assert config.solver is Solver.BUNDLE
    assert config.pose_selection is PoseSelection.MANUAL
    assert config.poses[1].translation.tolist() == pytest.approx([0.1, 0.2, 0.3])
    assert config.camera_retry_attempts == 5


def test_config_hand_eye_bundle_options_are_the_cli_options():
    config = HandEyeConfig.from_struct(
        _hand_eye(solver="bundle", robot_noise_mm=0.2, robot_noise_deg=0.02, refine_intrinsics=True)
    )
    options = config.calibration_options
    assert options.solver is Solver.BUNDLE
    assert options.method is Method.PARK
    assert options.bundle.robot_trans_noise_m == pytest.approx(2e-4)
    assert options.bundle.robot_rot_noise_rad == pytest.approx(math.radians(0.02))
    assert options.bundle.refine_intrinsics is True
    assert options.bundle.reject_outliers is True
    with pytest.raises(ConfigError, match=r"^'robot_noise_mm': expected >= 0 mm, got -1"):
        HandEyeConfig.from_struct(_hand_eye(robot_noise_mm=-1))
    with pytest.raises(ConfigError, match=r"^'keep_outliers': expected true or false, got 'yes'"):
        HandEyeConfig.from_struct(_hand_eye(keep_outliers="yes"))
    assert options.bundle.target_scale_std == pytest.approx(0.002)  # a printed target's
    exact = HandEyeConfig.from_struct(_hand_eye(solver="bundle", target_scale_pct=0.05))
    assert exact.calibration_options.bundle.target_scale_std == pytest.approx(5e-4)
    with pytest.raises(ConfigError, match=r"^'target_scale_pct': expected a percentage below 100"):
        HandEyeConfig.from_struct(_hand_eye(target_scale_pct=100))
    with pytest.raises(ConfigError, match=r"^'target_scale_pct': expected >= 0 % of the target"):
        HandEyeConfig.from_struct(_hand_eye(target_scale_pct=-1))


def test_config_hand_eye_robot_model_and_kinematics():
    config = HandEyeConfig.from_struct(
        _hand_eye(solver="bundle", robot_model="ur5e", kinematics="joint-offsets")
    )
    assert config.robot_model == "ur5e"
    assert config.calibration_options.bundle.kinematics == "joint-offsets"
    assert HandEyeConfig.from_struct(_hand_eye()).robot_model is None
    with pytest.raises(ConfigError, match=r"^'robot_model' must be one of \['ur3e'"):
        HandEyeConfig.from_struct(_hand_eye(robot_model="ur99"))
    with pytest.raises(ConfigError, match=r"^'kinematics': expected one of auto, none"):
        HandEyeConfig.from_struct(_hand_eye(kinematics="all"))


def test_config_hand_eye_priors_take_the_cli_text_or_objects():
    config = HandEyeConfig.from_struct(
        _hand_eye(
            solver="bundle",
            priors=[
                "flange_T_camera.translation_z=0.0303+-0.0005",
                {"parameter": "base_T_target.rotation_x", "value_deg": 1.5, "std_deg": 0.2},
            ],
        )
    )
    (z, rx) = config.bundle.priors
    assert (z.parameter, z.value, z.std) == ("flange_T_camera.translation_z", 0.0303, 0.0005)
    assert rx.parameter == "base_T_target.rotation_x"
    assert rx.value == pytest.approx(math.radians(1.5))
    with pytest.raises(ConfigError, match=r"^'priors'\[0\]: expected NAME=VALUE\+-STD"):
        HandEyeConfig.from_struct(_hand_eye(solver="bundle", priors=["camera height 3 cm"]))
    with pytest.raises(ConfigError, match=r"^'priors': expected a list of priors"):
        HandEyeConfig.from_struct(_hand_eye(solver="bundle", priors="x=1+-1"))


@pytest.mark.parametrize("kinematics", ["auto", "none"])
def test_config_hand_eye_kinematics_auto_or_none_need_no_robot_model(kinematics):
    config = HandEyeConfig.from_struct(_hand_eye(solver="bundle", kinematics=kinematics))
    assert config.calibration_options.bundle.kinematics == kinematics


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            {"solver": "bundle", "kinematics": "dh"},
            r"^'kinematics': 'dh' calibrates the arm's kinematics .* set 'robot_model' \(one of "
            r"\['ur3e'.*got no 'robot_model'$",
        ),
        (
            {"solver": "bundle", "kinematics": "joint-offsets"},
            r"^'kinematics': 'joint-offsets' .* needs the arm's model",
        ),
        (
            {"solver": "hybrid", "kinematics": "dh", "robot_model": "ur5e"},
            r"^'kinematics': 'dh' is estimated by the 'bundle' solver, got solver 'hybrid'",
        ),
    ],
)
def test_config_hand_eye_kinematic_calibration_needs_robot_model_and_bundle(change, match):
    with pytest.raises(ConfigError, match=match):
        HandEyeConfig.from_struct(_hand_eye(**change))


def test_config_hand_eye_defaults_follow_the_reference_module():
    attrs = _hand_eye()
    for key in ("sleep_seconds", "camera_retry_sleep_seconds"):
        attrs.pop(key)
    config = HandEyeConfig.from_struct(attrs)
    assert config.sleep_seconds == 2.0
    assert config.camera_retry_sleep_seconds == 1.0
    assert config.solver is Solver.OPENCV
    assert config.use_motion_service_for_poses is False
    assert config.body_names == []


def test_config_hand_eye_poses_win_over_joint_positions():
    config = HandEyeConfig.from_struct(_hand_eye(joint_positions=[[0, 0, 0, 0, 0, 0]]))
    assert len(config.positions) == 2


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"arm_name": None}, r"Missing required arm_name attribute\."),
        ({"arm_name": ["a"]}, r"'arm_name' must be a non-empty string"),
        (
            {"pose_selection": "random"},
            r"'random' is not a valid pose_selection; must be one of \['manual', 'auto'\]\.",
        ),
        (
            {"pose_selection": "auto", "motion": "motion"},
            r"'pose_sampling' must be provided as a dict when pose_selection='auto'\. Got None",
        ),
        (
            {
                "pose_selection": "auto",
                "motion": "motion",
                "pose_sampling": {**SAMPLING, "look_at_point": [1, 2]},
            },
            r"'pose_sampling\.look_at_point' must be a length-3 list",
        ),
        (
            {
                "pose_selection": "auto",
                "motion": "motion",
                "pose_sampling": {
                    **SAMPLING,
                    "workspace_bounds": {
                        "x": {"min": 5, "max": 5},
                        "y": {"min": 0, "max": 1},
                        "z": {"min": 0, "max": 1},
                    },
                },
            },
            r"workspace_bounds\['x'\]' must have min < max",
        ),
        (
            {"poses": None},
            r"Must provide either joint_positions or poses attribute \(or set pose_selection='auto'\)\. Got none\.",
        ),
        ({"poses": []}, r"Must provide either joint_positions or poses .* Got empty lists\."),
        (
            {"poses": None, "joint_positions": "home"},
            r"'joint_positions' must be a list of lists of joint angles \(radians\), got 'home'",
        ),
        (
            {"poses": None, "joint_positions": [[0, 1], 3]},
            r"'joint_positions\[1\]' must be a non-empty list of joint angles",
        ),
        (
            {"poses": None, "joint_positions": [[0, 1], [0, 1, 2]]},
            r"'joint_positions\[1\]' must have 2 joint angles like joint_positions\[0\], got 3",
        ),
        (
            {"poses": None, "joint_positions": [[0, "a"]]},
            r"'joint_positions\[0\]' must be a non-empty list",
        ),
        ({"poses": {"x": 1}}, r"'poses' must be a list of poses"),
        ({"poses": [POSE, 7]}, r"'poses\[1\]' must be a pose \{x, y, z \(mm\)"),
        ({"poses": [{**POSE, "z": "high"}]}, r"'poses\[0\]'\.z: expected a number, got 'high'"),
        ({"poses": [{**POSE, "o_z": 0}]}, r"'poses\[0\]': expected a non-zero orientation vector"),
        ({"pose_tracker": None}, r"Missing required pose_tracker attribute\."),
        ({"calibration_type": None}, r"Missing required calibration_type attribute\."),
        (
            {"calibration_type": "hand-in-eye"},
            r"hand-in-eye is not an available calibration\. Expected one of \['eye-in-hand', 'eye-to-hand'\]",
        ),
        (
            {"method": None},
            r"None is not an available method for calibration\. Expected one of \['CALIB_HAND_EYE_TSAI'",
        ),
        (
            {"method": "CALIB_HAND_EYE_SHAH"},
            r"CALIB_HAND_EYE_SHAH is not an available method for calibration\.",
        ),
        (
            {"solver": "magic"},
            r"'magic' is not a valid solver; must be one of \['opencv', 'hybrid', 'reprojection', 'bundle'\]\.",
        ),
        ({"body_name": 3}, r"'body_name' must be a string, got <class 'float'> \(3\.0\)"),
        (
            {"motion": 5},
            r"'motion' must be a non-empty string \(the motion service's name\), got 5\.0",
        ),
        (
            {"use_motion_service_for_poses": True},
            r"'use_motion_service_for_poses' is set to true but 'motion' is not configured\.",
        ),
        (
            {"use_motion_service_for_poses": "yes", "motion": "motion"},
            r"'use_motion_service_for_poses' must be true or false, got 'yes'",
        ),
        (
            {"pose_selection": "auto", "pose_sampling": SAMPLING},
            r"'pose_selection=\"auto\"' requires a 'motion' service for reachability validation\.",
        ),
        ({"sleep_seconds": -1}, r"'sleep_seconds' must be >= 0 \(seconds\), got -1\.0"),
        ({"sleep_seconds": "slow"}, r"'sleep_seconds' must be a number \(seconds\), got 'slow'"),
        (
            {"camera_retry_attempts": 0},
            r"'camera_retry_attempts' must be >= 1 \(tries per pose\), got 0\.0",
        ),
        (
            {"camera_retry_attempts": 2.5},
            r"'camera_retry_attempts' must be an integer \(tries per pose\), got 2\.5",
        ),
        (
            {"camera_retry_sleep_seconds": -0.5},
            r"'camera_retry_sleep_seconds' must be >= 0 \(seconds\), got -0\.5",
        ),
    ],
)
def test_config_hand_eye_rejects(change, match):
    attrs = _hand_eye()
    for key, value in change.items():
        if value is None:
            attrs.pop(key, None)
        else:
            attrs[key] = value
    with pytest.raises(ConfigError, match=match):
        _validate(HandEyeCalibration, attrs)


def test_config_hand_eye_auto_mode_ignores_manual_positions():
    attrs = _without(
        _hand_eye(
            pose_selection="auto",
            motion="motion",
            pose_sampling={**SAMPLING, "n_poses": 7, "seed": 3},
        ),
        "poses",
    )
    config = HandEyeConfig.from_struct(attrs)
    assert config.pose_selection is PoseSelection.AUTO
    assert config.pose_sampling is not None
    assert config.pose_sampling.n_poses == 7
    assert config.pose_sampling.seed == 3
    assert config.pose_sampling.look_at_point_m.tolist() == pytest.approx([0.4, 0.0, 0.0])
    assert config.pose_sampling.roll_range_rad == pytest.approx((-math.pi, math.pi))


@pytest.mark.parametrize(
    ("name", "method"),
    [
        ("CALIB_HAND_EYE_TSAI", Method.TSAI),
        ("CALIB_HAND_EYE_PARK", Method.PARK),
        ("CALIB_HAND_EYE_HORAUD", Method.HORAUD),
        ("CALIB_HAND_EYE_ANDREFF", Method.ANDREFF),
        ("CALIB_HAND_EYE_DANIILIDIS", Method.DANIILIDIS),
    ],
)
def test_config_hand_eye_accepts_every_opencv_method(name, method):
    config = HandEyeConfig.from_struct(_hand_eye(method=name))
    assert config.method is method
    assert config.method_name == name


def test_config_hand_eye_roll_reference_is_parsed_and_checked():
    sampling = {**SAMPLING, "roll_reference": [2, 0, 0], "roll_range_deg": [-30, 30]}
    attrs = _hand_eye(pose_selection="auto", motion="motion", pose_sampling=sampling)
    config = HandEyeConfig.from_struct(attrs)
    assert config.pose_sampling is not None
    assert config.pose_sampling.roll_reference.tolist() == [2.0, 0.0, 0.0]
    assert config.pose_sampling.roll_range_rad == pytest.approx((-math.pi / 6, math.pi / 6))
    bad = _hand_eye(
        pose_selection="auto",
        motion="motion",
        pose_sampling={**SAMPLING, "roll_reference": [0, 0, 0]},
    )
    with pytest.raises(
        ConfigError, match=r"'pose_sampling\.roll_reference' must be a non-zero vector"
    ):
        _validate(HandEyeCalibration, bad)
    reversed_roll = _hand_eye(
        pose_selection="auto",
        motion="motion",
        pose_sampling={**SAMPLING, "roll_range_deg": [10, -10]},
    )
    with pytest.raises(ConfigError, match=r"'pose_sampling\.roll_range_deg' must have min <= max"):
        _validate(HandEyeCalibration, reversed_roll)


def test_config_hand_eye_poses_in_metres_are_named():
    metres = [{"x": 0.1, "y": 0.2, "z": 0.3, "o_x": 0, "o_y": 0, "o_z": 1, "theta": 0}] * 2
    with pytest.raises(
        ConfigError, match=r"'poses': every value is within 0.3 mm of zero; these look like metres"
    ):
        HandEyeConfig.from_struct(hand_eye_attributes(poses=metres))


def test_config_hand_eye_stop_when_is_the_cli_goal():
    config = HandEyeConfig.from_struct(
        _hand_eye(solver="bundle", stop_when={"sigma_mm": 0.1, "sigma_deg": 0.01})
    )
    assert config.stop_when is not None
    assert config.stop_when.translation_m == pytest.approx(1e-4)
    assert config.stop_when.rotation_rad == pytest.approx(math.radians(0.01))
    rule = config.stop_rule()
    assert rule is not None
    assert rule.options == config.calibration_options
    assert HandEyeConfig.from_struct(_hand_eye()).stop_rule() is None
    only_mm = HandEyeConfig.from_struct(_hand_eye(solver="bundle", stop_when={"sigma_mm": 0.2}))
    assert only_mm.stop_when is not None
    assert only_mm.stop_when.rotation_rad is None


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"stop_when": {"sigma_mm": 0.1}}, r"'stop_when' needs a solver .* got solver 'opencv'"),
        (
            {"solver": "bundle", "stop_when": {"sigma_mm": -1}},
            r"'stop_when.sigma_mm': expected a number > 0, got -1 \(mm\)",
        ),
        (  # 0.1 mm written in metres
            {"solver": "bundle", "stop_when": {"sigma_mm": 0.0001}},
            r"^'stop_when.sigma_mm': expected a 1-sigma goal from 0.001 to 100 mm, got 0.0001 mm "
            r"\(in metres\? 0.0001 m is 0.1 mm\)$",
        ),
        (
            {"solver": "bundle", "stop_when": {"sigma_mm": 500}},
            r"^'stop_when.sigma_mm': expected a 1-sigma goal from 0.001 to 100 mm, got 500 mm$",
        ),
        (  # 0.01 deg written in radians
            {"solver": "bundle", "stop_when": {"sigma_deg": 0.000175}},
            r"^'stop_when.sigma_deg': expected a 1-sigma goal from 0.0005 to 10 deg, got 0.000175 "
            r"deg \(in radians\? 0.000175 rad is 0.01 deg\)$",
        ),
        (
            {"solver": "bundle", "stop_when": {"sigma_mm": 0.1, "sigma_deg": 45}},
            r"^'stop_when.sigma_deg': expected a 1-sigma goal from 0.0005 to 10 deg, got 45 deg$",
        ),
        (
            {"solver": "bundle", "stop_when": {"mm": 0.1}},
            r"'stop_when' must be an object with 'sigma_mm'",
        ),
        (
            {"solver": "bundle", "stop_when": {}},
            r"^'stop_when': expected 'sigma_mm' \(mm\) and/or 'sigma_deg' \(deg\)",
        ),
    ],
)
def test_config_hand_eye_stop_when_rejects(change, match):
    with pytest.raises(ConfigError, match=match):
        HandEyeConfig.from_struct(_hand_eye(**change))


def test_config_hand_eye_adaptive_plan_needs_a_goal_and_a_known_plan():
    def auto(plan: object, **more: Any) -> dict[str, Any]:
        sampling = {**SAMPLING, "n_poses": 7, "seed": 3, "plan": plan}
        return _without(
            _hand_eye(pose_selection="auto", motion="motion", pose_sampling=sampling, **more),
            "poses",
        )

    config = HandEyeConfig.from_struct(
        auto("adaptive", solver="bundle", stop_when={"sigma_mm": 0.2})
    )
    assert config.pose_sampling is not None
    assert config.pose_sampling.plan == "adaptive"
    assert (
        HandEyeConfig.from_struct(
            _without(
                _hand_eye(pose_selection="auto", motion="motion", pose_sampling=SAMPLING), "poses"
            )
        ).pose_sampling.plan
        == "draws"
    )  # type: ignore[union-attr]
    with pytest.raises(ConfigError, match=r"^'pose_sampling.plan': 'adaptive' chooses each next"):
        HandEyeConfig.from_struct(auto("adaptive", solver="bundle"))
    with pytest.raises(
        ConfigError, match=r"^'pose_sampling.plan' must be one of 'draws', 'adaptive'"
    ):
        _validate(HandEyeCalibration, auto("best"))
