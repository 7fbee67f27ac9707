"""Import a ROS 1 or ROS 2 bag (TF, images, camera_info) as a handeye data set.

Robot poses come from `/tf` and `/tf_static` (chain lookup `base -> flange` through every
intermediate frame, interpolated at each sample time, see `handeye.ros.tf`). Samples are either
images (`--image-topic`, decoded and written as PNG into `OUT/images/`, intrinsics from
`camera_info` when given) or a tracker's TF (`camera_T_target` = tracker frame -> target
frame, e.g. an AprilTag node's `camera_optical_frame -> tag_20`), giving pose-only frames.

Only still moments are used: a sample is kept when the flange's speed in the base frame stays
below `StillnessCriteria` (default 1 mm/s and 0.1 deg/s) over +- `window_s` (0.25 s) around
its time; the others are counted as moving. Consecutive still samples with no motion between
them form one still moment, and by default one sample (the middle one) is kept per moment.

With `estimate_time_offset`, frames taken while moving are kept too (the robot poses at the
camera's stamps are then only as good as the clocks' agreement, which `handeye solve` estimates):
every sample with TF around it, less those `BlurLimit` counts as blurred (with `exposure_s` and
a camera model), and the robot's `base -> flange` transform at every TF stamp is written as the
data set's robot stream (`robot_stream.csv`).

Joint positions (`--joint-states-topic`, `sensor_msgs/JointState`) are interpolated linearly
at each kept sample's time between the two messages around it (at most `JOINT_MAX_GAP_S`
apart) and stored as the frame's `joints_rad`, in `joint_names` order (the messages' order
when not given); with `robot_model` the data set names the arm, so that `handeye solve`
calibrates its kinematics.

Conventions:
    Sample times are the messages' `header.stamp` (the bag's receive time when a stamp is
    zero), seconds. `base_T_flange` is tf's `base -> flange` transform (pose of the flange in
    the base); `camera_T_target` is tf's `tracker -> target` transform. The `rosbags` package
    (the `ros` extra) reads both bag versions; it is imported only when a bag is read.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.data import Dataset, Frame, RobotStreamRef
from handeye.data.streams import PoseStream, write_pose_stream
from handeye.errors import InvalidInputError
from handeye.files import atomic_write_bytes
from handeye.io.importers.common import IMAGES_DIR, import_meta, resolve_setup, write_dataset
from handeye.io.importers.streams import ROBOT_STREAM_FILE
from handeye.kinematics import RobotDescription
from handeye.ros.images import camera_from_info, png_from_message
from handeye.ros.stillness import (
    DEFAULT_MAX_BLUR_PX,
    DEFAULT_TARGET_DISTANCE_M,
    BlurLimit,
    Sample,
    Selection,
    SelectionCounts,
    StillnessCriteria,
    select_moving,
    select_still,
)
from handeye.ros.tf import DEFAULT_MAX_GAP_S, TfBuffer, TransformUnavailableError, frame_name
from handeye.targets import Target

logger = logging.getLogger(__name__)

KIND = "rosbag"

TF_TYPE = "tf2_msgs/msg/TFMessage"
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"

JOINT_MAX_GAP_S = 0.5
"""Longest gap between joint-state messages interpolated at a sample's time, seconds."""

_UR_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
DEFAULT_JOINT_NAMES = {
    "ur3e": _UR_JOINTS,
    "ur5e": _UR_JOINTS,
    "ur10e": _UR_JOINTS,
    "ur16e": _UR_JOINTS,
    "panda": tuple(f"panda_joint{i}" for i in range(1, 8)),
}
"""Joint names in kinematic order of each built-in model's ROS driver (`--joint-names`
default with `--robot-model`; UR's driver publishes them in alphabetical order)."""

