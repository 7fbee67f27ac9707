"""The ROS 2 capture node's capture: a session folder recorded with the engine (no ROS needed).

The node (`handeye.cli.ros_capture`, `handeye-ros2-capture`) runs the capture engine
(`handeye.session`) on a `RosBackend`, with a plan made of the operator's key presses (Enter
gives a `STAY` entry: the arm is where the operator moved it; `q` ends the plan). Each sample
is the robot pose (TF `base -> flange`), the joint positions (`sensor_msgs/JointState` on
`joint_states`), and either the tracker's TF (`tracker -> target`, pose-only frames, as
arm-demos records) or, with an image topic, the latest image checked for the target and
written as `OUT/images/NNN.png` (intrinsics from the camera_info topic; the tracker pose,
when its frames are given too, is kept in the frame's `meta`). Every sample is persisted as
it is taken; the folder is a session folder that `--append` (or `handeye calibrate --resume
OUT`) continues.

The backend only talks to small interfaces (`handeye.ros.live`), so the capture is tested
without ROS: `TransformSource.lookup(parent, child) -> Pose` (latest transform),
`ImageSource` (`latest_image()`, `camera_model()`) and `JointSource` (`joint_positions()`);
`RosBackend.open` builds their rclpy / tf2_ros implementations (rclpy is imported only then).

Conventions:
    `lookup(parent, child)` returns `parent_T_child` (tf2's `lookup_transform(parent,
    child, Time())`), so `base_T_flange = lookup(base, flange)` and `camera_T_target =
    lookup(tracker, target)`. Joint positions in radians.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from handeye.choices import Setup
from handeye.data import DATASET_FILE
from handeye.errors import InvalidInputError
from handeye.kinematics import RobotDescription
from handeye.planning.adaptive import PlanGoal, Suggestion, suggest
from handeye.ros.devices import RosRobot, TfTracker, TopicCamera, TrackedImageObserver
from handeye.ros.live import (
    CaptureUnavailableError,
    ImageSource,
    JointSource,
    RosSources,
    TransformSource,
)

if TYPE_CHECKING:
    from handeye.calibration.result import Calibration
from handeye.session import (
    SESSION_FILE,
    STAY,
    CaptureSettings,
    ImageObserver,
    Observer,
    PlanEntry,
    PoseObserver,
    SessionProgress,
    SessionResult,
    StopRule,
    load_session,
    resume_capture,
    start_capture,
)
from handeye.targets import Target, target_from_dict

logger = logging.getLogger(__name__)

PROG = "handeye-ros2-capture"
BACKEND = "ros"
"""`meta.backend` of the sessions this node writes."""
META_VERSION = 1
QUIT_WORDS = ("q", "quit", "exit")
DEFAULT_JOINT_STATES_TOPIC = "joint_states"


@dataclass(frozen=True, slots=True, kw_only=True)
class CaptureConfig:
    """What the node records (stored in `session.json` so that a resume re-creates it).

    Attributes:
        out_dir: Session folder (created; must not hold a session unless `append`).
        base_frame: Robot base TF frame.
        flange_frame: Robot tool TF frame.
        tracker_frame: Tracker camera frame (pose-only frames), with target_frame.
        target_frame: Target frame the tracker publishes.
        setup: Eye-in-hand or eye-to-hand.
        target: The calibration target (required for image frames).
        append: Continue the session in `out_dir` instead of refusing it.
        image_topic: `sensor_msgs/Image` or `CompressedImage` topic (None: pose-only frames).
        camera_info_topic: `sensor_msgs/CameraInfo` topic.
        joint_states_topic: `sensor_msgs/JointState` topic (None: no joints recorded).
        joint_names: Joint names in kinematic order (None: the message's order).
        robot_model: Built-in arm model stored as the data set's `robot` (e.g. "ur5e").
    """

    out_dir: Path
    base_frame: str
    flange_frame: str
    tracker_frame: str | None = None
    target_frame: str | None = None
    setup: Setup = Setup.EYE_IN_HAND
    target: Target | None = None
    append: bool = False
    image_topic: str | None = None
    camera_info_topic: str | None = None
    joint_states_topic: str | None = DEFAULT_JOINT_STATES_TOPIC
    joint_names: tuple[str, ...] | None = None
    robot_model: str | None = None

    def __post_init__(self) -> None:
        if (self.tracker_frame is None) != (self.target_frame is None):
            msg = (
                f"capture: tracker_frame and target_frame go together, got {self.tracker_frame!r} "
                f"and {self.target_frame!r}"
            )
            raise InvalidInputError(msg)
        if self.robot_model is not None:
            RobotDescription(model=self.robot_model)  # validates the name

    def to_meta(self) -> dict[str, Any]:
        """The JSON block stored under `meta.ros` (no output folder: the session knows it)."""
        return {
            "version": META_VERSION,
            "base_frame": self.base_frame,
            "flange_frame": self.flange_frame,
            "tracker_frame": self.tracker_frame,
            "target_frame": self.target_frame,
            "setup": self.setup.value,
            "target": None if self.target is None else self.target.as_dict(),
            "image_topic": self.image_topic,
            "camera_info_topic": self.camera_info_topic,
            "joint_states_topic": self.joint_states_topic,
            "joint_names": None if self.joint_names is None else list(self.joint_names),
            "robot_model": self.robot_model,
        }

    @classmethod
    def from_meta(cls, data: Any, *, out_dir: Path, where: str) -> CaptureConfig:
        """Parse the `meta.ros` block of a session in `out_dir` (continued: `append`).

        Raises:
            InvalidInputError: Naming the field that is missing or invalid.
        """
        if not isinstance(data, Mapping) or data.get("version") != META_VERSION:
            msg = (
                f"{where}: expected a ROS capture block of version {META_VERSION}, got {data!r:.80}"
            )
            raise InvalidInputError(msg)
        try:
            target = data.get("target")
            names = data.get("joint_names")
            return cls(
                out_dir=out_dir,
                base_frame=str(data["base_frame"]),
                flange_frame=str(data["flange_frame"]),
                tracker_frame=data.get("tracker_frame"),
                target_frame=data.get("target_frame"),
                setup=Setup.parse(data["setup"], where=f"{where}.setup"),
                target=None
                if target is None
                else target_from_dict(target, where=f"{where}.target"),
                append=True,
                image_topic=data.get("image_topic"),
                camera_info_topic=data.get("camera_info_topic"),
                joint_states_topic=data.get("joint_states_topic"),
                joint_names=None if names is None else tuple(str(n) for n in names),
                robot_model=data.get("robot_model"),
            )
        except (KeyError, TypeError) as err:
            msg = f"{where}: expected base_frame, flange_frame, setup, ...; {err!r}"
            raise InvalidInputError(msg) from None

    def dataset_meta(self) -> dict[str, Any]:
        """The data set's `meta.capture` block."""
        return {
            "capture": {
                "tool": PROG,
                "base_frame": self.base_frame,
                "flange_frame": self.flange_frame,
                "tracker_frame": self.tracker_frame,
                "target_frame": self.target_frame,
            }
        }


def observer_for(
    config: CaptureConfig, tf: TransformSource, images: ImageSource | None
) -> Observer:
    """Images (checked for the target), tracked poses, or both, as the configuration says.

    Raises:
        InvalidInputError: If neither an image source nor tracker frames are configured, or
            images come without a target.
    """
    tracker = None
    if config.tracker_frame is not None and config.target_frame is not None:
        tracker = TfTracker(tf, config.tracker_frame, config.target_frame)
    if images is None:
        if tracker is None:
            msg = "capture: expected an image topic or tracker and target frames, got neither"
            raise InvalidInputError(msg)
        return PoseObserver(tracker)
    if config.target is None:
        msg = "capture: target: required with an image topic (the data set must name the board)"
        raise InvalidInputError(msg)
    observer = ImageObserver(TopicCamera(images), config.target)
    return observer if tracker is None else TrackedImageObserver(observer, tracker)


def keypress_plan(
    stdin: TextIO, stdout: TextIO, *, guide: Callable[[], Suggestion | None] | None = None
) -> Iterator[PlanEntry]:
    """One `STAY` entry per Enter; `q` (or the end of input) ends the plan.

    With `guide` (`--plan adaptive`), each prompt first prints the pose the adaptive plan
    suggests from the solve of the samples so far (`handeye.planning.adaptive.suggest`); the
    sample records where the operator put the arm, suggested or not.
    """
    stdout.write("enter to save a sample, q to quit\n")
    stdout.flush()
    lines = iter(stdin)
    while True:
        suggestion = guide() if guide is not None else None
        if suggestion is not None:
            stdout.write(suggestion.words() + "\n")
            stdout.flush()
        line = next(lines, None)
        if line is None or line.strip().lower() in QUIT_WORDS:
            return
        yield STAY


class RosBackend:
    """A ROS 2 system as a capture backend (`handeye.session.Backend`; the module docstring).

    Args:
        config: What to record.
        sources: Latest transforms, images, joint states, and how to stop them.
        stdin: Where the key presses come from.
        stdout: Where the prompts go.
    """

    name = BACKEND
    replays_plan = False

    guide: Callable[[], Suggestion | None] | None = None
    """Set by `guide_towards` (`--plan adaptive`): the suggestion before each prompt."""

    def guide_towards(self, goal: PlanGoal, latest: Callable[[], Calibration | None]) -> None:
        """Print, before each prompt, the view the adaptive plan suggests for `goal`.

        A suggestion that fails is logged and left out: the operator goes on.
        """

        def guide() -> Suggestion | None:
            try:
                return suggest(latest(), goal)
            except Exception:
                logger.warning("adaptive suggestion failed; none shown", exc_info=True)
                return None

        self.guide = guide

    def __init__(
        self, config: CaptureConfig, sources: RosSources, *, stdin: TextIO, stdout: TextIO
    ) -> None:
        self.config = config
        self.sources = sources
        self.robot = RosRobot(
            sources.tf,
            base_frame=config.base_frame,
            flange_frame=config.flange_frame,
            joints=sources.joints,
        )
        self.observer = observer_for(config, sources.tf, sources.images)
        self.stdin = stdin
        self.stdout = stdout

    @classmethod
    def open(cls, config: CaptureConfig, *, stdin: TextIO, stdout: TextIO) -> RosBackend:
        """Start a node with the sources `config` names (`handeye.ros.live`; needs ROS 2).

        Raises:
            HandEyeError: If rclpy is not available.
        """
        from handeye.ros import live

        sources = live.open_ros_sources(
            image_topic=config.image_topic,
            camera_info_topic=config.camera_info_topic,
            joint_states_topic=config.joint_states_topic,
            joint_names=config.joint_names,
        )
        try:
            return cls(config, sources, stdin=stdin, stdout=stdout)
        except BaseException:
            sources.close()
            raise

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any], *, where: str) -> RosBackend:
        """Re-create the node for a session (needs ROS 2); prompts go to stderr.

        Args:
            meta: The session's meta block.
            where: Its `session.json` (the session folder is its parent).

        Raises:
            InvalidInputError: If the block is missing or malformed.
            HandEyeError: If rclpy is not available.
        """
        folder = Path(where).parent
        config = CaptureConfig.from_meta(
            meta.get(BACKEND), out_dir=folder, where=f"{where}: meta.ros"
        )
        return cls.open(config, stdin=sys.stdin, stdout=sys.stderr)

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        return self.config.setup

    @property
    def robot_description(self) -> RobotDescription | None:
        """`--robot-model`, when given."""
        return RobotDescription.of_model(self.config.robot_model)

    @property
    def settings(self) -> CaptureSettings:
        """No settling or retries: the operator presses Enter again."""
        return CaptureSettings(camera_retries=0)

    def plan(self, *, max_attempts: int | None) -> Iterable[PlanEntry]:
        """The operator's key presses (with the adaptive plan's suggestions when guided)."""
        return keypress_plan(self.stdin, self.stdout, guide=self.guide)

    def meta(self) -> dict[str, Any]:
        """The block stored in `session.json` so that a resume re-creates the node's sources."""
        return {"backend": BACKEND, BACKEND: self.config.to_meta()}

    def dataset_meta(self) -> dict[str, Any]:
        """The frames the samples come from."""
        return self.config.dataset_meta()

    def describe(self) -> str:
        """One line about what is recorded."""
        c = self.config
        source = (
            f"images on {c.image_topic}"
            if c.image_topic
            else f"tf {c.tracker_frame} -> {c.target_frame}"
        )
        return f"ROS 2 capture: {c.setup.value}, tf {c.base_frame} -> {c.flange_frame}, {source}"

    def close(self) -> None:
        """Stop the node (if this backend started it)."""
        self.sources.close()


