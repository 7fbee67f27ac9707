"""`handeye-ros2-capture`: the arm-demos capture node, writing a handeye data set directly.

Press Enter to save a sample, `q` (then Enter) to quit. Each sample is persisted as it is
taken: the first creates `OUT/dataset.json` (`handeye.dataset.save_dataset`), later ones are
appended (`handeye.dataset.append_frame`), so nothing is lost when the node dies. A sample is
the robot pose (TF `base -> flange`) plus either the tracker's TF (`tracker -> target`,
pose-only frames, as arm-demos records) or, with an image topic, the latest image written
as `OUT/images/NNN.png` (intrinsics from the camera_info topic; the tracker pose, when its
frames are given too, is kept in the frame's `meta`).

The loop (`run_capture`) only talks to two small interfaces, so it is tested without ROS:
`TransformSource.lookup(parent, child) -> Pose` (latest transform) and `ImageSource`
(`latest_image()`, `camera_model()`). `main` builds their rclpy / tf2_ros implementations;
rclpy is imported only when the node runs.

Conventions:
    `lookup(parent, child)` returns `parent_T_child` (tf2's `lookup_transform(parent,
    child, Time())`), so `base_T_flange = lookup(base, flange)` and `camera_T_target =
    lookup(tracker, target)`.
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np
from numpy.typing import NDArray

from handeye.camera import CameraModel
from handeye.dataset import DATASET_FILE, Dataset, Frame, append_frame, load_dataset, save_dataset
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.setup import Setup
from handeye.targets import Target

logger = logging.getLogger(__name__)

PROG = "handeye-ros2-capture"
IMAGES_DIR = "images"
QUIT_WORDS = ("q", "quit", "exit")


class CaptureUnavailableError(HandEyeError):
    """A transform or image needed for a sample is not available (the sample is skipped)."""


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


@dataclass(frozen=True, slots=True, kw_only=True)
class CaptureConfig:
    """What the node records.

    Attributes:
        out_dir: Data set folder (created; must not hold a data set unless `append`).
        base_frame: Robot base TF frame.
        flange_frame: Robot tool TF frame.
        tracker_frame: Tracker camera frame (pose-only frames), with target_frame.
        target_frame: Target frame the tracker publishes.
        setup: Eye-in-hand or eye-to-hand.
        target: The calibration target (required for image frames).
        append: Add to an existing data set in `out_dir` instead of refusing.
    """

    out_dir: Path
    base_frame: str
    flange_frame: str
    tracker_frame: str | None = None
    target_frame: str | None = None
    setup: Setup = Setup.EYE_IN_HAND
    target: Target | None = None
    append: bool = False

    def __post_init__(self) -> None:
        if (self.tracker_frame is None) != (self.target_frame is None):
            msg = (
                f"capture: tracker_frame and target_frame go together, got {self.tracker_frame!r} "
                f"and {self.target_frame!r}"
            )
            raise InvalidInputError(msg)


def _check_out_dir(config: CaptureConfig) -> int:
    """Return the number of frames already in `out_dir` (0 for a new data set)."""
    if not (config.out_dir / DATASET_FILE).exists():
        return 0
    if not config.append:
        msg = (
            f"capture: {config.out_dir} already holds a data set; pass --append to add to it "
            "or choose another folder"
        )
        raise InvalidInputError(msg)
    existing = load_dataset(config.out_dir)
    if existing.setup is not config.setup:
        msg = (
            f"capture: {config.out_dir} holds a {existing.setup.value} data set, expected "
            f"{config.setup.value}"
        )
        raise InvalidInputError(msg)
    return len(existing.frames)


def _write_png(path: Path, image: NDArray[Any]) -> None:
    import cv2

    from handeye.files import atomic_write_bytes

    ok, data = cv2.imencode(".png", np.asarray(image))
    if not ok:
        msg = f"capture: cannot encode a {np.shape(image)} image as PNG"
        raise CaptureUnavailableError(msg)
    atomic_write_bytes(path, bytes(data.tobytes()))


def take_sample(
    config: CaptureConfig, tf: TransformSource, images: ImageSource | None, index: int
) -> tuple[Frame, CameraModel | None]:
    """Look up the transforms (and grab the image) of one sample; write its image.

    Returns:
        The frame and the camera model known at that moment.

    Raises:
        CaptureUnavailableError: If a transform or the image is not available.
    """
    base_T_flange = tf.lookup(config.base_frame, config.flange_frame)
    tracked = None
    if config.tracker_frame is not None and config.target_frame is not None:
        tracked = tf.lookup(config.tracker_frame, config.target_frame)
    name = f"{index:03d}"
    if images is None:
        if tracked is None:  # pragma: no cover - run_capture checks the configuration
            msg = "capture: expected an image source or tracker frames"
            raise InvalidInputError(msg)
        return Frame(base_T_flange=base_T_flange, camera_T_target=tracked, name=name), None
    image = images.latest_image()
    relative = f"{IMAGES_DIR}/{name}.png"
    _write_png(config.out_dir / relative, image)
    meta: dict[str, Any] = {}
    if tracked is not None:
        meta["tracker_camera_T_target"] = tracked.as_matrix().tolist()
    frame = Frame(base_T_flange=base_T_flange, image=relative, name=name, meta=meta)
    return frame, images.camera_model()


def persist(config: CaptureConfig, frame: Frame, camera: CameraModel | None, index: int) -> None:
    """Write the first frame as a new data set, append later ones."""
    if index == 0:
        dataset = Dataset(
            setup=config.setup,
            target=config.target,
            camera=camera,
            frames=(frame,),
            root=config.out_dir,
            meta={
                "capture": {
                    "tool": PROG,
                    "base_frame": config.base_frame,
                    "flange_frame": config.flange_frame,
                    "tracker_frame": config.tracker_frame,
                    "target_frame": config.target_frame,
                }
            },
        )
        save_dataset(dataset, config.out_dir)
    else:
        append_frame(config.out_dir, frame)


def run_capture(
    config: CaptureConfig,
    tf: TransformSource,
    *,
    images: ImageSource | None,
    stdin: TextIO,
    stdout: TextIO,
) -> int:
    """Run the interactive loop: Enter saves a sample, `q` quits (so does end of input).

    Args:
        config: Frames, output folder, setup and target.
        tf: Latest transforms.
        images: Latest images and intrinsics (None: pose-only frames from the tracker).
        stdin: Where the key presses come from.
        stdout: Where the prompts and confirmations go.

    Returns:
        The number of samples saved in this run.

    Raises:
        InvalidInputError: If the configuration is inconsistent or `out_dir` holds another
            data set.
    """
    if images is None and config.tracker_frame is None:
        msg = "capture: expected an image topic or tracker and target frames, got neither"
        raise InvalidInputError(msg)
    if images is not None and config.target is None:
        msg = "capture: target: required with an image topic (the data set must name the board)"
        raise InvalidInputError(msg)
    index = _check_out_dir(config)
    config.out_dir.mkdir(parents=True, exist_ok=True)
    saved = 0
    stdout.write("enter to save a sample, q to quit\n")
    stdout.flush()
    for line in stdin:
        if line.strip().lower() in QUIT_WORDS:
            break
        try:
            frame, camera = take_sample(config, tf, images, index)
        except CaptureUnavailableError as err:
            stdout.write(f"skipped: {err}\n")
            stdout.flush()
            logger.warning("skipped a sample: %s", err)
            continue
        persist(config, frame, camera, index)
        index += 1
        saved += 1
        stdout.write(f"saved sample {index} to {config.out_dir / DATASET_FILE}\n")
        stdout.flush()
    total = index
    stdout.write(f"saved {saved} samples this run ({total} in {config.out_dir / DATASET_FILE})\n")
    stdout.flush()
    return saved


# ---- the ROS 2 node ---------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The command line of `handeye-ros2-capture`."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Record hand-eye samples from a running ROS 2 system into a handeye data set: "
            "press Enter to save a sample (keep the arm still), q to quit."
        ),
        epilog=(
            "examples:\n"
            f"  {PROG} --out calib-set --tracker-frame oakd_pro_camera_rgb_optical_frame_wrist "
            "--target-frame tag_20\n"
            f"  {PROG} --out calib-set --image-topic /camera/image_raw "
            "--camera-info-topic /camera/camera_info --target chessboard:9x6:0.025\n"
            "  handeye solve calib-set/ --method all"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default="calib-set", help="data set folder (default calib-set)")
    parser.add_argument("--base-frame", default="base_link", help="robot base TF frame")
    parser.add_argument("--flange-frame", default="tool0", help="robot tool TF frame")
    parser.add_argument("--tracker-frame", help="tracker camera frame (pose-only samples)")
    parser.add_argument("--target-frame", help="target frame the tracker publishes, e.g. tag_20")
    parser.add_argument("--image-topic", help="sensor_msgs/Image or CompressedImage topic")
    parser.add_argument("--camera-info-topic", help="sensor_msgs/CameraInfo topic")
    parser.add_argument(
        "--target", help="target spec (with --image-topic), e.g. chessboard:9x6:0.025"
    )
    parser.add_argument(
        "--setup", choices=("eye-in-hand", "eye-to-hand"), default="eye-in-hand", help="mounting"
    )
    parser.add_argument("--append", action="store_true", help="add to an existing data set")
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
    return CaptureConfig(
        out_dir=Path(args.out),
        base_frame=args.base_frame,
        flange_frame=args.flange_frame,
        tracker_frame=args.tracker_frame,
        target_frame=args.target_frame,
        setup=Setup.parse(args.setup),
        target=parse_target(args.target) if args.target else None,
        append=bool(args.append),
    )


def _pose_from_transform(transform: Any) -> Pose:
    t, q = transform.translation, transform.rotation
    return Pose.from_quat_xyzw([q.x, q.y, q.z, q.w], [t.x, t.y, t.z])


class _Tf2Source:
    """TransformSource over a tf2_ros Buffer (latest transforms)."""

    def __init__(self, buffer: Any, time_zero: Any, errors: type[BaseException]) -> None:
        self._buffer = buffer
        self._time_zero = time_zero
        self._errors = errors  # tf2_ros.TransformException

    def lookup(self, parent: str, child: str) -> Pose:
        try:
            stamped = self._buffer.lookup_transform(parent, child, self._time_zero)
        except self._errors as err:
            msg = f"tf {parent} -> {child}: {err}"
            raise CaptureUnavailableError(" ".join(msg.split())) from None
        return _pose_from_transform(stamped.transform)


class _TopicImages:
    """ImageSource over an image subscription and an optional camera_info subscription."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._image: Any = None
        self._info: Any = None

    def on_image(self, msg: Any) -> None:
        with self._lock:
            self._image = msg

    def on_info(self, msg: Any) -> None:
        with self._lock:
            self._info = msg

    def latest_image(self) -> NDArray[Any]:
        from handeye.ros.images import image_from_message

        with self._lock:
            msg = self._image
        if msg is None:
            text = "no image received yet on the image topic"
            raise CaptureUnavailableError(text)
        try:
            return image_from_message(msg)
        except InvalidInputError as err:
            raise CaptureUnavailableError(str(err)) from None

    def camera_model(self) -> CameraModel | None:
        from handeye.ros.images import camera_from_info

        with self._lock:
            info = self._info
        return None if info is None else camera_from_info(info)


