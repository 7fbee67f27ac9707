"""The hand-eye calibration service's commands, in process, on simulated SDK resources."""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.errors import ConfigError, HandEyeError, SolverError
from handeye.geometry import Pose
from handeye.viam.convert import pose_to_viam, viam_pose_dict
from handeye.viam.module.run import RESULT_FILE, CalibrationCancelledError
from handeye.viam.module.service import ChessboardTracker, HandEyeCalibration
from helpers.viam_sim import (
    ARM,
    MOTION,
    REFERENCE_POSE_SAMPLING,
    TRACKER,
    ForeignTracker,
    SimCell,
    component_config,
    frame_pose,
    hand_eye_attributes,
    interrupt_move,
    make_cell,
    sampling_around,
    tracker_attributes,
)

MODEL = "handeye:calibration:hand_eye_calibration"
FAR_POSE = {"x": 5000, "y": 0, "z": 0, "o_x": 0, "o_y": 0, "o_z": 1, "theta": 0}


@pytest.fixture(autouse=True)
def data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("VIAM_MODULE_DATA", str(tmp_path / "module-data"))
    return tmp_path / "module-data"


def _tracker(cell: SimCell) -> ChessboardTracker:
    config = component_config(
        TRACKER,
        "rdk:component:pose_tracker",
        "handeye:calibration:chessboard",
        tracker_attributes(),
    )
    return ChessboardTracker.new(config, cell.dependencies())


def _service(cell: SimCell, *, tracker: Any = None, **attrs: Any) -> HandEyeCalibration:
    attributes = hand_eye_attributes(cell, **attrs)
    attributes = {k: v for k, v in attributes.items() if v is not None}
    config = component_config("hand-eye", "rdk:service:generic", MODEL, attributes)
    return HandEyeCalibration.new(
        config, cell.dependencies(tracker if tracker is not None else _tracker(cell))
    )


def _command(service: HandEyeCalibration, command: dict[str, Any]) -> dict[str, Any]:
    return dict(asyncio.run(service.do_command(command)))


def _run(service: HandEyeCalibration) -> dict[str, Any]:
    return _command(service, {"run_calibration": True})["run_calibration"]


def assert_plain_json(value: Any) -> None:
    """Only dict/list/str/int/float/bool, no inf or NaN (what a Struct carries), and no None:
    the SDK's client reads a Struct null as 0."""
    if isinstance(value, dict):
        for k, v in value.items():
            assert isinstance(k, str)
            assert_plain_json(v)
    elif isinstance(value, list):
        for v in value:
            assert_plain_json(v)
    else:
        assert type(value) in (str, int, float, bool), type(value)
        assert not (isinstance(value, float) and not math.isfinite(value))
    json.dumps(value, allow_nan=False)


def _error(result: dict[str, Any], truth: Pose) -> tuple[float, float]:
    estimate = frame_pose(result["frame"])
    return estimate.translation_distance_to(truth) * 1000.0, math.degrees(
        estimate.rotation_angle_to(truth)
    )


@pytest.fixture(scope="module")
def eye_in_hand() -> SimCell:
    return make_cell(seed=3, n_views=8)


# ---- run_calibration --------------------------------------------------------------------------


def test_hand_eye_run_motion_planning_mode_writes_a_session_and_recovers_the_mount(
    eye_in_hand, data_dir
):
    cell = eye_in_hand
    moves_before = cell.motion.moves
    service = _service(cell, motion=MOTION)
    result = _run(service)
    assert_plain_json(result)
    assert cell.motion.moves - moves_before == 8
    assert result["solver"] == "opencv"
    assert "refinement" not in result
    assert "auto_sampling" not in result
    assert "std" not in result
    assert result["frame"]["parent"] == ARM
    assert result["frame"]["orientation"]["type"] == "ov_degrees"
    assert set(result["frame"]["orientation"]["value"]) == {"x", "y", "z", "th"}
    trans_mm, rot_deg = _error(result, cell.scene.mount)
    assert trans_mm < 0.5
    assert rot_deg < 0.05
    summary = result["residuals"]["summary"]
    assert set(summary) == {
        "translation_mean_mm",
        "translation_max_mm",
        "rotation_mean_deg",
        "rotation_max_deg",
    }
    assert summary["translation_max_mm"] < 0.5
    assert [p["pose_index"] for p in result["residuals"]["per_pose"]] == list(range(1, 9))
    folder = Path(result["session_dir"])
    assert folder.parent == data_dir / "sessions"
    assert len(load_dataset(folder).frames) == 8
    assert json.loads((folder / RESULT_FILE).read_text()) == result
    assert result["skipped"] == []