# ---- the loop -----------------------------------------------------------------------------------


class _Printer:
    """Progress as the node's lines on stdout."""

    def __init__(self, stdout: TextIO, folder: Path) -> None:
        self.stdout = stdout
        self.file = folder / DATASET_FILE

    def __call__(self, progress: SessionProgress) -> None:
        attempt = progress.attempt
        if attempt is None:
            return
        if attempt.reason is not None:
            self.stdout.write(f"skipped: {attempt.detail}\n")
            logger.warning("skipped a sample (%s): %s", attempt.reason.value, attempt.detail)
        else:
            self.stdout.write(f"saved sample {progress.kept} to {self.file}\n")
        if progress.goal is not None:
            done = " - enough samples, stopping" if progress.goal.reached else ""
            self.stdout.write(f"goal: {progress.goal.summary}{done}\n")
        self.stdout.flush()


def check_out_dir(config: CaptureConfig) -> int:
    """Check `out_dir` before anything starts; return the frames already kept there.

    Raises:
        InvalidInputError: If it cannot be written, holds a session without `append` (or of
            another setup), or holds a data set no capture session wrote.
    """
    from handeye.files import check_output_folder

    folder = config.out_dir
    check_output_folder(folder, name="--out")
    if (folder / SESSION_FILE).exists():
        if not config.append:
            msg = (
                f"capture: {folder} already holds a data set; pass --append to continue its "
                "session or choose another folder"
            )
            raise InvalidInputError(msg)
        state = load_session(folder)
        config.setup.require(
            state.setup, where=f"capture: session {folder}", because="as configured"
        )
        return state.n_kept
    if (folder / DATASET_FILE).exists():
        msg = (
            f"capture: {folder} already holds a data set that no capture session wrote (no "
            f"{SESSION_FILE}); choose another folder"
        )
        raise InvalidInputError(msg)
    return 0


