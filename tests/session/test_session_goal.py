"""The stopping rule in the engine: asked after kept frames, recorded, stops the session, resumes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_session_engine import BOARD, SMALL_CAMERA, FakeCamera, FakeRobot, _plan

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.session import (
    SESSION_FILE,
    GoalCheck,
    ImageObserver,
    SessionProgress,
    SessionStatus,
    load_session,
    resume_session,
    run_session,
)
from handeye.sim import render_target


@pytest.fixture(scope="module")
def board_image() -> np.ndarray:
    view = Pose.from_rotvec([0.1, -0.05, 0.02], [-0.06, -0.045, 0.35])
    return render_target(BOARD, SMALL_CAMERA, view, rng=np.random.default_rng(0))


class CountingRule:
    """Reached once the data set has `enough` frames; records every folder size it judged."""

    def __init__(self, enough: int, *, min_frames: int = 2, name: str = "count") -> None:
        self.enough = enough
        self.min_frames = min_frames
        self.name = name
        self.asked: list[int] = []

    def as_dict(self) -> dict[str, Any]:
        return {"rule": self.name, "enough": self.enough}

    def check(self, folder: Path) -> GoalCheck:
        n = len(json.loads((folder / "dataset.json").read_text())["frames"])
        self.asked.append(n)
        return GoalCheck(
            n_frames=n, reached=n >= self.enough, summary=f"{n} of {self.enough}", values={"n": n}
        )


def _run(tmp_path: Path, board_image: np.ndarray, rule: Any, **kwargs: Any):
    robot = FakeRobot(unreachable=kwargs.pop("unreachable", ()))
    camera = FakeCamera(board_image, robot)
    reports: list[SessionProgress] = []
    result = run_session(
        robot,
        ImageObserver(camera, BOARD),
        _plan(12),
        setup=Setup.EYE_IN_HAND,
        folder=tmp_path / "s",
        n_poses=kwargs.pop("n_poses", 10),
        max_attempts=None,
        progress=reports.append,
        stop_rule=rule,
    )
    return result, reports, robot, camera


def test_goal_stops_the_session_when_the_rule_says_enough(tmp_path, board_image):
    rule = CountingRule(4)
    result, reports, _robot, _camera = _run(tmp_path, board_image, rule, unreachable=(1,))
    assert result.status is SessionStatus.GOAL_REACHED
    assert len(result.frames) == 4
    # Asked after kept frames only (plan entry 1 was skipped), from min_frames on.
    assert rule.asked == [2, 3, 4]
    assert [r.goal.n_frames for r in reports if r.goal is not None] == [2, 3, 4]
    assert result.goal_check is not None
    assert result.goal_check.reached
    data = json.loads((tmp_path / "s" / SESSION_FILE).read_text())
    assert data["status"] == "goal-reached"
    assert data["stop_when"] == {"rule": "count", "enough": 4}
    assert data["goal_check"] == {"n_frames": 4, "reached": True, "summary": "4 of 4", "n": 4}


def test_goal_not_reached_ends_as_the_limits_say(tmp_path, board_image):
    result, _reports, _robot, _camera = _run(tmp_path, board_image, CountingRule(50), n_poses=5)
    assert result.status is SessionStatus.COMPLETE
    assert result.goal_check is not None
    assert not result.goal_check.reached
    assert result.goal_check.n_frames == 5


def test_goal_resumed_with_the_same_rule_takes_nothing_more(tmp_path, board_image):
    rule = CountingRule(3)
    first, _reports, robot, camera = _run(tmp_path, board_image, rule)
    assert first.status is SessionStatus.GOAL_REACHED
    again = CountingRule(3)
    result = resume_session(
        tmp_path / "s", robot, ImageObserver(camera, BOARD), _plan(12), stop_rule=again
    )
    assert result.status is SessionStatus.GOAL_REACHED
    assert len(result.frames) == 3
    assert len(result.attempts) == len(first.attempts)
    assert again.asked == []  # the stored answer is about these frames and this rule


def test_goal_resumed_with_another_rule_judges_again_and_continues(tmp_path, board_image):
    _first, _reports, robot, camera = _run(tmp_path, board_image, CountingRule(3))
    tighter = CountingRule(5)
    result = resume_session(
        tmp_path / "s", robot, ImageObserver(camera, BOARD), _plan(12), stop_rule=tighter
    )
    assert tighter.asked == [3, 4, 5]
    assert result.status is SessionStatus.GOAL_REACHED
    assert len(result.frames) == 5
    assert load_session(tmp_path / "s").stop_when == {"rule": "count", "enough": 5}


def test_goal_resumed_without_a_rule_ignores_the_stored_answer(tmp_path, board_image):
    _first, _reports, robot, camera = _run(tmp_path, board_image, CountingRule(3))
    result = resume_session(
        tmp_path / "s", robot, ImageObserver(camera, BOARD), _plan(12), n_poses=6
    )
    assert result.status is SessionStatus.COMPLETE
    assert len(result.frames) == 6
    assert result.goal_check is None


def test_goal_sessions_written_before_the_rule_still_load(tmp_path, board_image):
    _run(tmp_path, board_image, None, n_poses=2)
    file = tmp_path / "s" / SESSION_FILE
    data = json.loads(file.read_text())
    assert data["stop_when"] is None
    assert data["goal_check"] is None
    del data["stop_when"], data["goal_check"]
    file.write_text(json.dumps(data))
    state = load_session(tmp_path / "s")
    assert state.stop_when is None
    assert state.goal_check is None
    assert state.n_kept == 2


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ({"n_frames": -1, "reached": True}, "n_frames: expected an integer >= 0, got -1"),
        ({"n_frames": 3, "reached": "yes"}, "reached: expected true or false, got 'yes'"),
        ([1, 2], "expected an object, got list"),
    ],
)
def test_goal_check_block_errors_name_the_field(block, message):
    with pytest.raises(InvalidInputError, match="goal_check: " + message.replace("(", r"\(")):
        GoalCheck.from_dict(block, where="session.json: goal_check")


def test_goal_check_round_trips():
    check = GoalCheck(n_frames=7, reached=False, summary="not yet", values={"level": "GOOD"})
    assert GoalCheck.from_dict(check.as_dict(), where="x") == check


def test_goal_of_another_rule_is_not_taken_for_this_one(tmp_path, board_image):
    # Rule A is reached at 4 frames; rule B (asked from 6 frames on) must not stop on A's answer.
    first, _reports, robot, camera = _run(tmp_path, board_image, CountingRule(4))
    assert first.status is SessionStatus.GOAL_REACHED
    other = CountingRule(8, min_frames=6, name="other")
    result = resume_session(
        tmp_path / "s", robot, ImageObserver(camera, BOARD), _plan(12), stop_rule=other
    )
    assert other.asked == [6, 7, 8]
    assert result.status is SessionStatus.GOAL_REACHED
    assert len(result.frames) == 8
    assert result.goal_check is not None
    assert result.goal_check.summary == "8 of 8"
