"""Plan entries (poses, joint targets, STAY), tracked-pose observers, joints and resume variants."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handeye.data import load_dataset
from handeye.errors import InvalidInputError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.session import (
    SESSION_FILE,
    STAY,
    CaptureError,
    CaptureSettings,
    ImageObserver,
    JointTarget,
    Observation,
    Observer,
    PoseObserver,
    PoseUnreachableError,
    RobotStateError,
    SessionStatus,
    SkipReason,
    Tracker,
    load_session,
    resume_session,
    run_session,
)
from handeye.targets import Chessboard


class JointRobot:
    """Moves in joint space; reports FK-free poses that encode the joints it was sent to."""

    def __init__(self, *, joints: bool = True, stale_at: tuple[int, ...] = ()) -> None:
        self.joints = np.zeros(6)
        self.report_joints = joints
        self.stale_at = stale_at
        self.reads = 0
        self.moves: list[str] = []

    def move_to_pose(self, base_T_flange: Pose) -> None:
        self.moves.append("pose")
        if base_T_flange.translation[2] > 2.0:
            msg = "out of reach"
            raise PoseUnreachableError(msg)
        self.joints = np.full(6, float(base_T_flange.translation[0]))

    def move_to_joints(self, joints_rad) -> None:
        self.moves.append("joints")
        self.joints = np.asarray(joints_rad, dtype=float)

    def flange_pose(self) -> Pose:
        self.reads += 1
        if self.reads in self.stale_at:
            msg = "tf base_link -> tool0: extrapolation into the past"
            raise RobotStateError(msg)
        return Pose.from_rotvec([0.0, 0.0, 0.0], [float(self.joints[0]), 0.1, 0.5])

    def joint_positions(self) -> tuple[float, ...] | None:
        return tuple(self.joints.tolist()) if self.report_joints else None


class FakeTracker:
    """Tracked poses; `fail` CaptureErrors first, then none visible at the `hidden` calls."""

    def __init__(self, *, fail: int = 0, hidden: tuple[int, ...] = ()) -> None:
        self.fail = fail
        self.hidden = hidden
        self.calls = 0

    def camera_T_target(self) -> Pose:
        self.calls += 1
        if self.fail > 0:
            self.fail -= 1
            msg = "tracker timed out"
            raise CaptureError(msg)
        if self.calls in self.hidden:
            msg = "could not find any tracked bodies in camera frame"
            raise TargetNotFoundError(msg)
        return Pose.from_rotvec([0.1, 0.0, 0.0], [0.0, 0.0, 0.4 + 0.01 * self.calls])


def _session(folder: Path, robot, observer, plan, **kwargs):
    options = {"n_poses": None, "max_attempts": None, **kwargs}
    return run_session(robot, observer, plan, setup="eye-in-hand", folder=folder, **options)


def test_session_records_the_joints_the_robot_reports(tmp_path) -> None:
    plan = [JointTarget((0.1 * k, -1.0, 1.2, 0.0, 0.4, 0.0)) for k in range(3)]
    robot = JointRobot()
    result = _session(tmp_path / "s", robot, PoseObserver(FakeTracker()), plan)
    assert robot.moves == ["joints"] * 3
    assert result.status is SessionStatus.PLAN_EXHAUSTED
    frames = load_dataset(tmp_path / "s").frames
    assert [f.joints_rad for f in frames] == [entry.joints_rad for entry in plan]
    assert [f.meta["commanded_joints_rad"] for f in frames] == [list(e.joints_rad) for e in plan]
    # A robot that cannot report its joints writes frames without them.
    _session(tmp_path / "n", JointRobot(joints=False), PoseObserver(FakeTracker()), plan)
    document = json.loads((tmp_path / "n" / "dataset.json").read_text())
    assert all("joints_rad" not in f for f in document["frames"])


def test_session_pose_observer_writes_pose_only_frames(tmp_path) -> None:
    tracker = FakeTracker(fail=2, hidden=(4,))
    plan = [Pose.from_rotvec([0.0, 0.0, 0.0], [0.1 * k, 0.0, 0.5]) for k in range(4)]
    result = _session(
        tmp_path / "s",
        JointRobot(),
        PoseObserver(tracker),
        plan,
        settings=CaptureSettings(camera_retries=2),
    )
    assert isinstance(PoseObserver(tracker), Observer)
    assert isinstance(tracker, Tracker)
    assert result.attempts[0].camera_failures == 2
    assert [(a.plan_index, a.reason) for a in result.skipped] == [
        (1, SkipReason.TARGET_NOT_VISIBLE)
    ]
    dataset = load_dataset(tmp_path / "s")
    assert dataset.target is None
    assert dataset.camera is None
    assert [f.kind.value for f in dataset.frames] == ["pose"] * 3
    assert dataset.frames[0].camera_T_target.translation[2] == pytest.approx(0.43)
    assert json.loads((tmp_path / "s" / SESSION_FILE).read_text())["target"] is None


def test_session_skips_a_stop_whose_robot_state_is_unavailable(tmp_path) -> None:
    plan = [Pose.from_rotvec([0.0, 0.0, 0.0], [0.1 * k, 0.0, 0.5]) for k in range(3)]
    result = _session(tmp_path / "s", JointRobot(stale_at=(2,)), PoseObserver(FakeTracker()), plan)
    (skip,) = result.skipped
    assert skip.plan_index == 1
    assert skip.reason is SkipReason.ROBOT_STATE_UNAVAILABLE
    assert skip.detail == "tf base_link -> tool0: extrapolation into the past"
    assert len(result.frames) == 2


def test_session_stay_entries_resume_without_replay(tmp_path) -> None:
    folder = tmp_path / "s"
    robot = JointRobot()
    first = _session(folder, robot, PoseObserver(FakeTracker()), [STAY, STAY])
    assert robot.moves == []  # STAY never moves the robot
    assert first.status is SessionStatus.PLAN_EXHAUSTED
    state = json.loads((folder / SESSION_FILE).read_text())
    assert "commanded_base_T_flange" not in state["attempts"][0]
    assert state["n_poses"] is None
    # An operator's entries are made as they go: the resumed run gets only the new ones.
    again = resume_session(folder, robot, PoseObserver(FakeTracker()), [STAY], replay=False)
    assert [a.plan_index for a in again.attempts] == [0, 1, 2]
    assert [f.meta["plan_index"] for f in load_dataset(folder).frames] == [0, 1, 2]
    assert load_session(folder).n_kept == 3


def test_session_resume_replays_joint_and_stay_entries(tmp_path) -> None:
    folder = tmp_path / "s"
    plan = [JointTarget((0.1, 0.0)), STAY, Pose.from_rotvec([0, 0, 0], [0.0, 0.0, 3.0])]
    plan += [JointTarget((0.3, 0.0))]
    robot = JointRobot()
    _session(folder, robot, PoseObserver(FakeTracker()), plan, n_poses=2)
    result = resume_session(folder, robot, PoseObserver(FakeTracker()), plan, n_poses=3)
    assert [(a.plan_index, a.reason) for a in result.skipped] == [(2, SkipReason.UNREACHABLE)]
    assert [a.kept for a in result.attempts] == [True, True, False, True]
    other = [JointTarget((0.2, 0.0)), *plan[1:]]
    with pytest.raises(InvalidInputError, match=r"plan entry 0: .*joints \[0.2, 0.0\] rad instead"):
        resume_session(folder, robot, PoseObserver(FakeTracker()), other, n_poses=4)
    with pytest.raises(InvalidInputError, match=r"plan entry 1: .*a pose instead of STAY"):
        resume_session(folder, robot, PoseObserver(FakeTracker()), [plan[0], plan[2]], n_poses=4)


def test_session_resume_refuses_another_target(tmp_path) -> None:
    folder = tmp_path / "s"
    _session(folder, JointRobot(), PoseObserver(FakeTracker()), [STAY])

    class NoCamera:
        def capture(self):
            msg = "never"
            raise CaptureError(msg)

        def intrinsics(self):
            return None

    observer = ImageObserver(NoCamera(), Chessboard((5, 4), 0.03))
    with pytest.raises(InvalidInputError, match="target: expected the session's tracked poses"):
        resume_session(folder, JointRobot(), observer, [STAY], replay=False)


def test_session_observation_meta_lands_in_the_frame_and_bad_entries_are_refused(
    tmp_path,
) -> None:
    class Tagged:
        target = None

        def intrinsics(self):
            return None

        def observe(self) -> Observation:
            return Observation(
                camera_T_target=Pose.from_rotvec([0, 0, 0], [0, 0, 0.5]), meta={"tag": 20}
            )

    _session(tmp_path / "s", JointRobot(), Tagged(), [STAY])
    assert load_dataset(tmp_path / "s").frames[0].meta == {"plan_index": 0, "tag": 20}
    with pytest.raises(
        InvalidInputError, match=r"plan entry 0: expected a Pose, JointTarget or STAY"
    ):
        _session(tmp_path / "t", JointRobot(), Tagged(), [[0.1, 0.2]])
    with pytest.raises(InvalidInputError, match="exactly one of image or camera_T_target"):
        Observation()
    with pytest.raises(InvalidInputError, match="joint target: expected finite joint positions"):
        JointTarget((float("nan"),))


def test_session_reads_folders_written_before_joints_and_targets_were_optional(tmp_path) -> None:
    # The first handeye.session/1 files had no robot / dataset_meta keys and a pose per attempt.
    folder = tmp_path / "s"
    plan = [Pose.from_rotvec([0.0, 0.0, 0.0], [0.1 * k, 0.0, 0.5]) for k in range(3)]
    _session(folder, JointRobot(), PoseObserver(FakeTracker()), plan, n_poses=2, max_attempts=3)
    state = json.loads((folder / SESSION_FILE).read_text())
    for key in ("robot", "dataset_meta"):
        del state[key]
    (folder / SESSION_FILE).write_text(json.dumps(state))
    loaded = load_session(folder)
    assert loaded.robot is None
    assert loaded.dataset_meta == {}
    assert all(isinstance(a.entry, Pose) for a in loaded.attempts)
    result = resume_session(folder, JointRobot(), PoseObserver(FakeTracker()), plan, n_poses=3)
    assert [a.plan_index for a in result.attempts] == [0, 1, 2]
