"""The capture node on the engine, with a fake TF buffer, camera, joint states and stdin (no ROS)."""

from __future__ import annotations

import importlib.util
import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.cli.ros_capture import (
    build_parser,
    config_from_args,
    main,
    solve_options,
    solve_session,
)
from handeye.data import load_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.ros.capture import CaptureConfig, CaptureUnavailableError, run_capture
from handeye.session import SkipReason, load_session
from handeye.sim import render_target
from handeye.targets import Chessboard


class FakeTf:
    """Walks through a list of robot poses, one per lookup of the base -> flange transform."""

    def __init__(self, robot: list[Pose], tracked: list[Pose], missing_at: set[int] = frozenset()):
        self.robot, self.tracked, self.missing_at = robot, tracked, missing_at
        self.calls = 0

    def lookup(self, parent: str, child: str) -> Pose:
        if (parent, child) == ("base_link", "tool0"):
            self.calls += 1
            if self.calls - 1 in self.missing_at:
                msg = f"tf {parent} -> {child}: not available"
                raise CaptureUnavailableError(msg)
            return self.robot[self.calls - 1]
        if (parent, child) == ("camera_optical", "tag_20"):
            return self.tracked[self.calls - 1]
        msg = f"tf {parent} -> {child}: unknown frames"
        raise CaptureUnavailableError(msg)


BOARD = Chessboard((5, 4), 0.03)


class FakeCamera:
    """The board rendered 0.35 m in front of the camera (blank when `blank`)."""

    def __init__(self, rng: np.random.Generator, *, blank: bool = False) -> None:
        self.model = CameraModel.from_focal(480, 360, 420.0, 420.0, 239.5, 179.5)
        view = Pose.from_rotvec([0.1, -0.05, 0.02], [-0.06, -0.045, 0.35])
        image = render_target(BOARD, self.model, view, rng=rng)
        self.image = np.full_like(image, 90) if blank else image

    def latest_image(self) -> np.ndarray:
        return self.image

    def camera_model(self) -> CameraModel | None:
        return self.model


def _poses(rng: np.random.Generator, n: int) -> list[Pose]:
    return [Pose.from_rotvec(rng.normal(size=3), rng.uniform(-0.5, 0.5, 3)) for _ in range(n)]


def _press(config: CaptureConfig, robot: list[Pose], tracked: list[Pose], keys: str) -> int:
    """A pose-only capture driven by `keys` (Enter saves a sample, q quits), output dropped."""
    return run_capture(
        config, FakeTf(robot, tracked), images=None, stdin=io.StringIO(keys), stdout=io.StringIO()
    )


def _config(tmp_path: Path, **more: object) -> CaptureConfig:
    return CaptureConfig(
        out_dir=tmp_path / "set",
        base_frame="base_link",
        flange_frame="tool0",
        tracker_frame="camera_optical",
        target_frame="tag_20",
        **more,  # type: ignore[arg-type]
    )