def capture(
    backend: RosBackend, *, progress: Any = None, stop_rule: StopRule | None = None
) -> SessionResult:
    """Start the session in the backend's folder, or continue it (`append`).

    A stopping rule ends the loop once it says the samples are enough.
    """
    folder = backend.config.out_dir
    if (folder / SESSION_FILE).exists():
        return resume_capture(backend, folder, progress=progress, stop_rule=stop_rule)
    return start_capture(
        backend, folder, n_poses=None, max_attempts=None, progress=progress, stop_rule=stop_rule
    )


def record(backend: RosBackend, *, stop_rule: StopRule | None = None) -> int:
    """Run the interactive loop on a backend; return the samples saved in this run.

    Raises:
        InvalidInputError: If the output folder cannot take this session (`check_out_dir`).
    """
    config = backend.config
    before = check_out_dir(config)
    printer = _Printer(backend.stdout, config.out_dir)
    result = capture(backend, progress=printer, stop_rule=stop_rule)
    total = len(result.frames)
    backend.stdout.write(
        f"saved {total - before} samples this run ({total} in {config.out_dir / DATASET_FILE})\n"
    )
    backend.stdout.flush()
    return total - before


def run_capture(
    config: CaptureConfig,
    tf: TransformSource,
    *,
    images: ImageSource | None,
    joints: JointSource | None = None,
    stdin: TextIO,
    stdout: TextIO,
    stop_rule: StopRule | None = None,
    guided: bool = False,
) -> int:
    """Run the interactive loop: Enter saves a sample, `q` quits (so does end of input).

    A stopping rule (`--until-sigma-mm/-deg`, `--until-error-mm`) also ends it, once it says
    the samples are enough; `guided` (`--plan adaptive`, needs that rule) prints before each
    prompt the view the adaptive plan suggests from the rule's last solve.

    Args:
        config: Frames, topics, output folder, setup and target.
        tf: Latest transforms.
        images: Latest images and intrinsics (None: pose-only frames from the tracker).
        joints: Latest joint states (None: no joints recorded).
        stdin: Where the key presses come from.
        stdout: Where the prompts and confirmations go.
        stop_rule: Asked after every saved sample (None: only the operator stops).
        guided: Print the adaptive plan's suggestion before each prompt.

    Returns:
        The number of samples saved in this run.

    Raises:
        InvalidInputError: If the configuration is inconsistent or `out_dir` holds another
            data set.
    """
    check_out_dir(config)
    sources = RosSources(tf=tf, images=images, joints=joints)
    backend = RosBackend(config, sources, stdin=stdin, stdout=stdout)
    guide(backend, stop_rule, guided)
    return record(backend, stop_rule=stop_rule)


