"""`handeye-ros2-capture`: the ROS 2 capture node, recording a session folder with the engine.

Press Enter to save a sample, `q` (then Enter) to quit. The node runs the capture engine
(`handeye.session`) with a plan made of the operator's key presses (`STAY` entries: the arm
is where the operator moved it): each sample is the robot pose (TF `base -> flange`), the
joint positions (`sensor_msgs/JointState` on `joint_states`), and either the tracker's TF
(`tracker -> target`, pose-only frames, as arm-demos records) or, with an image topic, the
latest image checked for the target and written as `OUT/images/NNN.png` (intrinsics from the
camera_info topic; the tracker pose, when its frames are given too, is kept in the frame's
`meta`). Every sample is persisted as it is taken; the folder is a session folder:
`--append` continues it (here, or with `handeye calibrate --resume OUT`), `--solve` solves
it at the end through `handeye.calibration.calibrate_dataset` and writes `OUT/result.json`,
taking the same calibration flags as `handeye calibrate`.

The engine only talks to small interfaces, so the node is tested without ROS:
`TransformSource.lookup(parent, child) -> Pose` (latest transform), `ImageSource`
(`latest_image()`, `camera_model()`) and `JointSource` (`joint_positions()`). `main` builds
their rclpy / tf2_ros implementations (`handeye.ros.live`); rclpy is imported only when the
node runs.

Conventions:
    `lookup(parent, child)` returns `parent_T_child` (tf2's `lookup_transform(parent,
    child, Time())`), so `base_T_flange = lookup(base, flange)` and `camera_T_target =
    lookup(tracker, target)`. Joint positions in radians.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np
from numpy.typing import NDArray

from handeye.camera import CameraModel
from handeye.dataset import DATASET_FILE
from handeye.errors import HandEyeError, InvalidInputError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.kinematics import RobotDescription
from handeye.ros.live import CaptureUnavailableError
from handeye.session import (
    SESSION_FILE,
    STAY,
    CaptureError,
    CaptureSettings,
    ImageObserver,
    MotionPlanningError,
    Observation,
    Observer,
    PlanEntry,
    PoseObserver,
    RobotStateError,
    SessionProgress,
    SessionResult,
    load_session,
    resume_capture,
    start_capture,
)
from handeye.setup import Setup
from handeye.targets import Target, target_from_dict

logger = logging.getLogger(__name__)

PROG = "handeye-ros2-capture"
BACKEND = "ros"
"""`meta.backend` of the sessions this node writes."""
META_VERSION = 1
QUIT_WORDS = ("q", "quit", "exit")
DEFAULT_JOINT_STATES_TOPIC = "joint_states"


class TransformSource(Protocol):
    """The latest transforms of a TF tree."""

    def lookup(self, parent: str, child: str) -> Pose:
        """Return the latest `parent_T_child`; raise CaptureUnavailableError when unknown."""
        ...


class ImageSource(Protocol):
    """The latest image of a camera topic and the camera's intrinsics."""

    def latest_image(self) -> NDArray[Any]:
        """Return the latest image (grey, or BGR); raise CaptureUnavailableError if none."""
        ...

    def camera_model(self) -> CameraModel | None:
        """Return the camera's intrinsics (camera_info), or None when not known (yet)."""
        ...


class JointSource(Protocol):
    """The latest joint positions the robot driver published."""

    def joint_positions(self) -> tuple[float, ...] | None:
        """Return them in radians (None: none received); CaptureUnavailableError if unusable."""
        ...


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


# ---- the engine's protocols over TF and topics --------------------------------------------------