def test_hand_eye_run_direct_pose_mode_uses_move_to_position(eye_in_hand):
    cell = eye_in_hand
    cell.arm.moves.clear()
    result = _run(_service(cell))
    assert cell.arm.moves == ["pose"] * 8
    trans_mm, rot_deg = _error(result, cell.scene.mount)
    assert trans_mm < 0.5
    assert rot_deg < 0.05


def test_hand_eye_run_joint_position_mode(eye_in_hand):
    cell = eye_in_hand
    cell.arm.moves.clear()
    result = _run(_service(cell, poses=None, joint_positions=cell.joint_positions))
    assert cell.arm.moves == ["joints"] * 8
    trans_mm, rot_deg = _error(result, cell.scene.mount)
    assert trans_mm < 0.5
    assert rot_deg < 0.05


@pytest.mark.parametrize("solver", ["hybrid", "reprojection", "bundle"])
def test_hand_eye_run_refining_solvers_report_refinement_and_only_the_bundle_an_error_bar(
    eye_in_hand, solver
):
    result = _run(_service(eye_in_hand, solver=solver, motion=MOTION))
    assert_plain_json(result)
    assert result["solver"] == solver
    refinement = result["refinement"]
    assert {"rmse_pixels", "per_pose_rmse_pixels", "iterations", "success", "message"} <= set(
        refinement
    )
    assert refinement["success"] is True
    assert refinement["rmse_pixels"] < 0.1
    assert len(refinement["per_pose_rmse_pixels"]) == 8
    trans_mm, rot_deg = _error(result, eye_in_hand.scene.mount)
    assert trans_mm < 0.05
    assert rot_deg < 0.02
    if solver != "bundle":
        # hybrid and reprojection trust the robot poses: a 1-sigma of the pixels alone left
        # their error out (13 of its own sigma off on the demo's arm), so none is given
        assert "std" not in result
        return
    # measured: 0.002 mm against a 0.0095 mm RSS 1-sigma, 0.0024 / 0.0021 deg
    std = result["std"]
    assert 0.0 < trans_mm <= 3.0 * float(np.linalg.norm(std["translation_mm"]))
    assert 0.0 < rot_deg <= 3.0 * float(np.linalg.norm(std["rotation_deg"]))


@pytest.mark.parametrize("method", ["CALIB_HAND_EYE_TSAI", "CALIB_HAND_EYE_DANIILIDIS"])
def test_hand_eye_run_opencv_uses_the_configured_method(eye_in_hand, method):
    result = _run(_service(eye_in_hand, method=method))
    assert result["method"] == method
    trans_mm, rot_deg = _error(result, eye_in_hand.scene.mount)
    assert trans_mm < 0.5
    assert rot_deg < 0.05


def test_hand_eye_run_eye_to_hand_reports_the_camera_in_the_arm_base():
    cell = make_cell(seed=4, setup=Setup.EYE_TO_HAND, n_views=8)
    result = _run(_service(cell, calibration_type="eye-to-hand", solver="bundle", motion=MOTION))
    assert result["frame"]["parent"] == f"{ARM}_origin"
    assert result["calibration_type"] == "eye-to-hand"
    trans_mm, rot_deg = _error(result, cell.scene.mount)
    assert trans_mm < 0.5
    assert rot_deg < 0.05


def test_hand_eye_run_auto_mode_samples_reachable_visible_poses():
    cell = make_cell(seed=3, n_views=1)
    sampling = sampling_around(
        cell, 60.0, n_poses=6, max_attempts=30, roll_range_deg=[-25, 25], seed=1
    )
    service = _service(
        cell,
        poses=None,
        pose_selection="auto",
        pose_sampling=sampling,
        motion=MOTION,
        solver="bundle",
    )
    result = _run(service)
    assert result["auto_sampling"] == {"requested_n_poses": 6, "captured_n_poses": 6}
    trans_mm, rot_deg = _error(result, cell.scene.mount)
    assert trans_mm < 1.0
    assert rot_deg < 0.1
    status = _command(service, {"get_status": True})["get_status"]
    assert status["kept"] == 6
    assert status["attempts"] >= 6
    assert status["pose_selection"] == "auto"