def check_guided(stop_rule: StopRule | None, guided: bool, *, images: bool) -> None:
    """Refuse `--plan adaptive` without a goal or images (checked before anything is recorded).

    Raises:
        InvalidInputError: If guided without a goal (the suggestions plan towards it), or
            without images of the target (a suggestion is a view of it).
    """
    if not guided:
        return
    if getattr(stop_rule, "goal", None) is None or not hasattr(stop_rule, "latest"):
        msg = (
            "--plan adaptive: expected a goal to plan towards (--until-sigma-mm/-deg or "
            "--until-error-mm with --work-point-mm), got none"
        )
        raise InvalidInputError(msg)
    if not images:
        msg = (
            "--plan adaptive: expected images of the target (--image-topic; a suggestion is a "
            "view of it), got tracked poses only"
        )
        raise InvalidInputError(msg)


def guide(backend: RosBackend, stop_rule: StopRule | None, guided: bool) -> None:
    """Guide the operator towards the rule's goal (`--plan adaptive`).

    Raises:
        InvalidInputError: If guided without a goal.
    """
    check_guided(stop_rule, guided, images=backend.config.image_topic is not None)
    if guided:
        folder = backend.config.out_dir
        latest = getattr(stop_rule, "latest_for", None)
        backend.guide_towards(
            stop_rule.goal,  # type: ignore[union-attr]
            (lambda: latest(folder)) if latest is not None else stop_rule.latest,  # type: ignore[union-attr]
        )


__all__ = [
    "BACKEND",
    "PROG",
    "CaptureConfig",
    "CaptureUnavailableError",
    "ImageSource",
    "JointSource",
    "RosBackend",
    "TransformSource",
    "capture",
    "check_guided",
    "check_out_dir",
    "guide",
    "keypress_plan",
    "observer_for",
    "record",
    "run_capture",
]