class RosRobot:
    """The arm as TF and joint states report it (a session `Robot` that never moves)."""

    def __init__(self, tf: TransformSource, config: CaptureConfig, joints: JointSource | None):
        self.tf = tf
        self.base_frame = config.base_frame
        self.flange_frame = config.flange_frame
        self.joints = joints

    def move_to_pose(self, base_T_flange: Pose) -> None:
        """Refuse: the operator moves the arm (the node's plan only holds STAY entries).

        Raises:
            MotionPlanningError: Always.
        """
        msg = f"{PROG} does not move the arm; move it, then press Enter"
        raise MotionPlanningError(msg)

    def move_to_joints(self, joints_rad: Sequence[float] | NDArray[Any]) -> None:
        """Refuse, as `move_to_pose`.

        Raises:
            MotionPlanningError: Always.
        """
        self.move_to_pose(Pose.identity())

    def flange_pose(self) -> Pose:
        """`base_T_flange` from TF.

        Raises:
            RobotStateError: If TF does not know it.
        """
        try:
            return self.tf.lookup(self.base_frame, self.flange_frame)
        except CaptureUnavailableError as err:
            raise RobotStateError(str(err)) from None

    def joint_positions(self) -> tuple[float, ...] | None:
        """The latest joint state, radians (None without a joint_states topic or message).

        Raises:
            RobotStateError: If the joint state lacks a configured joint.
        """
        if self.joints is None:
            return None
        try:
            return self.joints.joint_positions()
        except CaptureUnavailableError as err:
            raise RobotStateError(str(err)) from None


class TfTracker:
    """A tag detector's TF as a session `Tracker` (`tracker -> target`)."""

    def __init__(self, tf: TransformSource, tracker_frame: str, target_frame: str) -> None:
        self.tf = tf
        self.tracker_frame = tracker_frame
        self.target_frame = target_frame

    def camera_T_target(self) -> Pose:
        """The tracked target pose.

        Raises:
            TargetNotFoundError: If TF has no such transform (the tracker does not see it).
        """
        try:
            return self.tf.lookup(self.tracker_frame, self.target_frame)
        except CaptureUnavailableError as err:
            raise TargetNotFoundError(str(err)) from None


def _eight_bit(image: NDArray[Any]) -> NDArray[Any]:
    """A topic's image as 8-bit grey or BGR (16-bit scaled, alpha dropped)."""
    import cv2

    array = np.asarray(image)
    if array.dtype != np.uint8:
        array = cv2.convertScaleAbs(array, alpha=255.0 / max(float(array.max()), 1.0))
    if array.ndim == 3 and array.shape[2] == 4:
        array = cv2.cvtColor(array, cv2.COLOR_BGRA2BGR)
    return np.asarray(array, dtype=np.uint8)


class TopicCamera:
    """An image topic as a session `Camera`."""

    def __init__(self, images: ImageSource) -> None:
        self.images = images

    def capture(self) -> NDArray[Any]:
        """The latest image.

        Raises:
            CaptureError: If none is available.
        """
        try:
            return _eight_bit(self.images.latest_image())
        except CaptureUnavailableError as err:
            raise CaptureError(str(err)) from None

    def intrinsics(self) -> CameraModel | None:
        """The latest camera_info's intrinsics."""
        return self.images.camera_model()


class TrackedImageObserver:
    """Images checked for the target, with the tracker's pose of it kept in the frame's meta."""

    def __init__(self, images: ImageObserver, tracker: TfTracker) -> None:
        self.images = images
        self.tracker = tracker

    @property
    def target(self) -> Target:
        """The target detected in the images."""
        return self.images.target

    def intrinsics(self) -> CameraModel | None:
        """The camera's intrinsics."""
        return self.images.intrinsics()

    def observe(self) -> Observation:
        """An image with the target, plus `meta.tracker_camera_T_target`.

        Raises:
            CaptureError: If no image is available.
            TargetNotFoundError: If the image or the tracker misses the target.
        """
        tracked = self.tracker.camera_T_target()
        shot = self.images.observe()
        meta = {"tracker_camera_T_target": tracked.as_matrix().tolist()}
        return Observation(image=shot.image, meta=meta)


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


def keypress_plan(stdin: TextIO, stdout: TextIO) -> Iterator[PlanEntry]:
    """One `STAY` entry per Enter; `q` (or the end of input) ends the plan."""
    stdout.write("enter to save a sample, q to quit\n")
    stdout.flush()
    for line in stdin:
        if line.strip().lower() in QUIT_WORDS:
            return
        yield STAY


