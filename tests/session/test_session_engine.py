"""The capture engine: every kept frame is on disk at once, skips carry reasons, resume loses nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics import RobotDescription, arm_model
from handeye.session import (
    SESSION_FILE,
    Camera,
    CaptureError,
    CaptureSettings,
    ImageObserver,
    MotionPlanningError,
    PoseUnreachableError,
    Robot,
    SessionProgress,
    SessionStatus,
    SkipReason,
    load_session,
    resume_session,
    run_session,
)
from handeye.sim import RobotNoise, make_sim_scene, render_target, sample_views
from handeye.sim.adapters import SimCameraAdapter, SimRobotAdapter, scene_devices
from handeye.targets import Chessboard

BOARD = Chessboard((5, 4), 0.03)
SMALL_CAMERA = CameraModel.from_focal(480, 360, 420.0, 420.0, 239.5, 179.5)


@pytest.fixture(scope="module")
def board_image() -> np.ndarray:
    # The board centred 0.35 m in front of the camera, slightly tilted.
    view = Pose.from_rotvec([0.1, -0.05, 0.02], [-0.06, -0.045, 0.35])
    return render_target(BOARD, SMALL_CAMERA, view, rng=np.random.default_rng(0))


def _plan(n: int) -> list[Pose]:
    # Distinct flange poses; x encodes the plan position for the fakes below.
    return [Pose.from_rotvec([0.0, 0.1 * k, 0.0], [0.1 * k, 0.2, 0.5]) for k in range(n)]


class FakeRobot:
    """Reports the commanded pose; refuses poses by plan position; can fail hard."""

    def __init__(
        self,
        *,
        unreachable: tuple[int, ...] = (),
        planning: tuple[int, ...] = (),
        crash_on_move: int | None = None,
    ) -> None:
        self.unreachable = unreachable
        self.planning = planning
        self.crash_on_move = crash_on_move
        self.moves = 0
        self.pose = Pose.identity()

    def move_to_pose(self, base_T_flange: Pose) -> None:
        self.moves += 1
        if self.crash_on_move is not None and self.moves == self.crash_on_move:
            msg = "robot connection lost"
            raise ConnectionError(msg)
        k = round(base_T_flange.translation[0] / 0.1)
        if k in self.unreachable:
            msg = f"pose {k} out of reach"
            raise PoseUnreachableError(msg)
        if k in self.planning:
            msg = f"no collision-free path to pose {k}"
            raise MotionPlanningError(msg)
        self.pose = base_T_flange

    def move_to_joints(self, joints_rad) -> None:
        self.moves += 1

    def flange_pose(self) -> Pose:
        return self.pose

    def joint_positions(self) -> tuple[float, ...]:
        # Six joints that encode the plan position (what a controller would report).
        k = round(self.pose.translation[0] / 0.1)
        return (0.1 * k, -1.0, 1.0, 0.0, 0.5, 0.0)


class FakeCamera:
    """Returns the board image; `failures` CaptureErrors first; blank images for some poses."""

    def __init__(
        self,
        image: np.ndarray,
        robot: FakeRobot,
        *,
        failures: int = 0,
        blank: tuple[int, ...] = (),
        always_fail: tuple[int, ...] = (),
        interrupt_on_capture: int | None = None,
        intrinsics: CameraModel | None = SMALL_CAMERA,
    ) -> None:
        self.image = image
        self.robot = robot
        self.failures = failures
        self.blank = blank
        self.always_fail = always_fail
        self.interrupt_on_capture = interrupt_on_capture
        self.model = intrinsics
        self.captures = 0

    def _k(self) -> int:
        return round(self.robot.pose.translation[0] / 0.1)

    def capture(self) -> np.ndarray:
        self.captures += 1
        if self.interrupt_on_capture is not None and self.captures == self.interrupt_on_capture:
            raise KeyboardInterrupt
        if self.failures > 0:
            self.failures -= 1
            msg = "frame grab timed out"
            raise CaptureError(msg)
        if self._k() in self.always_fail:
            msg = "camera unplugged"
            raise CaptureError(msg)
        if self._k() in self.blank:
            return np.full_like(self.image, 90)
        return self.image

    def intrinsics(self) -> CameraModel | None:
        return self.model


def _run(folder: Path, robot, camera, plan, **kwargs):
    options = {"n_poses": 4, "max_attempts": 10, **kwargs}
    return run_session(
        robot, ImageObserver(camera, BOARD), plan, setup="eye-in-hand", folder=folder, **options
    )


def _resume(folder: Path, robot, camera, plan, **kwargs):
    return resume_session(folder, robot, ImageObserver(camera, BOARD), plan, **kwargs)


def _plan_indices(folder: Path) -> list[int]:
    return [f.meta["plan_index"] for f in load_dataset(folder).frames]


def test_session_fakes_satisfy_the_protocols(board_image) -> None:
    robot = FakeRobot()
    assert isinstance(robot, Robot)
    assert isinstance(FakeCamera(board_image, robot), Camera)


def test_session_writes_each_kept_frame_as_it_is_taken(tmp_path, board_image) -> None:
    robot = FakeRobot()
    camera = FakeCamera(board_image, robot)
    on_disk: list[int] = []

    def progress(p: SessionProgress) -> None:
        # At every report the folder is a valid data set holding exactly the kept frames.
        if p.kept:
            dataset = load_dataset(tmp_path / "s")
            on_disk.append(len(dataset.frames))
            assert dataset.image_path(p.kept - 1).is_file()

    plan = _plan(4)
    result = _run(tmp_path / "s", robot, camera, plan, progress=progress)
    assert result.status is SessionStatus.COMPLETE
    assert result.complete
    assert on_disk == [1, 2, 3, 4]
    dataset = load_dataset(tmp_path / "s")
    assert dataset.setup is Setup.EYE_IN_HAND
    assert dataset.camera is not None
    assert dataset.camera.width == SMALL_CAMERA.width
    assert [f.image for f in dataset.frames] == [f"images/{i:03d}.png" for i in range(4)]
    for frame, commanded in zip(dataset.frames, plan, strict=True):
        assert frame.base_T_flange.is_close(commanded)
    state = json.loads((tmp_path / "s" / SESSION_FILE).read_text())
    assert state["status"] == "complete"
    assert state["next_plan_index"] == 4
    assert [a["outcome"] for a in state["attempts"]] == ["kept"] * 4


def test_session_skips_unreachable_and_planning_failures_with_reasons(
    tmp_path, board_image
) -> None:
    robot = FakeRobot(unreachable=(1, 4), planning=(2,))
    events: list[SessionProgress] = []
    result = _run(
        tmp_path / "s", robot, FakeCamera(board_image, robot), _plan(8), progress=events.append
    )
    assert result.complete
    assert _plan_indices(tmp_path / "s") == [0, 3, 5, 6]
    assert [(a.plan_index, a.reason) for a in result.skipped] == [
        (1, SkipReason.UNREACHABLE),
        (2, SkipReason.PLANNING_FAILED),
        (4, SkipReason.UNREACHABLE),
    ]
    assert "pose 1 out of reach" in result.skipped[0].detail
    assert "collision-free" in result.skipped[1].detail
    # One report at the start, one per attempt, with done/total and the reason.
    assert len(events) == 1 + 7
    assert events[0].attempt is None
    assert (events[0].done, events[0].total) == (0, 4)
    assert events[2].attempt.reason is SkipReason.UNREACHABLE
    assert (events[-1].done, events[-1].total, events[-1].attempts) == (4, 4, 7)


def test_session_skips_views_without_the_target(tmp_path, board_image) -> None:
    robot = FakeRobot()
    camera = FakeCamera(board_image, robot, blank=(0, 2))
    result = _run(tmp_path / "s", robot, camera, _plan(6), n_poses=3)
    assert [a.plan_index for a in result.skipped] == [0, 2]
    assert all(a.reason is SkipReason.TARGET_NOT_VISIBLE for a in result.skipped)
    assert _plan_indices(tmp_path / "s") == [1, 3, 4]


def test_session_retries_a_camera_that_fails_twice(tmp_path, board_image) -> None:
    robot = FakeRobot()
    camera = FakeCamera(board_image, robot, failures=2)
    slept: list[float] = []
    result = _run(
        tmp_path / "s",
        robot,
        camera,
        _plan(2),
        n_poses=2,
        settings=CaptureSettings(settle_s=0.25, camera_retries=3, retry_sleep_s=0.5),
        sleep=slept.append,
    )
    assert result.complete
    assert not result.skipped
    assert result.attempts[0].camera_failures == 2
    assert camera.captures == 4
    # Settle after each move, then wait between the retries of the first pose.
    assert slept == [0.25, 0.5, 0.5, 0.25]
    assert (
        json.loads((tmp_path / "s" / SESSION_FILE).read_text())["attempts"][0]["camera_failures"]
        == 2
    )


def test_session_skips_a_pose_after_the_camera_retries_run_out(tmp_path, board_image) -> None:
    robot = FakeRobot()
    camera = FakeCamera(board_image, robot, always_fail=(1,))
    result = _run(
        tmp_path / "s",
        robot,
        camera,
        _plan(4),
        n_poses=3,
        settings=CaptureSettings(camera_retries=2),
        sleep=lambda s: None,
    )
    (skip,) = result.skipped
    assert skip.plan_index == 1
    assert skip.reason is SkipReason.CAMERA_ERROR
    assert skip.detail.startswith("3 captures failed; last: camera unplugged")
    assert _plan_indices(tmp_path / "s") == [0, 2, 3]


def test_session_stops_at_max_attempts_and_at_the_end_of_the_plan(tmp_path, board_image) -> None:
    robot = FakeRobot(unreachable=(0, 1, 2))
    capped = _run(tmp_path / "a", robot, FakeCamera(board_image, robot), _plan(10), max_attempts=5)
    assert capped.status is SessionStatus.ATTEMPTS_EXHAUSTED
    assert len(capped.attempts) == 5
    assert len(capped.frames) == 2
    robot = FakeRobot()
    short = _run(tmp_path / "b", robot, FakeCamera(board_image, robot), _plan(3))
    assert short.status is SessionStatus.PLAN_EXHAUSTED
    assert len(short.frames) == 3


def test_session_interrupted_by_the_robot_resumes_without_loss_or_duplicates(
    tmp_path, board_image
) -> None:
    folder = tmp_path / "s"
    plan = _plan(8)
    robot = FakeRobot(unreachable=(1,), crash_on_move=5)
    with pytest.raises(ConnectionError, match="connection lost"):
        _run(folder, robot, FakeCamera(board_image, robot), plan, n_poses=6)
    # Three frames kept (plan 0, 2, 3) and one skip before the crash: all on disk.
    assert _plan_indices(folder) == [0, 2, 3]
    state = load_session(folder)
    assert state.status is SessionStatus.IN_PROGRESS
    assert state.next_plan_index == 4
    assert state.n_kept == 3

    robot = FakeRobot(unreachable=(1,))
    result = _resume(folder, robot, FakeCamera(board_image, robot), plan)
    assert result.complete
    assert robot.moves == 3  # plan entries 4, 5, 6 only
    assert _plan_indices(folder) == [0, 2, 3, 4, 5, 6]
    dataset = load_dataset(folder)
    assert [f.image for f in dataset.frames] == [f"images/{i:03d}.png" for i in range(6)]
    assert all(dataset.image_path(i).is_file() for i in range(6))
    for frame in dataset.frames:
        assert frame.base_T_flange.is_close(plan[frame.meta["plan_index"]])
    assert [a.plan_index for a in result.attempts] == list(range(7))
    assert [a.plan_index for a in result.skipped] == [1]


def test_session_keyboard_interrupt_from_the_camera_resumes(tmp_path, board_image) -> None:
    folder = tmp_path / "s"
    plan = _plan(6)
    robot = FakeRobot()
    with pytest.raises(KeyboardInterrupt):
        _run(folder, robot, FakeCamera(board_image, robot, interrupt_on_capture=3), plan)
    assert _plan_indices(folder) == [0, 1]
    # The interrupted entry (2) had no outcome: it is tried again, nothing else is.
    robot = FakeRobot()
    result = _resume(folder, robot, FakeCamera(board_image, robot), plan)
    assert result.complete
    assert robot.moves == 2
    assert _plan_indices(folder) == [0, 1, 2, 3]


def test_session_recovers_a_frame_written_just_before_the_stop(tmp_path, board_image) -> None:
    # A stop between writing dataset.json and session.json: the frame is in the data set only.
    folder = tmp_path / "s"
    plan = _plan(6)
    robot = FakeRobot()
    _run(folder, robot, FakeCamera(board_image, robot), plan, n_poses=3)
    state = json.loads((folder / SESSION_FILE).read_text())
    state["attempts"] = state["attempts"][:-1]
    state["status"] = "in-progress"
    (folder / SESSION_FILE).write_text(json.dumps(state))
    recovered = load_session(folder)
    assert recovered.next_plan_index == 3
    assert recovered.n_kept == 3
    robot = FakeRobot()
    result = _resume(folder, robot, FakeCamera(board_image, robot), plan, n_poses=4)
    assert robot.moves == 1
    assert _plan_indices(folder) == [0, 1, 2, 3]
    assert result.attempts[2].kept
    assert result.attempts[2].frame_index == 2


def test_session_resume_extends_a_finished_session(tmp_path, board_image) -> None:
    folder = tmp_path / "s"
    plan = _plan(6)
    robot = FakeRobot()
    _run(folder, robot, FakeCamera(board_image, robot), plan, n_poses=2)
    again = _resume(folder, robot, FakeCamera(board_image, robot), plan)
    assert again.complete
    assert robot.moves == 2
    more = _resume(folder, robot, FakeCamera(board_image, robot), plan, n_poses=4)
    assert more.complete
    assert robot.moves == 4
    assert _plan_indices(folder) == [0, 1, 2, 3]
    assert load_session(folder).n_poses == 4


def test_session_resume_rejects_a_different_plan(tmp_path, board_image) -> None:
    folder = tmp_path / "s"
    robot = FakeRobot()
    _run(folder, robot, FakeCamera(board_image, robot), _plan(4), n_poses=2)
    other = [Pose.from_rotvec([0.0, 0.0, 0.3], [0.0, 0.2, 0.5]), *_plan(4)[1:]]
    with pytest.raises(InvalidInputError, match="plan entry 0: expected the pose the session"):
        _resume(folder, robot, FakeCamera(board_image, robot), other, n_poses=3)
    with pytest.raises(InvalidInputError, match="expected at least the 2 entries"):
        _resume(folder, robot, FakeCamera(board_image, robot), _plan(1), n_poses=3)


def test_session_refuses_a_folder_that_holds_a_session(tmp_path, board_image) -> None:
    robot = FakeRobot()
    _run(tmp_path / "s", robot, FakeCamera(board_image, robot), _plan(2), n_poses=1)
    with pytest.raises(InvalidInputError, match=r"already holds session\.json; resume"):
        _run(tmp_path / "s", robot, FakeCamera(board_image, robot), _plan(2), n_poses=1)
    with pytest.raises(InvalidInputError, match=r"no session\.json"):
        load_session(tmp_path / "nothing")


@pytest.mark.parametrize(
    ("option", "value", "match"),
    [
        ("n_poses", 0, r"n_poses an integer >= 1 or none \(no limit\), got 0"),
        ("max_attempts", 2.5, r"max_attempts an integer >= 1 or none \(no limit\), got 2.5"),
    ],
)
def test_session_validates_its_limits(tmp_path, board_image, option, value, match) -> None:
    robot = FakeRobot()
    with pytest.raises(InvalidInputError, match=match):
        _run(tmp_path / "s", robot, FakeCamera(board_image, robot), _plan(2), **{option: value})
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    ("option", "value", "match"),
    [
        ("camera_retries", -1, "camera_retries an integer >= 0"),
        ("camera_retries", True, "camera_retries an integer >= 0, got True"),
        ("settle_s", float("nan"), "settle_s a finite number of seconds"),
        ("retry_sleep_s", -0.5, "retry_sleep_s a finite number of seconds >= 0, got -0.5"),
    ],
)
def test_session_capture_settings_are_validated(option, value, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        CaptureSettings(**{option: value})


def test_session_without_intrinsics_writes_a_data_set_without_camera(tmp_path, board_image) -> None:
    robot = FakeRobot()
    camera = FakeCamera(board_image, robot, intrinsics=None)
    _run(tmp_path / "s", robot, camera, _plan(2), n_poses=2)
    assert load_dataset(tmp_path / "s").camera is None


# ---- the simulator behind the protocols -------------------------------------------------------


def test_session_sim_adapters_translate_failures() -> None:
    scene = make_sim_scene(rng=np.random.default_rng(3), fail_first=1)
    robot, camera = scene_devices(scene)
    assert isinstance(robot, SimRobotAdapter)
    assert isinstance(robot, Robot)
    assert isinstance(camera, SimCameraAdapter)
    assert isinstance(camera, Camera)
    with pytest.raises(PoseUnreachableError, match="out-of-reach"):
        robot.move_to_pose(Pose(np.eye(3), [3.0, 0.0, 0.5]))
    with pytest.raises(PoseUnreachableError, match="joint-limits"):
        robot.move_to_joints([10.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(CaptureError, match="simulated capture failure"):
        camera.capture()
    assert camera.capture().shape == (720, 1280)
    assert camera.intrinsics() is scene.camera_model
    assert SimCameraAdapter(scene.camera, report_intrinsics=False).intrinsics() is None


def test_session_with_the_simulator_recovers_the_mount(tmp_path) -> None:
    from handeye.calibration import calibrate_prepared
    from handeye.calibration.prepare import prepare_dataset

    rng = np.random.default_rng(21)
    scene = make_sim_scene(rng=rng, robot_noise=RobotNoise.none(), fail_first=2)
    plan = sample_views(scene, 6, rng=rng)
    robot, camera = scene_devices(scene)
    result = run_session(
        robot,
        ImageObserver(camera, scene.target),
        plan,
        setup=scene.setup,
        folder=tmp_path / "sim",
        n_poses=6,
        max_attempts=6,
        robot_description=RobotDescription(model="ur5e"),
        sleep=lambda s: None,
    )
    assert result.complete
    assert result.attempts[0].camera_failures == 2
    dataset = load_dataset(tmp_path / "sim")
    assert dataset.robot is not None
    assert dataset.robot.model == "ur5e"
    # Every frame records the encoder readings the reported flange pose was computed from.
    model = arm_model("ur5e")
    for frame in dataset.frames:
        assert frame.joints_rad is not None
        assert len(frame.joints_rad) == 6
        fk = model.flange_pose(np.array(frame.joints_rad))
        assert fk.is_close(frame.base_T_flange, rot_tol_rad=1e-9, trans_tol_m=1e-9)
    cal = calibrate_prepared(prepare_dataset(load_dataset(tmp_path / "sim")))
    assert cal.mount.rotation_angle_to(scene.mount) < np.deg2rad(0.1)
    assert cal.mount.translation_distance_to(scene.mount) < 1e-3