def test_capture_pose_only_samples_persist_one_by_one(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    robot, tracked = _poses(rng, 4), _poses(rng, 4)
    tf = FakeTf(robot, tracked, missing_at={1})
    out = io.StringIO()
    saved = run_capture(
        _config(tmp_path), tf, images=None, stdin=io.StringIO("\n\n\n\nq\n\n"), stdout=out
    )
    assert saved == 3  # the second Enter found no transform: skipped, not saved
    text = out.getvalue()
    assert text.startswith("enter to save a sample, q to quit\n")
    assert "skipped: tf base_link -> tool0: not available" in text
    assert "saved sample 3 to" in text
    dataset = load_dataset(tmp_path / "set")
    assert [f.kind.value for f in dataset.frames] == ["pose"] * 3
    for frame, k in zip(dataset.frames, (0, 2, 3), strict=True):
        assert frame.base_T_flange.is_close(robot[k], rot_tol_rad=1e-12, trans_tol_m=1e-12)
        assert frame.camera_T_target is not None
        assert frame.camera_T_target.is_close(tracked[k], rot_tol_rad=1e-12, trans_tol_m=1e-12)
    assert dataset.meta["capture"]["target_frame"] == "tag_20"


def test_capture_persists_each_sample_before_the_next(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    robot, tracked = _poses(rng, 3), _poses(rng, 3)
    seen: list[int] = []

    class Watching(io.StringIO):
        def __iter__(self):  # type: ignore[override]
            for line in ["\n", "\n", "\n"]:
                if (tmp_path / "set" / "dataset.json").exists():
                    seen.append(len(load_dataset(tmp_path / "set").frames))
                yield line

    run_capture(
        _config(tmp_path),
        FakeTf(robot, tracked),
        images=None,
        stdin=Watching(),
        stdout=io.StringIO(),
    )
    assert seen == [1, 2]  # on disk after each Enter, before the next key press
    assert len(load_dataset(tmp_path / "set").frames) == 3  # end of input quits too


def test_capture_images_and_intrinsics(tmp_path: Path, rng: np.random.Generator) -> None:
    robot, tracked = _poses(rng, 2), _poses(rng, 2)
    camera = FakeCamera(rng)
    config = _config(tmp_path, target=BOARD, setup=Setup.EYE_TO_HAND)
    run_capture(
        config,
        FakeTf(robot, tracked),
        images=camera,
        stdin=io.StringIO("\n\nq\n"),
        stdout=io.StringIO(),
    )
    dataset = load_dataset(tmp_path / "set")
    assert dataset.setup is Setup.EYE_TO_HAND
    assert [f.image for f in dataset.frames] == ["images/000.png", "images/001.png"]
    written = cv2.imread(str(tmp_path / "set" / "images" / "001.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(written, camera.image)
    assert dataset.camera is not None
    np.testing.assert_array_equal(dataset.camera.K, camera.model.K)
    stored = Pose.from_matrix(dataset.frames[1].meta["tracker_camera_T_target"])
    assert stored.is_close(tracked[1], rot_tol_rad=1e-12, trans_tol_m=1e-12)


def test_capture_refuses_an_existing_set_unless_appending(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    robot, tracked = _poses(rng, 3), _poses(rng, 3)
    _press(_config(tmp_path), robot, tracked, "\nq\n")
    with pytest.raises(InvalidInputError, match="already holds a data set; pass --append"):
        _press(_config(tmp_path), robot, tracked, "\n")
    tf = FakeTf(robot[1:], tracked[1:])
    out = io.StringIO()
    run_capture(
        _config(tmp_path, append=True), tf, images=None, stdin=io.StringIO("\n\n"), stdout=out
    )
    assert "(3 in " in out.getvalue()
    names = [f.name for f in load_dataset(tmp_path / "set").frames]
    assert names == ["000", "001", "002"]


def test_capture_command_line_checks_without_ros(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(
        InvalidInputError, match="expected --image-topic, or --tracker-frame with --target-frame"
    ):
        config_from_args(build_parser().parse_args(["--out", str(tmp_path)]))
    with pytest.raises(InvalidInputError, match="--target: required with --image-topic"):
        config_from_args(build_parser().parse_args(["--image-topic", "/camera/image_raw"]))
    config = config_from_args(
        build_parser().parse_args(
            ["--out", str(tmp_path / "s"), "--tracker-frame", "cam", "--target-frame", "tag_20"]
        )
    )
    assert (config.base_frame, config.flange_frame) == ("base_link", "tool0")
    if importlib.util.find_spec("rclpy") is not None:
        pytest.skip("rclpy is installed here; the no-ROS message cannot be checked")
    code = main(
        ["--out", str(tmp_path / "s"), "--tracker-frame", "cam", "--target-frame", "tag_20"]
    )
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("handeye-ros2-capture: error: rclpy is not available; source your ROS 2")
    assert main(["--out", str(tmp_path)]) == 1
    assert "expected --image-topic" in capsys.readouterr().err


class FakeJoints:
    """Joint states: one configuration per sample, in the order the driver sends them."""

    def __init__(self, joints: list[tuple[float, ...]]) -> None:
        self.joints = joints
        self.calls = 0

    def joint_positions(self) -> tuple[float, ...] | None:
        self.calls += 1
        return self.joints[self.calls - 1]


def test_capture_records_joint_states_and_the_robot_model(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    robot, tracked = _poses(rng, 2), _poses(rng, 2)
    joints = [tuple(rng.uniform(-1.0, 1.0, 6).tolist()) for _ in range(2)]
    config = _config(tmp_path, robot_model="ur5e")
    run_capture(
        config,
        FakeTf(robot, tracked),
        images=None,
        joints=FakeJoints(joints),
        stdin=io.StringIO("\n\nq\n"),
        stdout=io.StringIO(),
    )
    dataset = load_dataset(tmp_path / "set")
    assert [f.joints_rad for f in dataset.frames] == joints
    assert dataset.robot is not None
    assert dataset.robot.model == "ur5e"
    with pytest.raises(InvalidInputError, match="expected one of"):
        _config(tmp_path, robot_model="r2d2")


def test_capture_checks_each_image_for_the_target(tmp_path: Path, rng: np.random.Generator) -> None:
    robot, tracked = _poses(rng, 2), _poses(rng, 2)
    config = CaptureConfig(
        out_dir=tmp_path / "set", base_frame="base_link", flange_frame="tool0", target=BOARD
    )
    out = io.StringIO()
    saved = run_capture(
        config,
        FakeTf(robot, tracked),
        images=FakeCamera(rng, blank=True),
        stdin=io.StringIO("\n"),
        stdout=out,
    )
    assert saved == 0
    assert "skipped: " in out.getvalue()
    assert not (tmp_path / "set" / "dataset.json").exists()
    assert load_session(tmp_path / "set").attempts[0].reason is SkipReason.TARGET_NOT_VISIBLE


def test_capture_checks_the_out_dir_before_anything_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    argv = ["--out", str(blocker), "--tracker-frame", "cam", "--target-frame", "tag_20"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"handeye-ros2-capture: error: --out {blocker}: cannot write there")
    assert err.count("\n") == 1
    # A data set that no capture session wrote is not continued.
    other = tmp_path / "other"
    other.mkdir()
    (other / "dataset.json").write_text("{}")
    with pytest.raises(InvalidInputError, match="no capture session wrote"):
        run_capture(
            CaptureConfig(out_dir=other, base_frame="b", flange_frame="f", append=True),
            FakeTf([], []),
            images=None,
            stdin=io.StringIO(""),
            stdout=io.StringIO(),
        )


def _sim_samples(rng: np.random.Generator, n: int):
    """Robot poses and tracked target poses of a noise-free simulated cell."""
    from handeye.sim import RobotNoise, make_sim_scene, sample_views

    scene = make_sim_scene(rng=rng, robot_noise=RobotNoise.none())
    robot, tracked = [], []
    for view in sample_views(scene, n, rng=rng):
        scene.robot.move_to_pose(view)
        robot.append(scene.robot.measured_flange_pose())
        tracked.append(scene.camera.true_camera_T_target())
    return scene, robot, tracked


def test_capture_takes_the_calibration_flags_and_solves(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    scene, robot, tracked = _sim_samples(rng, 6)
    frames = ["--tracker-frame", "camera_optical", "--target-frame", "tag_20"]
    flags = ["--solve", "--solver", "opencv", "--method", "PARK"]
    args = build_parser().parse_args(["--out", str(tmp_path / "set"), *frames, *flags])
    config = config_from_args(args)
    options = solve_options(args, config)
    assert (options.solver.value, options.method_name) == ("opencv", "PARK")
    _press(config, robot, tracked, "\n" * 6)
    out = io.StringIO()
    doc = solve_session(config.out_dir, options, out)
    assert "verdict:" in out.getvalue()
    assert (config.out_dir / "result.json").is_file()
    mount = Pose.from_matrix(doc["flange_T_camera"])
    assert mount.translation_distance_to(scene.mount) < 1e-6
    hybrid = build_parser().parse_args(
        ["--tracker-frame", "c", "--target-frame", "t", "--solve", "--solver", "hybrid"]
    )
    with pytest.raises(InvalidInputError, match="--solver hybrid: expected images of the target"):
        solve_options(hybrid, config_from_args(hybrid))
    with pytest.raises(InvalidInputError, match="--robot-noise-mm: expected >= 0 mm"):
        solve_options(build_parser().parse_args(["--robot-noise-mm", "-1"]), config)


def test_capture_session_resumes_through_calibrate(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    import handeye.cli.main as cli_main
    from handeye.ros import live

    scene, robot, tracked = _sim_samples(rng, 6)
    folder = tmp_path / "set"
    _press(_config(tmp_path), robot, tracked, "\n\nq\n")
    assert load_session(folder).meta["backend"] == "ros"
    closed: list[bool] = []

    def fake_sources(**kwargs: object) -> live.RosSources:
        assert kwargs["joint_states_topic"] == "joint_states"
        closed.append(False)
        return live.RosSources(
            tf=FakeTf(robot[2:], tracked[2:]),  # type: ignore[arg-type]
            images=None,
            joints=None,
            close=lambda: closed.append(True),
        )

    monkeypatch.setattr(live, "open_ros_sources", fake_sources)
    monkeypatch.setattr("sys.stdin", io.StringIO("\n\n\n\nq\n"))
    if "calibrate" not in cli_main.COMMANDS:
        monkeypatch.setattr(cli_main, "COMMANDS", (*cli_main.COMMANDS, "calibrate"))
    argv = ["-q", "calibrate", "--resume", str(folder), "--solver", "opencv", "--json"]
    assert cli_main.main(argv) == 0
    captured = capsys.readouterr()
    assert closed == [False, True]
    assert "enter to save a sample" in captured.err  # prompts on stderr, the result on stdout
    names = [f.name for f in load_dataset(folder).frames]
    assert names == [f"{i:03d}" for i in range(6)]
    mount = Pose.from_matrix(json.loads(captured.out)["flange_T_camera"])
    assert mount.translation_distance_to(scene.mount) < 1e-6


def test_capture_session_resume_without_ros_2_is_one_line(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    import handeye.cli.main as cli_main

    if importlib.util.find_spec("rclpy") is not None:
        pytest.skip("rclpy is installed here; the no-ROS message cannot be checked")
    robot, tracked = _poses(rng, 1), _poses(rng, 1)
    _press(_config(tmp_path), robot, tracked, "\n")
    if "calibrate" not in cli_main.COMMANDS:
        monkeypatch.setattr(cli_main, "COMMANDS", (*cli_main.COMMANDS, "calibrate"))
    assert cli_main.main(["-q", "calibrate", "--resume", str(tmp_path / "set")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("handeye: error: rclpy is not available; source your ROS 2 setup")
    assert err.count("\n") == 1


def test_capture_stops_when_the_goal_is_reached(tmp_path: Path, rng: np.random.Generator) -> None:
    from handeye.session import GoalCheck

    class EnoughAtThree:
        min_frames = 2

        def as_dict(self) -> dict[str, object]:
            return {"rule": "count", "enough": 3}

        def check(self, folder: Path) -> GoalCheck:
            n = len(load_dataset(folder).frames)
            return GoalCheck(n_frames=n, reached=n >= 3, summary=f"{n} samples")

    robot, tracked = _poses(rng, 6), _poses(rng, 6)
    out = io.StringIO()
    saved = run_capture(
        _config(tmp_path),
        FakeTf(robot, tracked),
        images=None,
        stdin=io.StringIO("\n" * 6),
        stdout=out,
        stop_rule=EnoughAtThree(),
    )
    assert saved == 3  # the operator pressed Enter six times; the goal ended it at three
    text = out.getvalue()
    assert "goal: 2 samples\n" in text
    assert "goal: 3 samples - enough samples, stopping\n" in text
    assert load_session(tmp_path / "set").status.value == "goal-reached"
    # The node's flags make the sigma rule (the solver must report a 1-sigma).
    from handeye.cli.ros_capture import goal_rule

    args = build_parser().parse_args(
        [
            "--out",
            str(tmp_path / "other"),
            "--tracker-frame",
            "c",
            "--target-frame",
            "t",
            "--until-sigma-mm",
            "0.2",
            "--solver",
            "bundle",
        ]
    )
    config = config_from_args(args)
    rule = goal_rule(args, config, solve_options(args, config))
    assert rule is not None
    assert rule.goal.translation_m == pytest.approx(2e-4)


def test_capture_guided_prints_the_adaptive_suggestion_before_each_prompt(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    import dataclasses

    from handeye.calibration import calibrate_dataset
    from handeye.planning.adaptive import suggest
    from handeye.planning.advice import SigmaGoal
    from handeye.session import GoalCheck, start_capture
    from handeye.sim.backend import PlanKind, SimBackend, SimSettings

    # The solve the node's rule would hold: a simulated eye-in-hand session of 8 frames.
    sim = SimBackend(SimSettings(setup=Setup.EYE_IN_HAND, robot="ur5e", seed=5, plan=PlanKind.BEST))
    start_capture(sim, tmp_path / "sim", n_poses=8, max_attempts=24)
    dataset = load_dataset(tmp_path / "sim")
    cal = calibrate_dataset(dataclasses.replace(dataset, frames=dataset.frames[:8]))
    goal = SigmaGoal(translation_m=1e-5, rotation_rad=1e-5)  # far: every step has advice

    class Holding:
        min_frames = 100  # never solves here: `latest` is the solve above

        def __init__(self) -> None:
            self.goal = goal

        def latest(self) -> object:
            return cal

        def as_dict(self) -> dict[str, object]:
            return goal.as_dict()

        def check(self, folder: Path) -> GoalCheck:
            raise AssertionError

    suggestion = suggest(cal, goal)
    assert suggestion is not None
    now = goal.ratio(cal.mount, np.asarray(cal.covariance))
    assert suggestion.predicted_ratio < now  # the suggested view is predicted to help
    robot, tracked = _poses(rng, 2), _poses(rng, 2)
    out = io.StringIO()
    saved = run_capture(
        _config(tmp_path, target=BOARD, image_topic="/camera/image_raw"),
        FakeTf(robot, tracked),
        images=FakeCamera(rng),
        stdin=io.StringIO("\n\n"),
        stdout=out,
        stop_rule=Holding(),  # type: ignore[arg-type]
        guided=True,
    )
    assert saved == 2
    assert out.getvalue().count(suggestion.words() + "\n") == 3  # before each of the 3 prompts
    assert suggestion.words().startswith("suggested next: flange at (")
    with pytest.raises(InvalidInputError, match=r"--plan adaptive: expected images of the target"):
        run_capture(
            _config(tmp_path / "poses"),
            FakeTf(robot, tracked),
            images=None,
            stdin=io.StringIO("\n"),
            stdout=io.StringIO(),
            stop_rule=Holding(),  # type: ignore[arg-type]
            guided=True,
        )
    with pytest.raises(InvalidInputError, match=r"--plan adaptive: expected a goal to plan"):
        run_capture(
            _config(tmp_path, append=True),
            FakeTf(robot, tracked),
            images=None,
            stdin=io.StringIO("\n"),
            stdout=io.StringIO(),
            guided=True,
        )
    assert (
        main(
            [
                "--out",
                str(tmp_path / "g"),
                "--tracker-frame",
                "c",
                "--target-frame",
                "t",
                "--plan",
                "adaptive",
            ]
        )
        == 1
    )
    assert "--plan adaptive: expected a goal to plan towards" in capsys.readouterr().err