class RosBackend:
    """A ROS 2 system as a capture backend (`handeye.session.Backend`; the module docstring).

    Args:
        config: What to record.
        tf: Latest transforms.
        images: Latest images and intrinsics (None: pose-only frames from the tracker).
        joints: Latest joint states (None: no joints recorded).
        stdin: Where the key presses come from.
        stdout: Where the prompts go.
        close: Called by `close()` (stops the node).
    """

    name = BACKEND
    replays_plan = False

    def __init__(
        self,
        config: CaptureConfig,
        *,
        tf: TransformSource,
        images: ImageSource | None,
        joints: JointSource | None = None,
        stdin: TextIO,
        stdout: TextIO,
        close: Any = None,
    ) -> None:
        self.config = config
        self.robot = RosRobot(tf, config, joints)
        self.observer = observer_for(config, tf, images)
        self.stdin = stdin
        self.stdout = stdout
        self._close = close

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any], *, where: str) -> RosBackend:
        """Re-create the node's sources for a session (needs ROS 2).

        Args:
            meta: The session's meta block.
            where: Its `session.json` (the session folder is its parent).

        Prompts go to stderr (stdout carries the command's results).

        Raises:
            InvalidInputError: If the block is missing or malformed.
            HandEyeError: If rclpy is not available.
        """
        from handeye.ros import live

        folder = Path(where).parent
        config = CaptureConfig.from_meta(
            meta.get(BACKEND), out_dir=folder, where=f"{where}: meta.ros"
        )
        sources = live.open_ros_sources(
            image_topic=config.image_topic,
            camera_info_topic=config.camera_info_topic,
            joint_states_topic=config.joint_states_topic,
            joint_names=config.joint_names,
        )
        return cls(
            config,
            tf=sources.tf,
            images=sources.images,
            joints=sources.joints,
            stdin=sys.stdin,
            stdout=sys.stderr,
            close=sources.close,
        )

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        return self.config.setup

    @property
    def robot_description(self) -> RobotDescription | None:
        """`--robot-model`, when given."""
        model = self.config.robot_model
        return None if model is None else RobotDescription(model=model)

    @property
    def settings(self) -> CaptureSettings:
        """No settling or retries: the operator presses Enter again."""
        return CaptureSettings(camera_retries=0)

    def plan(self, *, max_attempts: int | None) -> Iterable[PlanEntry]:
        """The operator's key presses."""
        return keypress_plan(self.stdin, self.stdout)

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
        if self._close is not None:
            self._close()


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
        if state.setup is not config.setup:
            msg = (
                f"capture: {folder} holds a {state.setup.value} session, expected "
                f"{config.setup.value}"
            )
            raise InvalidInputError(msg)
        return state.n_kept
    if (folder / DATASET_FILE).exists():
        msg = (
            f"capture: {folder} already holds a data set that no capture session wrote (no "
            f"{SESSION_FILE}); choose another folder"
        )
        raise InvalidInputError(msg)
    return 0


def capture(backend: RosBackend, *, progress: Any = None) -> SessionResult:
    """Start the session in the backend's folder, or continue it (`append`)."""
    folder = backend.config.out_dir
    if (folder / SESSION_FILE).exists():
        return resume_capture(backend, folder, progress=progress)
    return start_capture(backend, folder, n_poses=None, max_attempts=None, progress=progress)


def run_capture(
    config: CaptureConfig,
    tf: TransformSource,
    *,
    images: ImageSource | None,
    joints: JointSource | None = None,
    stdin: TextIO,
    stdout: TextIO,
) -> int:
    """Run the interactive loop: Enter saves a sample, `q` quits (so does end of input).

    Args:
        config: Frames, topics, output folder, setup and target.
        tf: Latest transforms.
        images: Latest images and intrinsics (None: pose-only frames from the tracker).
        joints: Latest joint states (None: no joints recorded).
        stdin: Where the key presses come from.
        stdout: Where the prompts and confirmations go.

    Returns:
        The number of samples saved in this run.

    Raises:
        InvalidInputError: If the configuration is inconsistent or `out_dir` holds another
            data set.
    """
    before = check_out_dir(config)
    backend = RosBackend(config, tf=tf, images=images, joints=joints, stdin=stdin, stdout=stdout)
    result = capture(backend, progress=_Printer(stdout, config.out_dir))
    total = len(result.frames)
    stdout.write(
        f"saved {total - before} samples this run ({total} in {config.out_dir / DATASET_FILE})\n"
    )
    stdout.flush()
    return total - before