def test_hand_eye_run_reads_poses_from_the_motion_service_when_asked(eye_in_hand, monkeypatch):
    calls = {"n": 0}
    real = type(eye_in_hand.motion).get_pose

    async def counting(self: Any, *args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        return await real(self, *args, **kwargs)

    monkeypatch.setattr(type(eye_in_hand.motion), "get_pose", counting)
    _run(_service(eye_in_hand, motion=MOTION, use_motion_service_for_poses=True))
    assert calls["n"] == 8


def test_hand_eye_run_retries_camera_drop_outs():
    cell = make_cell(seed=3, n_views=4, fail_first=2)
    result = _run(_service(cell, camera_retry_attempts=3))
    assert result["skipped"] == []
    assert cell.camera.captures >= 2 + 4


def test_hand_eye_run_skips_with_reasons_and_needs_three_frames():
    # Capture 1 is the tracker's get_target, capture 2 the one at position 2.
    cell = make_cell(seed=3, n_views=4, fail_captures=[2])
    poses = [FAR_POSE, *cell.pose_dicts]
    result = _run(_service(cell, poses=poses, camera_retry_attempts=1))
    reasons = {s["position"]: s["reason"] for s in result["skipped"]}
    assert reasons[1] == "unreachable"  # direct arm move refused
    assert reasons[2] == "camera-error"  # the one drop-out, no retries
    assert result["n_poses_used"] == 3
    with_motion = _run(_service(cell, poses=[FAR_POSE, *cell.pose_dicts], motion=MOTION))
    assert with_motion["skipped"][0]["reason"] == "planning-failed"

    service = _service(cell, poses=[FAR_POSE, *cell.pose_dicts[:2]])
    with pytest.raises(
        SolverError, match=r"not enough valid measurements collected\. Got 2, need at least 3\."
    ):
        _run(service)
    status = _command(service, {"get_status": True})["get_status"]
    assert status["state"] == "failed"
    assert "Got 2, need at least 3" in status["error"]


class _HeldCamera:
    """The cell's camera, holding chosen captures until the test releases them.

    `get_images` call k (1-based) of a number in `holds` sets `reached[k]` and waits for
    `release[k]` (asyncio events on the test's loop, where the run's camera calls are made),
    so the run is at a known point while the test looks at it: no sleeps, no polling.
    """

    def __init__(self, camera: Any, monkeypatch: pytest.MonkeyPatch, holds: tuple[int, ...]):
        self.real = camera.get_images
        self.calls = 0
        self.reached = {k: asyncio.Event() for k in holds}
        self.release = {k: asyncio.Event() for k in holds}
        monkeypatch.setattr(camera, "get_images", self.get_images)

    async def get_images(self, *args: Any, **kwargs: Any) -> Any:
        self.calls += 1
        if self.calls in self.reached:
            self.reached[self.calls].set()
            await self.release[self.calls].wait()
        return await self.real(*args, **kwargs)

    async def held_at(self, k: int, run: asyncio.Task[Any]) -> None:
        """Wait until the run is inside capture k; fail if it ended first."""
        reached = asyncio.ensure_future(self.reached[k].wait())
        await asyncio.wait({reached, run}, return_when=asyncio.FIRST_COMPLETED)
        if not reached.done():
            reached.cancel()
            pytest.fail(f"the run ended before camera call {k}: {run.exception()!r}")


# The first camera call describes the target (phase 'starting'); call k >= 2 captures
# position k - 1, with k - 2 frames kept before it.


def test_hand_eye_get_status_reports_progress_while_running(eye_in_hand, monkeypatch):
    service = _service(eye_in_hand)

    async def scenario() -> list[dict[str, Any]]:
        held = _HeldCamera(eye_in_hand.camera, monkeypatch, holds=(3, 6))
        task = asyncio.create_task(service.do_command({"run_calibration": True}))
        seen = []
        for k in (3, 6):
            await held.held_at(k, task)
            seen.append(dict(await service.get_status()))
            if k == 3:
                with pytest.raises(HandEyeError, match="a calibration is already running"):
                    await service.do_command({"run_calibration": True})
            held.release[k].set()
        await task
        return seen

    at_3, at_6 = asyncio.run(scenario())
    for status, kept in ((at_3, 1), (at_6, 4)):
        assert (status["state"], status["phase"], status["kept"]) == ("running", "capturing", kept)
        assert status["n_poses"] == 8
        assert_plain_json(status)
    final = _command(service, {"get_status": True})["get_status"]
    assert final["state"] == "done"
    assert final["kept"] == 8
    assert final["session_dir"]
    assert_plain_json(final)


def test_hand_eye_close_cancels_a_running_calibration(eye_in_hand, monkeypatch):
    cell = eye_in_hand
    service = _service(cell)

    async def scenario() -> tuple[int, _HeldCamera]:
        held = _HeldCamera(cell.camera, monkeypatch, holds=(4,))
        task = asyncio.create_task(service.do_command({"run_calibration": True}))
        await held.held_at(4, task)  # capturing position 3
        moves = len(cell.arm.moves)
        await service.close()
        held.release[4].set()
        with pytest.raises(CalibrationCancelledError, match=r"calibration cancelled"):
            await task
        return moves, held

    moves, held = asyncio.run(scenario())
    # Stopped at its next call: no move and no capture after the one in flight at close().
    assert len(cell.arm.moves) == moves
    assert held.calls == 4
    status = service.status_reply()
    assert status["state"] == "failed"
    assert "calibration cancelled" in status["error"]


def test_hand_eye_session_folder_solves_offline(eye_in_hand, capsys, monkeypatch):
    result = _run(_service(eye_in_hand, solver="bundle"))
    capsys.readouterr()  # the SDK logger writes the service's log lines to stdout
    assert (
        cli_main.main(["-q", "solve", result["session_dir"], "--solver", "bundle", "--json"]) == 0
    )
    document = json.loads(capsys.readouterr().out)
    offline = Pose.from_matrix(document["flange_T_camera"])
    online = frame_pose(result["frame"])
    assert offline.translation_distance_to(online) < 1e-6
    assert offline.rotation_angle_to(online) < 1e-6


# ---- pose trackers that report poses only -------------------------------------------------------


def test_hand_eye_run_with_a_pose_only_tracker(eye_in_hand):
    foreign = ForeignTracker(TRACKER, _tracker(eye_in_hand))
    result = _run(_service(eye_in_hand, tracker=foreign, body_name="corner_0"))
    trans_mm, rot_deg = _error(result, eye_in_hand.scene.mount)
    assert trans_mm < 1.0
    assert rot_deg < 0.1
    frames = load_dataset(result["session_dir"]).frames
    assert len(frames) == 8
    assert all(f.camera_T_target is not None for f in frames)


def test_hand_eye_pose_only_tracker_needs_one_body_and_a_pose_solver(eye_in_hand):
    foreign = ForeignTracker(TRACKER, _tracker(eye_in_hand))
    with pytest.raises(SolverError, match=r"Got 0, need at least 3"):
        _run(_service(eye_in_hand, tracker=foreign))
    service = _service(eye_in_hand, tracker=foreign)
    status = _command(service, {"check_bodies": True})
    assert status["check_bodies"] == "Number of tracked bodies seen: 54"
    with pytest.raises(ConfigError, match=r"solver 'hybrid' needs corner observations"):
        _run(_service(eye_in_hand, tracker=foreign, solver="hybrid"))


def test_hand_eye_pose_only_skip_message_names_the_bodies(eye_in_hand):
    foreign = ForeignTracker(TRACKER, _tracker(eye_in_hand))
    service = _service(eye_in_hand, tracker=foreign, poses=eye_in_hand.pose_dicts[:3])
    with pytest.raises(SolverError):
        _run(service)
    assert (
        "more than 1 body detected was returned from the pose tracker"
        in service.status.last_skip["detail"]
    )


# ---- joints and resume -------------------------------------------------------------------


def test_hand_eye_run_records_the_arm_joints_and_a_resumable_session(eye_in_hand):
    from handeye.session import load_session

    cell = eye_in_hand
    result = _run(_service(cell, motion=MOTION))
    folder = Path(result["session_dir"])
    frames = load_dataset(folder).frames
    # SimArm reports degrees (as Viam does); the frames hold radians, one value per joint.
    model = cell.scene.robot.model
    for frame in frames:
        assert frame.joints_rad is not None
        assert len(frame.joints_rad) == 6
        fk = model.flange_pose(np.array(frame.joints_rad))
        assert fk.is_close(frame.base_T_flange, rot_tol_rad=1e-9, trans_tol_m=1e-9)
    # Without `robot_model` the data set names no arm; with it, the capture names the arm.
    assert load_dataset(folder).robot is None
    meta = load_session(folder).meta
    assert meta["backend"] == "viam"
    assert meta["viam"]["config"]["arm_name"] == ARM
    assert meta["viam"]["config"]["pose_tracker"] == TRACKER


def test_hand_eye_run_with_robot_model_names_the_arm_for_kinematic_calibration(eye_in_hand):
    cell = eye_in_hand
    result = _run(_service(cell, motion=MOTION, robot_model=cell.scene.robot.model.name))
    dataset = load_dataset(Path(result["session_dir"]))
    assert dataset.robot is not None
    assert dataset.robot.model == cell.scene.robot.model.name
    assert all(frame.joints_rad is not None for frame in dataset.frames)


def test_hand_eye_run_resumes_an_interrupted_session(eye_in_hand, monkeypatch, data_dir):
    cell = eye_in_hand
    reconnect = interrupt_move(monkeypatch, 4)
    service = _service(cell, motion=MOTION, solver="bundle")
    with pytest.raises(ConnectionError, match="connection lost"):
        _run(service)
    status = _command(service, {"get_status": True})["get_status"]
    folder = Path(status["session_dir"])
    assert [f.meta["plan_index"] for f in load_dataset(folder).frames] == [0, 1, 2]

    reconnect()
    moves_before = cell.motion.moves
    reply = _command(service, {"run_calibration": {"resume": str(folder)}})["run_calibration"]
    assert cell.motion.moves - moves_before == 5  # only the positions not yet taken
    assert reply["session_dir"] == str(folder)
    assert [f.meta["plan_index"] for f in load_dataset(folder).frames] == list(range(8))
    trans_mm, rot_deg = _error(reply, cell.scene.mount)
    assert trans_mm < 0.05
    assert rot_deg < 0.02
    with pytest.raises(ConfigError, match="'resume': expected a session folder below"):
        _command(service, {"run_calibration": {"resume": str(data_dir.parent)}})
    from viam.components.arm import Arm

    deps = {**cell.dependencies(_tracker(cell)), Arm.get_resource_name("arm2"): cell.arm}
    attributes = hand_eye_attributes(cell, motion=MOTION, arm_name="arm2")
    config = component_config("hand-eye", "rdk:service:generic", MODEL, attributes)
    other = HandEyeCalibration.new(config, deps)
    with pytest.raises(ConfigError, match="expected a session of arm 'arm2'"):
        _command(other, {"run_calibration": {"resume": str(folder)}})


# ---- the other commands -----------------------------------------------------------------


def _rotations_about_axes() -> list[dict[str, float]]:
    poses = []
    for k in range(3):
        for angle in (0.0, 40.0, 80.0):
            poses.append(
                viam_pose_dict(
                    pose_to_viam(Pose.from_rotvec(np.eye(3)[k] * math.radians(angle), [0, 0, 0]))
                )
            )
    return poses


def test_hand_eye_compute_pose_diversity_matches_the_reference_numbers(eye_in_hand):
    service = _service(eye_in_hand, poses=_rotations_about_axes())
    configured = _command(service, {"compute_pose_diversity": True})["compute_pose_diversity"]
    assert_plain_json(configured)
    assert configured["translation_condition_number"] == pytest.approx(1.3089, abs=1e-4)
    assert configured["mean_rotation_angle_deg"] == pytest.approx(61.66, abs=0.01)
    assert configured["feedback"] == "Pose set looks well-conditioned."
    explicit = _command(
        _service(eye_in_hand), {"compute_pose_diversity": {"poses": _rotations_about_axes()}}
    )
    assert explicit["compute_pose_diversity"] == configured


def test_hand_eye_compute_pose_diversity_errors(eye_in_hand):
    joints_only = _service(eye_in_hand, poses=None, joint_positions=eye_in_hand.joint_positions)
    reply = _command(joints_only, {"compute_pose_diversity": True})["compute_pose_diversity"]
    assert reply["error"].startswith(
        "no poses available. Configure 'poses' on the service or pass {'poses': [...]} in the command."
    )
    assert "Joint-position-only configurations are not supported" in reply["error"]
    bad = _command(
        joints_only, {"compute_pose_diversity": {"poses": [{"o_x": 0, "o_y": 0, "o_z": 0}]}}
    )
    assert "expected a non-zero orientation vector" in bad["compute_pose_diversity"]["error"]
    metres = [{"x": 0.4, "y": 0.1 * k, "z": 0.3, "o_z": 1, "theta": 20 * k} for k in range(4)]
    reply = _command(joints_only, {"compute_pose_diversity": {"poses": metres}})
    assert (
        "look like metres where millimetres are expected"
        in reply["compute_pose_diversity"]["error"]
    )


def test_hand_eye_generate_poses_reproduces_the_reference_sampler(eye_in_hand):
    block = REFERENCE_POSE_SAMPLING
    reply = _command(_service(eye_in_hand), {"generate_poses": block})["generate_poses"]
    assert_plain_json(reply)
    assert len(reply["poses"]) == 12
    first = reply["poses"][0]
    assert (first["x"], first["y"], first["z"]) == pytest.approx((509.58, -36.67, 457.58), abs=0.01)
    assert set(first) == {"x", "y", "z", "o_x", "o_y", "o_z", "theta"}
    assert reply["diversity"]["n_poses"] == 12
    assert "error" in _command(_service(eye_in_hand), {"generate_poses": True})["generate_poses"]
    bad = _command(_service(eye_in_hand), {"generate_poses": {**block, "look_at_point": [1]}})[
        "generate_poses"
    ]
    assert bad["error"].startswith("'pose_sampling.look_at_point' must be a length-3 list")


def test_hand_eye_get_current_arm_pose(eye_in_hand):
    cell = eye_in_hand
    cell.scene.robot.move_to_pose(cell.views[2])
    for attrs in ({}, {"motion": MOTION, "use_motion_service_for_poses": True}):
        pose = _command(_service(cell, **attrs), {"get_current_arm_pose": True})[
            "get_current_arm_pose"
        ]
        assert set(pose) == {"x", "y", "z", "o_x", "o_y", "o_z", "theta"}
        assert [pose["x"], pose["y"], pose["z"]] == pytest.approx(
            (cell.views[2].translation * 1000).tolist(), abs=1e-6
        )


def test_hand_eye_move_arm_to_position_and_check_bodies(eye_in_hand):
    cell = eye_in_hand
    service = _service(cell, motion=MOTION)
    assert _command(service, {"move_arm_to_position": 1.0}) == {"move_arm_to_position": 54}
    assert cell.scene.robot.measured_flange_pose().translation_distance_to(cell.views[1]) < 1e-9
    assert _command(service, {"check_bodies": None}) == {
        "check_bodies": "Number of tracked bodies seen: 54"
    }
    assert _command(_service(cell, body_name="corner_5"), {"check_bodies": True}) == {
        "check_bodies": "Number of tracked bodies seen: 1"
    }
    assert _command(service, {"move_arm_to_position": 8}) == {
        "move_arm_to_position": "pose 8 invalid since there are only 8 poses"
    }
    assert (
        "non-negative integer"
        in _command(service, {"move_arm_to_position": 1.5})["move_arm_to_position"]
    )
    joints = _service(cell, poses=None, joint_positions=cell.joint_positions)
    assert _command(joints, {"move_arm_to_position": 9}) == {
        "move_arm_to_position": "joint position 9 invalid since there are only 8 joint positions"
    }
    away = Pose.from_rotvec([0.0, 2.5, 0.0], [0.0, 0.0, 0.0])
    cell.scene.robot.move_to_pose(cell.views[0] @ away)
    assert _command(service, {"check_bodies": True}) == {
        "check_bodies": "No tracked bodies found in image"
    }


def test_hand_eye_unsupported_and_unimplemented_commands(eye_in_hand):
    service = _service(eye_in_hand)
    assert _command(service, {"dance": True}) == {"dance": "unsupported key"}
    assert _command(service, {}) == {"error": "no valid do_command submitted"}
    for key in ("move_arm", "auto_calibrate"):
        with pytest.raises(NotImplementedError, match=r"This is not yet implemented"):
            _command(service, {key: True})


def test_hand_eye_needs_its_dependencies(eye_in_hand):
    config = component_config(
        "h", "rdk:service:generic", MODEL, hand_eye_attributes(eye_in_hand, arm_name="other")
    )
    with pytest.raises(ConfigError, match=r"Could not find arm resource other"):
        HandEyeCalibration.new(config, eye_in_hand.dependencies(_tracker(eye_in_hand)))