def _run_node(config: CaptureConfig, args: argparse.Namespace) -> int:  # pragma: no cover - ROS
    # Imported by name: ROS 2's Python packages come from the sourced ROS environment, not
    # from this distribution's dependencies (and have no type information).
    rclpy = importlib.import_module("rclpy")
    executors = importlib.import_module("rclpy.executors")
    rclpy_node = importlib.import_module("rclpy.node")
    rclpy_time = importlib.import_module("rclpy.time")
    tf2_ros = importlib.import_module("tf2_ros")

    rclpy.init()
    node = rclpy_node.Node("handeye_capture")
    buffer = tf2_ros.Buffer()
    tf2_ros.TransformListener(buffer, node)
    images: _TopicImages | None = None
    if args.image_topic:
        qos = importlib.import_module("rclpy.qos")
        sensor_msgs = importlib.import_module("sensor_msgs.msg")
        images = _TopicImages()
        compressed = args.image_topic.rstrip("/").endswith("compressed")
        msg_type = sensor_msgs.CompressedImage if compressed else sensor_msgs.Image
        node.create_subscription(
            msg_type, args.image_topic, images.on_image, qos.qos_profile_sensor_data
        )
        if args.camera_info_topic:
            node.create_subscription(
                sensor_msgs.CameraInfo, args.camera_info_topic, images.on_info, 10
            )
    executor = executors.MultiThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        tf = _Tf2Source(buffer, rclpy_time.Time(), tf2_ros.TransformException)
        run_capture(config, tf, images=images, stdin=sys.stdin, stdout=sys.stdout)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the capture node; return the exit code (1 on a handeye error or without ROS 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        config = config_from_args(args)
        _check_out_dir(config)
    except HandEyeError as err:
        sys.stderr.write(f"{PROG}: error: {' '.join(str(err).split())}\n")
        return 1
    if importlib.util.find_spec("rclpy") is None:
        sys.stderr.write(
            f"{PROG}: error: rclpy is not available; source your ROS 2 setup "
            "(e.g. /opt/ros/humble/setup.bash) and run again\n"
        )
        return 1
    try:
        return _run_node(config, args)
    except HandEyeError as err:  # pragma: no cover - needs ROS
        sys.stderr.write(f"{PROG}: error: {' '.join(str(err).split())}\n")
        return 1
    except KeyboardInterrupt:  # pragma: no cover - needs ROS
        sys.stderr.write(f"{PROG}: interrupted\n")
        return 130


__all__ = [
    "PROG",
    "CaptureConfig",
    "CaptureUnavailableError",
    "ImageSource",
    "TransformSource",
    "build_parser",
    "config_from_args",
    "main",
    "persist",
    "run_capture",
    "take_sample",
]