# ---- the command line ---------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The command line of `handeye-ros2-capture`."""
    from handeye.cli._common import add_calibration_flags

    parser = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Record hand-eye samples from a running ROS 2 system into a handeye session "
            "folder: press Enter to save a sample (keep the arm still), q to quit. With "
            "--solve, solve it at the end as handeye calibrate does."
        ),
        epilog=(
            "examples:\n"
            f"  {PROG} --out calib-set --tracker-frame oakd_pro_camera_rgb_optical_frame_wrist "
            "--target-frame tag_20\n"
            f"  {PROG} --out calib-set --image-topic /camera/image_raw "
            "--camera-info-topic /camera/camera_info --target chessboard:9x6:0.025 --solve\n"
            f"  {PROG} --out calib-set --append ...   # continue the session\n"
            "  handeye solve calib-set/ --method all"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default="calib-set", help="session folder (default calib-set)")
    parser.add_argument("--base-frame", default="base_link", help="robot base TF frame")
    parser.add_argument("--flange-frame", default="tool0", help="robot tool TF frame")
    parser.add_argument("--tracker-frame", help="tracker camera frame (pose-only samples)")
    parser.add_argument("--target-frame", help="target frame the tracker publishes, e.g. tag_20")
    parser.add_argument("--image-topic", help="sensor_msgs/Image or CompressedImage topic")
    parser.add_argument("--camera-info-topic", help="sensor_msgs/CameraInfo topic")
    parser.add_argument(
        "--joint-states-topic",
        default=DEFAULT_JOINT_STATES_TOPIC,
        help=f"sensor_msgs/JointState topic (default {DEFAULT_JOINT_STATES_TOPIC}; '' for none)",
    )
    parser.add_argument(
        "--joint-names", help="comma-separated joint names in kinematic order (default: as sent)"
    )
    parser.add_argument(
        "--robot-model", help="built-in arm model stored in the data set (ur5e, panda, ...)"
    )
    parser.add_argument(
        "--target", help="target spec (with --image-topic), e.g. chessboard:9x6:0.025"
    )
    parser.add_argument(
        "--setup", choices=("eye-in-hand", "eye-to-hand"), default="eye-in-hand", help="mounting"
    )
    parser.add_argument("--append", action="store_true", help="continue the session in --out")
    parser.add_argument(
        "--solve", action="store_true", help="solve the folder at the end and write result.json"
    )
    add_calibration_flags(parser)
    return parser


def config_from_args(args: argparse.Namespace) -> CaptureConfig:
    """Build the capture configuration from parsed arguments.

    Raises:
        InvalidInputError: If the arguments are inconsistent or the target spec is invalid.
    """
    from handeye.targets import parse_target

    if args.image_topic is None and (args.tracker_frame is None or args.target_frame is None):
        msg = "expected --image-topic, or --tracker-frame with --target-frame"
        raise InvalidInputError(msg)
    if args.camera_info_topic is not None and args.image_topic is None:
        msg = "--camera-info-topic needs --image-topic"
        raise InvalidInputError(msg)
    if args.image_topic is not None and not args.target:
        msg = "--target: required with --image-topic (e.g. chessboard:9x6:0.025)"
        raise InvalidInputError(msg)
    names = getattr(args, "joint_names", None)
    return CaptureConfig(
        out_dir=Path(args.out),
        base_frame=args.base_frame,
        flange_frame=args.flange_frame,
        tracker_frame=args.tracker_frame,
        target_frame=args.target_frame,
        setup=Setup.parse(args.setup),
        target=parse_target(args.target) if args.target else None,
        append=bool(args.append),
        image_topic=args.image_topic,
        camera_info_topic=args.camera_info_topic,
        joint_states_topic=getattr(args, "joint_states_topic", DEFAULT_JOINT_STATES_TOPIC) or None,
        joint_names=tuple(n.strip() for n in names.split(",") if n.strip()) if names else None,
        robot_model=getattr(args, "robot_model", None),
    )