JOINT_TOOL_MAX_SPREAD_M = 1e-3
"""At import, the joints are checked against the poses: the tool `FK(q)^-1 base_T_flange`
of most frames must lie within this of the frames' median (else a wrong order or model)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RosbagOptions:
    """What to read from a bag.

    Attributes:
        base_frame: Robot base TF frame (e.g. base_link).
        flange_frame: Flange / tool TF frame (e.g. tool0).
        image_topic: sensor_msgs/Image or CompressedImage topic (image frames).
        camera_info_topic: sensor_msgs/CameraInfo topic (intrinsics), with image_topic.
        tracker_frame: Tracker's camera frame (pose-only frames), with target_frame.
        target_frame: Frame the tracker publishes for the target (e.g. tag_20).
        stillness: When the robot counts as still.
        one_per_still_moment: Keep one sample per still moment (else every still sample).
        tf_topics: Topics with dynamic transforms.
        tf_static_topics: Topics with static transforms.
        max_gap_s: Longest gap between TF samples that is interpolated, seconds.
        joint_states_topic: `sensor_msgs/JointState` topic (None: no joints recorded).
        joint_names: Joint names in kinematic order (None: the messages' order).
        robot_model: Built-in arm model stored as the data set's `robot` (e.g. "ur5e").
        estimate_time_offset: Keep moving frames and the robot stream for the offset estimate.
        exposure_s: The camera's exposure time, seconds, for the blur limit (None: no limit).
        max_blur_px: Largest corner motion during the exposure, pixels.
        target_distance_m: Camera-to-target distance of the blur estimate, metres.
    """

    base_frame: str
    flange_frame: str
    image_topic: str | None = None
    camera_info_topic: str | None = None
    tracker_frame: str | None = None
    target_frame: str | None = None
    stillness: StillnessCriteria = field(default_factory=StillnessCriteria)
    one_per_still_moment: bool = True
    tf_topics: tuple[str, ...] = ("/tf",)
    tf_static_topics: tuple[str, ...] = ("/tf_static",)
    max_gap_s: float = DEFAULT_MAX_GAP_S
    joint_states_topic: str | None = None
    joint_names: tuple[str, ...] | None = None
    robot_model: str | None = None
    estimate_time_offset: bool = False
    exposure_s: float | None = None
    max_blur_px: float = DEFAULT_MAX_BLUR_PX
    target_distance_m: float = DEFAULT_TARGET_DISTANCE_M

    def __post_init__(self) -> None:
        if self.exposure_s is not None and not self.estimate_time_offset:
            msg = f"{KIND}: exposure_s: only applies with estimate_time_offset (moving frames)"
            raise InvalidInputError(msg)
        if self.robot_model is not None:
            RobotDescription(model=self.robot_model)  # validates the name
        if self.joint_names is not None and self.joint_states_topic is None:
            msg = f"{KIND}: joint_names needs joint_states_topic"
            raise InvalidInputError(msg)
        if self.joint_names is not None and self.robot_model is not None:
            n = RobotDescription(model=self.robot_model).n_joints
            if len(self.joint_names) != n:
                msg = (
                    f"{KIND}: joint_names: expected {n} names (the {self.robot_model}'s joints), "
                    f"got {len(self.joint_names)}"
                )
                raise InvalidInputError(msg)
        for name in ("base_frame", "flange_frame"):
            if not isinstance(getattr(self, name), str) or not frame_name(getattr(self, name)):
                msg = f"{KIND}: {name}: expected a TF frame name, got {getattr(self, name)!r}"
                raise InvalidInputError(msg)
        tracker = (self.tracker_frame, self.target_frame)
        if (tracker[0] is None) != (tracker[1] is None):
            msg = (
                f"{KIND}: tracker_frame and target_frame go together, got tracker_frame "
                f"{tracker[0]!r} and target_frame {tracker[1]!r}"
            )
            raise InvalidInputError(msg)
        if (self.image_topic is None) == (tracker[0] is None):
            msg = f"{KIND}: expected either an image topic or tracker and target frames, got " + (
                "both" if self.image_topic is not None else "neither"
            )
            raise InvalidInputError(msg)
        if self.camera_info_topic is not None and self.image_topic is None:
            msg = f"{KIND}: camera_info_topic needs image_topic (intrinsics are for images)"
            raise InvalidInputError(msg)

    def blur_limit(self, camera: CameraModel | None) -> BlurLimit | None:
        """The blur limit for this camera (None: no exposure given, or no camera model)."""
        if self.exposure_s is None or camera is None:
            return None
        return BlurLimit(
            exposure_s=self.exposure_s,
            focal_px=max(camera.fx, camera.fy),
            max_blur_px=self.max_blur_px,
            target_distance_m=self.target_distance_m,
        )

    @property
    def arm_joint_names(self) -> tuple[str, ...] | None:
        """The joints to record, in kinematic order (the model's defaults with robot_model)."""
        if self.joint_names is not None:
            return self.joint_names
        if self.robot_model is not None:
            return DEFAULT_JOINT_NAMES.get(self.robot_model)
        return None


def _bag_path(source: Path | str) -> Path:
    path = Path(source)
    if not path.exists():
        msg = f"{KIND}: {path} not found (expected a ROS 1 .bag file or a ROS 2 bag folder)"
        raise InvalidInputError(msg)
    if path.is_file() and path.suffix in (".db3", ".mcap"):
        return path.parent  # a ROS 2 bag's storage file: read the bag folder
    return path


def _stamp_s(header: Any) -> float:
    """A header's stamp in seconds (0.0 when unset)."""
    stamp = header.stamp
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def _open_reader(path: Path) -> tuple[Any, tuple[type[BaseException], ...]]:
    """A rosbags AnyReader for the bag, and the exception types rosbags raises."""
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.rosbag1 import ReaderError as Reader1Error
        from rosbags.rosbag2 import ReaderError as Reader2Error
        from rosbags.serde import SerdeError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - rosbags is installed with the `ros` extra
        msg = (
            f"{KIND}: reading bags needs the rosbags package (install handeye with the 'ros' extra)"
        )
        raise InvalidInputError(msg) from None
    errors = (AnyReaderError, Reader1Error, Reader2Error, SerdeError, OSError)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    except errors as err:
        msg = f"{KIND}: cannot read {path}: {err}"
        raise InvalidInputError(msg) from None
    return reader, errors


def _pick(connections: list[Any], topic: str, types: tuple[str, ...], role: str) -> list[Any]:
    chosen = [c for c in connections if c.topic == topic]
    if not chosen:
        offered = sorted({c.topic for c in connections if c.msgtype in types})
        shown = ", ".join(offered) or "none"
        msg = f"{KIND}: {role} topic {topic!r} not in the bag (topics of that type: {shown})"
        raise InvalidInputError(msg)
    wrong = [c.msgtype for c in chosen if c.msgtype not in types]
    if wrong:
        msg = f"{KIND}: {role} topic {topic!r}: expected {' or '.join(types)}, got {wrong[0]}"
        raise InvalidInputError(msg)
    return chosen


class _BagContents:
    """What the first pass collects: the TF buffer, image stamps, the camera model."""

    def __init__(self, max_gap_s: float) -> None:
        self.tf = TfBuffer(max_gap_s=max_gap_s)
        self.image_times: list[float] = []
        self.camera: CameraModel | None = None
        self.camera_info_seen = 0
        self.warnings: list[str] = []
        self.zero_stamps = 0
        self.bad_transforms = 0
        self.info_changed = False
        self.joint_times: list[float] = []
        self.joint_values: list[np.ndarray] = []
        self.joint_names: tuple[str, ...] | None = None

    def add_joints(self, msg: Any, received_s: float, names: tuple[str, ...] | None) -> None:
        """Record one `JointState` in `names` order (None: the first arm message's order).

        Messages without every one of those joints (a gripper's own) are left out; without
        names, the order locks on the first message with at least three joints.
        """
        given = tuple(str(n) for n in msg.name)
        if names is None and self.joint_names is None and len(given) < 3:
            return
        order = names or self.joint_names or given
        if self.joint_names is None:
            self.joint_names = order
        position = np.asarray(msg.position, dtype=np.float64)
        index = {n: k for k, n in enumerate(given)}
        if any(n not in index for n in order) or len(position) != len(given):
            return  # a message for other joints (e.g. a gripper's): not this arm's
        self.joint_times.append(_stamp_s(msg.header) or received_s)
        self.joint_values.append(position[[index[n] for n in order]])

    def joints_at(self, time_s: float) -> tuple[float, ...] | None:
        """Joint positions interpolated at `time_s` (None: no messages close enough)."""
        if not self.joint_times:
            return None
        times = np.asarray(self.joint_times)
        order = np.argsort(times, kind="stable")
        times = times[order]
        k = int(np.searchsorted(times, time_s))
        if k == 0 or k == len(times):
            edge = 0 if k == 0 else len(times) - 1
            if abs(times[edge] - time_s) > JOINT_MAX_GAP_S / 2:
                return None
            return tuple(float(v) for v in self.joint_values[int(order[edge])])
        t0, t1 = times[k - 1], times[k]
        if t1 - t0 > JOINT_MAX_GAP_S:
            return None
        a = self.joint_values[int(order[k - 1])]
        b = self.joint_values[int(order[k])]
        w = 0.0 if t1 == t0 else (time_s - t0) / (t1 - t0)
        return tuple(float(v) for v in (1.0 - w) * a + w * b)


def _add_transform(
    contents: _BagContents, transform: Any, received_s: float, *, static: bool
) -> None:
    t, q = transform.transform.translation, transform.transform.rotation
    try:
        contents.tf.add(
            parent=transform.header.frame_id,
            child=transform.child_frame_id,
            time_s=_stamp_s(transform.header) or received_s,
            translation=(t.x, t.y, t.z),
            quat_xyzw=(q.x, q.y, q.z, q.w),
            static=static,
        )
    except InvalidInputError as err:
        contents.bad_transforms += 1
        logger.debug("%s: ignored a transform: %s", KIND, err)


def _read_first_pass(reader: Any, options: RosbagOptions) -> _BagContents:
    contents = _BagContents(options.max_gap_s)
    connections = list(reader.connections)
    tf_conns = [c for c in connections if c.topic in options.tf_topics and c.msgtype == TF_TYPE]
    static_conns = [
        c for c in connections if c.topic in options.tf_static_topics and c.msgtype == TF_TYPE
    ]
    if not tf_conns and not static_conns:
        shown = ", ".join(sorted({c.topic for c in connections})) or "none"
        msg = (
            f"{KIND}: no {TF_TYPE} messages on {', '.join(options.tf_topics)} or "
            f"{', '.join(options.tf_static_topics)} (topics in the bag: {shown})"
        )
        raise InvalidInputError(msg)
    image_conns = (
        _pick(connections, options.image_topic, IMAGE_TYPES, "image")
        if options.image_topic is not None
        else []
    )
    info_conns = (
        _pick(connections, options.camera_info_topic, (CAMERA_INFO_TYPE,), "camera_info")
        if options.camera_info_topic is not None
        else []
    )
    joint_conns = (
        _pick(connections, options.joint_states_topic, (JOINT_STATE_TYPE,), "joint_states")
        if options.joint_states_topic is not None
        else []
    )
    static_ids = {id(c) for c in static_conns}
    image_ids = {id(c) for c in image_conns}
    info_ids = {id(c) for c in info_conns}
    joint_ids = {id(c) for c in joint_conns}
    wanted = [*tf_conns, *static_conns, *image_conns, *info_conns, *joint_conns]
    first_info: tuple[Any, Any] | None = None
    for connection, bag_time, raw in reader.messages(connections=wanted):
        msg = reader.deserialize(raw, connection.msgtype)
        received_s = bag_time * 1e-9
        if id(connection) in joint_ids:
            contents.add_joints(msg, received_s, options.arm_joint_names)
        elif id(connection) in image_ids:
            stamp = _stamp_s(msg.header)
            contents.zero_stamps += stamp <= 0.0
            contents.image_times.append(stamp if stamp > 0.0 else received_s)
        elif id(connection) in info_ids:
            contents.camera_info_seen += 1
            key = (np.asarray(getattr(msg, "k", getattr(msg, "K", ()))).tobytes(), msg.width)
            if first_info is None:
                first_info = (key, msg)
            elif key != first_info[0] and not contents.info_changed:
                contents.info_changed = True
                contents.warnings.append(
                    "camera_info changes during the bag; using its first message"
                )
        else:
            static = id(connection) in static_ids
            for transform in msg.transforms:
                _add_transform(contents, transform, received_s, static=static)
    if contents.bad_transforms:
        contents.warnings.append(
            f"{contents.bad_transforms} TF transform(s) with a non-unit quaternion or "
            "non-finite values were ignored"
        )

    if options.camera_info_topic is not None:
        if first_info is None:
            contents.warnings.append(
                f"no camera_info message on {options.camera_info_topic}; intrinsics will be "
                "calibrated from the images"
            )
        else:
            contents.camera = camera_from_info(first_info[1], where=options.camera_info_topic)
            if contents.camera is None:
                contents.warnings.append(
                    "camera_info K is all zero (uncalibrated camera); intrinsics will be "
                    "calibrated from the images"
                )
    if contents.zero_stamps:
        contents.warnings.append(
            f"{contents.zero_stamps} image(s) have a zero header stamp; used the bag's "
            "receive time for them"
        )
    return contents


def _check_frames(tf: TfBuffer, options: RosbagOptions) -> None:
    names = [options.base_frame, options.flange_frame]
    if options.tracker_frame is not None and options.target_frame is not None:
        names += [options.tracker_frame, options.target_frame]
    known = set(tf.frames)
    for name in names:
        if frame_name(name) not in known:
            shown = ", ".join(sorted(known)[:30]) or "none"
            msg = f"{KIND}: frame {name!r} not in the bag's TF (frames: {shown})"
            raise InvalidInputError(msg)
    try:
        tf.stamps(options.base_frame, options.flange_frame)
    except TransformUnavailableError as err:
        msg = f"{KIND}: {err}"
        raise InvalidInputError(msg) from None


def _image_messages(reader: Any, topic: str) -> Iterator[tuple[int, Any, bytes]]:
    """(position, connection, raw bytes) of every image message, in bag order."""
    conns = _pick(list(reader.connections), topic, IMAGE_TYPES, "image")
    for index, (connection, _, raw) in enumerate(reader.messages(connections=conns)):
        yield index, connection, raw


def _frame_meta(speeds: tuple[float, float], blur: BlurLimit | None = None) -> dict[str, Any]:
    meta = {
        "flange_speed_m_per_s": speeds[0],
        "flange_angular_speed_rad_per_s": speeds[1],
    }
    if blur is not None:
        meta["corner_speed_px_per_s"] = blur.corner_speed_px_per_s(speeds)
    return meta


def import_rosbag(
    source: Path | str,
    out_dir: Path | str,
    *,
    options: RosbagOptions,
    target: Target | None = None,
    setup: Setup | str | None = None,
) -> Dataset:
    """Import the still moments (or, to estimate the time offset, every sharp frame) of a bag.

    Args:
        source: A ROS 1 `.bag` file or a ROS 2 bag folder (or its .db3 / .mcap file).
        out_dir: Folder to write `dataset.json` (and `images/`) into; created if missing.
        options: Frames, topics and the stillness criteria.
        target: The calibration target (required with an image topic).
        setup: Eye-in-hand (default) or eye-to-hand.

    Returns:
        The written data set; its `meta["rosbag"]` holds the criteria and the counts of
        samples kept and skipped (moving, without TF, same still moment, undecodable).

    Raises:
        InvalidInputError: If the bag, a topic or a frame is missing, the options conflict,
            or no still (or, estimating the time offset, no usable) sample remains.
    """
    path = _bag_path(source)
    if options.image_topic is not None and target is None:
        msg = f"{KIND}: target: required with an image topic (the bag does not say which board)"
        raise InvalidInputError(msg)
    chosen_setup = resolve_setup(setup, Setup.EYE_IN_HAND, kind=KIND, source_says=False)
    out = Path(out_dir)
    reader, errors = _open_reader(path)
    try:
        with reader:
            contents = _read_first_pass(reader, options)
            _check_frames(contents.tf, options)
            tf = contents.tf
            blur = options.blur_limit(contents.camera)
            if options.exposure_s is not None and blur is None:
                contents.warnings.append(
                    "no camera model (camera_info), so the blur limit was not applied"
                )
            selection = _select_samples(tf, _candidates(contents, options), options, blur)
            counts = selection.counts
            frames = _build_frames(reader, tf, options, selection, out, blur)
            frames = _with_joints(frames, contents, options)
            stream = _write_robot_stream(tf, options, out) if options.estimate_time_offset else None
    except errors as err:
        msg = f"{KIND}: cannot read {path}: {err}"
        raise InvalidInputError(msg) from None
    counts.kept = len(frames)
    logger.info(
        "%s: kept %d of %d samples (%d moving, %d without TF, %d in the same still moment)",
        KIND,
        counts.kept,
        counts.samples,
        counts.moving,
        counts.no_tf,
        counts.same_moment,
    )
    warnings = list(contents.warnings)
    if counts.undecodable:
        warnings.append(f"{counts.undecodable} image(s) could not be decoded and were skipped")
    meta = import_meta(KIND, path, warnings, rosbag=_rosbag_meta(options, blur, counts))
    return write_dataset(
        out,
        setup=chosen_setup,
        target=target,
        frames=frames,
        camera=contents.camera,
        meta=meta,
        robot=RobotDescription.of_model(options.robot_model),
        robot_stream=stream,
    )


def _candidates(contents: _BagContents, options: RosbagOptions) -> list[Sample]:
    """The candidate samples: every image, or every stamp of the tracker's transform."""
    if options.image_topic is not None:
        return [Sample(index=i, time_s=t) for i, t in enumerate(contents.image_times)]
    tracker = (options.tracker_frame or "", options.target_frame or "")
    stamps = contents.tf.stamps(*tracker)
    if stamps.size == 0:
        msg = (
            f"{KIND}: tracker {tracker[0]} -> {tracker[1]} is static in the bag; "
            "expected the tracker's detections on /tf"
        )
        raise InvalidInputError(msg)
    return [Sample(index=i, time_s=float(t)) for i, t in enumerate(stamps)]


def _select_samples(
    tf: TfBuffer, candidates: list[Sample], options: RosbagOptions, blur: BlurLimit | None
) -> Selection:
    """The still samples (or, estimating the time offset, every sharp one with TF).

    Raises:
        InvalidInputError: If no sample is kept.
    """
    if options.estimate_time_offset:
        selection = select_moving(
            tf,
            candidates,
            base_frame=options.base_frame,
            flange_frame=options.flange_frame,
            step_s=options.stillness.step_s,
            blur=blur,
            available=_tracker_check(tf, options),
        )
    else:
        selection = select_still(
            tf,
            candidates,
            base_frame=options.base_frame,
            flange_frame=options.flange_frame,
            criteria=options.stillness,
            one_per_moment=options.one_per_still_moment,
            available=_tracker_check(tf, options),
        )
    counts = selection.counts
    if not selection.chosen and options.estimate_time_offset:
        msg = (
            f"{KIND}: no usable sample among {counts.samples} ({counts.no_tf} without TF "
            f"around their time, {counts.blurred} blurred)"
        )
        raise InvalidInputError(msg)
    if not selection.chosen:
        msg = (
            f"{KIND}: no still sample among {counts.samples} ({counts.moving} moving, "
            f"{counts.no_tf} without TF around their time); expected the flange below "
            f"{options.stillness.max_speed_m_per_s:g} m/s and "
            f"{options.stillness.max_angular_speed_rad_per_s:g} rad/s within "
            f"+-{options.stillness.window_s:g} s of a sample"
        )
        raise InvalidInputError(msg)
    return selection


def _rosbag_meta(
    options: RosbagOptions, blur: BlurLimit | None, counts: SelectionCounts
) -> dict[str, Any]:
    """The data set's `meta["rosbag"]`: what was read, the criteria and the counts."""
    return {
        "base_frame": frame_name(options.base_frame),
        "flange_frame": frame_name(options.flange_frame),
        "image_topic": options.image_topic,
        "camera_info_topic": options.camera_info_topic,
        "tracker_frame": options.tracker_frame,
        "target_frame": options.target_frame,
        "stillness": options.stillness.as_dict(),
        "one_per_still_moment": options.one_per_still_moment,
        "estimate_time_offset": options.estimate_time_offset,
        "blur": None if blur is None else blur.as_dict(),
        "counts": counts.as_dict(),
    }


def _write_robot_stream(tf: TfBuffer, options: RosbagOptions, out: Path) -> RobotStreamRef:
    """Write `base -> flange` at every TF stamp of its chain as the data set's robot stream."""
    times, translations, quats = [], [], []
    for time_s in tf.stamps(options.base_frame, options.flange_frame):
        try:
            pose = tf.lookup(options.base_frame, options.flange_frame, float(time_s))
        except TransformUnavailableError:
            continue  # a stamp of one edge where another has a gap
        times.append(float(time_s))
        translations.append(pose.translation)
        quats.append(pose.quat_xyzw)
    stream = PoseStream(
        times_s=np.asarray(times),
        translations=np.asarray(translations),
        quat_xyzw=np.asarray(quats),
    )
    write_pose_stream(stream, out / ROBOT_STREAM_FILE)
    return RobotStreamRef(
        file=ROBOT_STREAM_FILE, estimate_time_offset=True, max_gap_s=options.max_gap_s
    )


def _joint_check(frames: list[Frame], robot_model: str) -> list[str]:
    """A warning when the joints do not give the poses through the arm (order or model)."""
    arm = RobotDescription(model=robot_model).arm()
    tools = [
        (arm.flange_pose(f.joints_rad).inverse() @ f.base_T_flange).translation
        for f in frames
        if f.joints_rad is not None and len(f.joints_rad) == arm.n_joints
    ]
    if len(tools) < 2:
        return []
    spread = np.linalg.norm(np.asarray(tools) - np.median(tools, axis=0), axis=1)
    if float(np.median(spread)) <= JOINT_TOOL_MAX_SPREAD_M:
        return []
    return [
        f"the joints do not give base_T_flange through the {robot_model} model (the tool "
        f"between them varies by {1e3 * float(np.median(spread)):.1f} mm, expected <= "
        f"{1e3 * JOINT_TOOL_MAX_SPREAD_M:g} mm): check --joint-names (the kinematic order) and "
        "--robot-model"
    ]


def _with_joints(
    frames: list[Frame], contents: _BagContents, options: RosbagOptions
) -> list[Frame]:
    """The frames with their joint positions at their times (`joints_rad`)."""
    if options.joint_states_topic is None:
        return frames
    out: list[Frame] = []
    missing = 0
    for frame in frames:
        joints = contents.joints_at(float(frame.time_s or 0.0))
        missing += joints is None
        out.append(frame if joints is None else dataclasses.replace(frame, joints_rad=joints))
    if not contents.joint_times:
        contents.warnings.append(
            f"no joint states on {options.joint_states_topic} for the joints "
            f"{list(options.arm_joint_names or ())}; frames have no joints_rad"
        )
        return out
    if missing:
        contents.warnings.append(
            f"{missing} frame(s) have no joint state within {JOINT_MAX_GAP_S / 2:g} s; "
            "they have no joints_rad"
        )
    if options.robot_model is not None:
        contents.warnings.extend(_joint_check(out, options.robot_model))
    return out


def _tracker_check(tf: TfBuffer, options: RosbagOptions) -> Callable[[float], bool] | None:
    """Whether the tracker's transform exists at a time (None without a tracker)."""
    if options.tracker_frame is None or options.target_frame is None:
        return None
    tracker, marker = options.tracker_frame, options.target_frame

    def available(time_s: float) -> bool:
        try:
            tf.lookup(tracker, marker, time_s)
        except TransformUnavailableError:
            return False
        return True

    return available


def _build_frames(
    reader: Any,
    tf: TfBuffer,
    options: RosbagOptions,
    selection: Selection,
    out: Path,
    blur: BlurLimit | None = None,
) -> list[Frame]:
    chosen, speeds, counts = selection.chosen, selection.speeds, selection.counts
    poses = {c.index: tf.lookup(options.base_frame, options.flange_frame, c.time_s) for c in chosen}
    times = {c.index: c.time_s for c in chosen}
    frames: list[Frame] = []
    if options.image_topic is None:
        tracker, marker = options.tracker_frame or "", options.target_frame or ""
        for c in chosen:
            frames.append(
                Frame(
                    base_T_flange=poses[c.index],
                    camera_T_target=tf.lookup(tracker, marker, c.time_s),
                    name=f"sample{len(frames):03d}",
                    time_s=c.time_s,
                    meta=_frame_meta(speeds[c.index]),
                )
            )
        return frames
    wanted = {c.index for c in chosen}
    for index, connection, raw in _image_messages(reader, options.image_topic):
        if index not in wanted:
            continue
        name = f"{len(frames):03d}"
        try:
            png = png_from_message(reader.deserialize(raw, connection.msgtype))
        except InvalidInputError as err:
            counts.undecodable += 1
            logger.warning("%s: image %d at t = %.3f s skipped: %s", KIND, index, times[index], err)
            continue
        relative = f"{IMAGES_DIR}/{name}.png"
        atomic_write_bytes(out / relative, png)
        frames.append(
            Frame(
                base_T_flange=poses[index],
                image=relative,
                name=name,
                time_s=times[index],
                meta=_frame_meta(speeds[index], blur),
            )
        )
    if not frames:
        msg = f"{KIND}: none of the {len(chosen)} chosen images could be decoded"
        raise InvalidInputError(msg)
    return frames


__all__ = [
    "BlurLimit",
    "RosbagOptions",
    "StillnessCriteria",
    "import_rosbag",
]