def solve_options(args: argparse.Namespace, config: CaptureConfig) -> Any:
    """The calibration options of `--solve` (checked before anything is recorded).

    Raises:
        InvalidInputError: If a flag is invalid, or the solver needs corners and the node
            records tracked poses only.
    """
    from handeye.cli._common import calibration_options

    options = calibration_options(args)
    if args.solve and options.solver.needs_corners and config.image_topic is None:
        msg = (
            f"--solver {options.solver.value}: expected images of the target (--image-topic), "
            "got tracked poses only; use --solver bundle or opencv"
        )
        raise InvalidInputError(msg)
    return options


def solve_session(folder: Path, options: Any, stdout: TextIO) -> dict[str, Any]:
    """Solve the session folder through `calibrate_dataset` and write `result.json`.

    Raises:
        NotEnoughFramesError: With fewer than 3 samples.
    """
    from handeye.calibration import require_frames
    from handeye.cli.solve import render_table, solve_folder, write_result
    from handeye.dataset import load_dataset

    n_frames = len(load_dataset(folder).frames)
    require_frames(n_frames, n_total=n_frames, what="samples")
    cal = solve_folder(folder, options)
    doc = write_result(folder, cal)
    stdout.write(render_table(cal, doc))
    stdout.write(f"wrote {folder / 'result.json'}\n")
    return doc


def _run_node(config: CaptureConfig, options: Any, solve: bool) -> int:  # pragma: no cover - ROS
    from handeye.ros import live

    sources = live.open_ros_sources(
        image_topic=config.image_topic,
        camera_info_topic=config.camera_info_topic,
        joint_states_topic=config.joint_states_topic,
        joint_names=config.joint_names,
    )
    try:
        run_capture(
            config,
            sources.tf,
            images=sources.images,
            joints=sources.joints,
            stdin=sys.stdin,
            stdout=sys.stdout,
        )
    finally:
        sources.close()
    if solve:
        solve_session(config.out_dir, options, sys.stdout)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the capture node; return the exit code (1 on a handeye error or without ROS 2)."""
    from handeye.ros.live import rclpy_available

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        config = config_from_args(args)
        options = solve_options(args, config)
        check_out_dir(config)
    except HandEyeError as err:
        sys.stderr.write(f"{PROG}: error: {' '.join(str(err).split())}\n")
        return 1
    if not rclpy_available():
        sys.stderr.write(
            f"{PROG}: error: rclpy is not available; source your ROS 2 setup "
            "(e.g. /opt/ros/humble/setup.bash) and run again\n"
        )
        return 1
    try:  # pragma: no cover - needs ROS
        return _run_node(config, options, bool(args.solve))
    except HandEyeError as err:  # pragma: no cover - needs ROS
        sys.stderr.write(f"{PROG}: error: {' '.join(str(err).split())}\n")
        return 1
    except KeyboardInterrupt:  # pragma: no cover - needs ROS
        sys.stderr.write(f"{PROG}: interrupted; continue with --append\n")
        return 130


__all__ = [
    "BACKEND",
    "PROG",
    "CaptureConfig",
    "CaptureUnavailableError",
    "ImageSource",
    "JointSource",
    "RosBackend",
    "RosRobot",
    "TfTracker",
    "TopicCamera",
    "TransformSource",
    "build_parser",
    "capture",
    "check_out_dir",
    "config_from_args",
    "keypress_plan",
    "main",
    "observer_for",
    "run_capture",
    "solve_options",
    "solve_session",
]
