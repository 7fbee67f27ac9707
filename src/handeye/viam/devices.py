"""The capture engine's protocols over Viam resources (async clients, sync protocols).

Shared by the module's `run_calibration` (`handeye.viam.module.run`) and the workstation's
`handeye calibrate --viam` (`handeye.viam.client.backend`). The engine (`handeye.session`) is
synchronous; Viam resources are asyncio clients. The engine runs in a worker thread and every
call is sent to the event loop that owns the clients (`Bridge`), so the event loop keeps
serving other requests (status queries, logs) while the arm moves. Failures become the
engine's errors: a refused move skips the pose (`PoseUnreachableError` /
`MotionPlanningError`), a failed capture is retried (`CaptureError`), a tracker that sees no
single body skips it (`TargetNotFoundError`), a lost connection ends the session (its folder
keeps everything taken so far).

Observers: a handeye pose tracker (it answers `get_target`) gives images (`capture_image`),
detected here against its target; any other pose tracker gives `camera_T_target` poses of
one body (`get_poses`, `body_name`), as the reference module records.

Conventions:
    `base_T_flange` is the arm's end-effector pose in the arm's base frame (Viam's
    `get_end_position`, or `motion.get_pose(arm, arm + "_origin")`), metres inside. Goals
    for the motion service are expressed in `<arm>_origin` (the arm's base frame). Joint
    positions are radians inside, degrees on the wire (`handeye.viam.convert`).
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import Awaitable, Callable, Coroutine, Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, TypeVar

from grpclib import GRPCError, Status
from grpclib.exceptions import StreamTerminatedError
from viam.errors import MethodNotImplementedError
from viam.proto.common import PoseInFrame

from handeye._types import Image, Vector
from handeye.camera import CameraModel
from handeye.errors import HandEyeError, InvalidInputError, TargetNotFoundError
from handeye.geometry import Pose
from handeye.session import (
    CaptureError,
    ImageObserver,
    MotionPlanningError,
    Observer,
    PoseObserver,
    PoseUnreachableError,
)
from handeye.targets import Target, target_from_dict
from handeye.viam.camera import capture_image
from handeye.viam.convert import (
    decode_base64_image,
    joints_rad_from_viam,
    joints_to_viam,
    pose_from_viam,
    pose_to_viam,
)

logger = logging.getLogger(__name__)

T = TypeVar("T")

MOVE_POLL_SECONDS = 0.05
"""Interval of `arm.is_moving()` polls after a move, seconds (as the reference module)."""

LOST_CONNECTION = (Status.UNAVAILABLE, Status.CANCELLED)
"""gRPC statuses that mean the machine is gone (the session stops instead of skipping)."""

CAPTURE_IMAGE_KEY = "capture_image"
"""Tracker do_command key: the current image (base64) as the camera delivered it."""

GET_TARGET_KEY = "get_target"
"""Tracker do_command key: the target (data set format) and the intrinsics in use."""


def is_connection_error(err: BaseException) -> bool:
    """True when `err` means the connection to the machine is lost."""
    if isinstance(err, GRPCError):
        return err.status in LOST_CONNECTION
    return isinstance(err, ConnectionError | StreamTerminatedError | TimeoutError)


SDK_NOT_IMPLEMENTED_PREFIX = "NotImplementedError"
"""How the SDK's servers send a resource's `NotImplementedError` (status UNKNOWN, this prefix)."""


def is_unimplemented(err: BaseException) -> bool:
    """True when a resource does not implement the method called (in process or over gRPC).

    Over gRPC the SDK sends `MethodNotImplementedError` as status UNIMPLEMENTED, but a plain
    `NotImplementedError` (the SDK's default `do_command`) as UNKNOWN with the exception's
    name first in the message: that wire form is the only way to tell it.
    """
    if isinstance(err, NotImplementedError | MethodNotImplementedError):
        return True
    if not isinstance(err, GRPCError):
        return False
    message = str(err.message or "")
    return err.status is Status.UNIMPLEMENTED or (
        err.status is Status.UNKNOWN and message.startswith(SDK_NOT_IMPLEMENTED_PREFIX)
    )


def one_line(err: BaseException) -> str:
    """An exception as one line (gRPC errors: their message)."""
    text = err.message if isinstance(err, GRPCError) and err.message else str(err)
    return " ".join(str(text).split()) or type(err).__name__


class Bridge:
    """Run coroutines on `loop` from a worker thread and wait for their results.

    Args:
        loop: The event loop that owns the Viam clients.
        timeout_s: Longest wait for one call, seconds (None: no limit).
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, *, timeout_s: float | None = None):
        self.loop = loop
        self.timeout_s = timeout_s

    def run(self, coro: Coroutine[Any, Any, T]) -> T:
        """Run `coro` on the loop and return its result (exceptions propagate).

        Raises:
            RuntimeError: If called from the loop's own thread (that would deadlock).
        """
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self.loop:
            coro.close()
            msg = "Bridge.run called on the event loop thread; use await instead"
            raise RuntimeError(msg)
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(self.timeout_s)

    def call(self, make: Callable[[], Awaitable[T]]) -> T:
        """Await `make()` on the loop (for SDK methods that are not plain coroutines)."""

        async def call() -> T:
            return await make()

        return self.run(call())


class LoopThread:
    """An event loop running in a daemon thread (for synchronous callers such as the CLI)."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(
            target=self.loop.run_forever, name="handeye-viam-loop", daemon=True
        )
        self._thread.start()
        self.bridge = Bridge(self.loop)

    def close(self) -> None:
        """Stop the loop and join its thread."""
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(timeout=5.0)
        if not self._thread.is_alive():
            self.loop.close()


def call_or_raise(
    bridge: Bridge,
    make: Callable[[], Awaitable[T]],
    *,
    wrap: type[HandEyeError],
    what: str,
    passthrough: tuple[type[BaseException], ...] = (),
) -> T:
    """Await `make()` through the bridge; a failure becomes `wrap("what: message")`.

    A lost connection and the `passthrough` errors propagate unchanged.
    """
    try:
        return bridge.call(make)
    except passthrough:
        raise
    except Exception as err:
        if is_connection_error(err):
            raise
        msg = f"{what}: {one_line(err)}"
        raise wrap(msg) from err


@dataclass(slots=True, eq=False)
class ViamRobot:
    """A Viam arm (optionally with the motion service) as a session `Robot`.

    Attributes:
        bridge: Runs the async client calls.
        arm: The arm client or resource.
        arm_name: Its component name.
        motion: The motion service, or None (moves go to the arm directly).
        read_with_motion: Read the achieved pose with `motion.get_pose` instead of
            `arm.get_end_position`.
        sleep: Sleep function for the `is_moving` polls.
    """

    bridge: Bridge
    _: KW_ONLY
    arm: Any
    arm_name: str
    motion: Any = None
    read_with_motion: bool = False
    sleep: Callable[[float], None] = time.sleep
    reports_joints: bool = field(default=True, init=False)
    """False once the arm said it does not report joint positions (not asked again)."""

    @property
    def origin_frame(self) -> str:
        """The arm's base frame in the frame system."""
        return f"{self.arm_name}_origin"

    def _call(self, make: Callable[[], Awaitable[T]], wrap: type[HandEyeError], what: str) -> T:
        return call_or_raise(self.bridge, make, wrap=wrap, what=what)

    def _wait_stopped(self) -> None:
        while self._call(self.arm.is_moving, PoseUnreachableError, "arm.is_moving"):
            self.sleep(MOVE_POLL_SECONDS)

    def move_to_pose(self, base_T_flange: Pose) -> None:
        """Move the end effector to `base_T_flange` (motion planning if configured).

        Raises:
            MotionPlanningError: If the motion service refuses or fails the move.
            PoseUnreachableError: If the arm refuses a direct move.
        """
        goal = pose_to_viam(base_T_flange)
        if self.motion is not None:
            destination = PoseInFrame(reference_frame=self.origin_frame, pose=goal)
            ok = self._call(
                lambda: self.motion.move(component_name=self.arm_name, destination=destination),
                MotionPlanningError,
                "motion.move",
            )
            if not ok:
                msg = f"motion.move: could not move {self.arm_name} to the pose (returned false)"
                raise MotionPlanningError(msg)
            return
        self._call(
            lambda: self.arm.move_to_position(pose=goal),
            PoseUnreachableError,
            "arm.move_to_position (if the arm does not implement it, configure 'motion')",
        )
        self._wait_stopped()

    def move_to_joints(self, joints_rad: Sequence[float] | Vector) -> None:
        """Move in joint space (radians; sent to Viam in degrees).

        Raises:
            PoseUnreachableError: If the arm refuses the move.
        """
        positions = joints_to_viam(joints_rad)
        self._call(
            lambda: self.arm.move_to_joint_positions(positions=positions),
            PoseUnreachableError,
            "arm.move_to_joint_positions",
        )
        self._wait_stopped()

    async def read_pose(self) -> Pose:
        """The achieved end-effector pose (await on the event loop)."""
        if self.read_with_motion and self.motion is not None:
            framed = await self.motion.get_pose(
                component_name=self.arm_name, destination_frame=self.origin_frame
            )
            return pose_from_viam(framed.pose, where="motion.get_pose")
        return pose_from_viam(await self.arm.get_end_position(), where="arm.get_end_position")

    def flange_pose(self) -> Pose:
        """The achieved end-effector pose, metres (from the worker thread)."""
        return self.bridge.run(self.read_pose())

    def joint_positions(self) -> tuple[float, ...] | None:
        """The joints the arm reports (`get_joint_positions`), radians; None if it cannot."""
        if not self.reports_joints:
            return None
        try:
            positions = self.bridge.call(self.arm.get_joint_positions)
            return joints_rad_from_viam(positions, where="arm.get_joint_positions")
        except Exception as err:
            if is_connection_error(err):
                raise
            if is_unimplemented(err):
                logger.info("%s reports no joint positions; frames keep none", self.arm_name)
                self.reports_joints = False
            else:
                logger.warning("arm.get_joint_positions failed: %s", one_line(err))
            return None


def _decoded_capture(reply: Any) -> Image:
    block = reply.get(CAPTURE_IMAGE_KEY) if isinstance(reply, Mapping) else None
    if not isinstance(block, Mapping) or not isinstance(block.get("image"), str):
        msg = f"pose tracker capture_image: expected {{'image': base64, ...}}, got {block!r:.80}"
        raise CaptureError(msg)
    try:
        return decode_base64_image(block["image"])
    except InvalidInputError as err:
        raise CaptureError(str(err)) from err


@dataclass(frozen=True, slots=True, eq=False)
class TrackerCamera:
    """A handeye pose tracker's camera as a session `Camera` (images via `capture_image`).

    Attributes:
        bridge: Runs the async client calls.
        tracker: The pose tracker client or resource.
        camera: The intrinsics the tracker uses.
    """

    bridge: Bridge
    tracker: Any
    camera: CameraModel | None

    def capture(self) -> Image:
        """One image.

        Raises:
            CaptureError: If the tracker or its camera fails.
        """
        reply = call_or_raise(
            self.bridge,
            lambda: self.tracker.do_command({CAPTURE_IMAGE_KEY: True}),
            wrap=CaptureError,
            what="pose tracker capture_image",
        )
        return _decoded_capture(reply)

    def intrinsics(self) -> CameraModel | None:
        """The tracker's intrinsics."""
        return self.camera


@dataclass(frozen=True, slots=True, eq=False)
class DirectCamera:
    """A Viam camera as a session `Camera` (for `handeye calibrate --viam`).

    Attributes:
        bridge: Runs the async client calls.
        camera: The camera client or resource.
        model: Its intrinsics.
    """

    bridge: Bridge
    camera: Any
    model: CameraModel | None

    def capture(self) -> Image:
        """One image.

        Raises:
            CaptureError: If the camera fails or sends no usable image.
        """
        captured = call_or_raise(
            self.bridge,
            lambda: capture_image(self.camera),
            wrap=CaptureError,
            what="camera get_images",
        )
        return captured.image

    def intrinsics(self) -> CameraModel | None:
        """The camera's intrinsics."""
        return self.model


def tracked_body_pose(poses: Any, body_names: Sequence[str]) -> Pose:
    """The one body of a `get_poses` reply (the reference module's rule and messages).

    Raises:
        TargetNotFoundError: If no body, or more than one, was reported.
    """
    if not poses:
        msg = "could not find any tracked bodies in camera frame"
        if body_names:
            msg += f" (looking for: {list(body_names)})"
        raise TargetNotFoundError(msg + ". Check to make sure a calibration target is in view.")
    if len(poses) > 1:
        msg = (
            f"more than 1 body detected was returned from the pose tracker: {sorted(poses)}. "
            "Ensure only one calibration target is visible or set the 'body_name' config "
            "attribute to one of the aforementioned body names to filter for a specific "
            "tracked body."
        )
        raise TargetNotFoundError(msg)
    framed = next(iter(poses.values()))
    return pose_from_viam(framed.pose, where="pose tracker body")


class TrackerPoses:
    """Any Viam pose tracker as a session `Tracker`: the pose of one tracked body.

    Args:
        bridge: Runs the async client calls.
        tracker: The pose tracker client or resource.
        body_names: `[body_name]` or `[]` (all bodies; then exactly one must be reported).
    """

    def __init__(self, bridge: Bridge, tracker: Any, body_names: Sequence[str]) -> None:
        self.bridge = bridge
        self.tracker = tracker
        self.body_names = list(body_names)

    def camera_T_target(self) -> Pose:
        """The tracked body's pose in the camera frame, metres.

        Raises:
            CaptureError: If `get_poses` fails.
            TargetNotFoundError: If it reports no body or several.
        """
        poses = call_or_raise(
            self.bridge,
            lambda: self.tracker.get_poses(body_names=self.body_names),
            wrap=CaptureError,
            what="pose tracker get_poses",
            passthrough=(TargetNotFoundError,),
        )
        return tracked_body_pose(poses, self.body_names)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class TrackerTarget:
    """What a handeye pose tracker reports about itself (`get_target`)."""

    target: Target
    camera: CameraModel
    camera_name: str


async def describe_tracker(tracker: Any) -> TrackerTarget | None:
    """Ask a pose tracker for its target and intrinsics; None for a foreign tracker.

    Raises:
        Exception: Whatever the tracker raises besides "not supported" (a camera failure).
    """
    try:
        reply = await tracker.do_command({GET_TARGET_KEY: True})
    except Exception as err:
        if is_unimplemented(err):
            return None
        raise
    block = reply.get(GET_TARGET_KEY) if isinstance(reply, Mapping) else None
    if not isinstance(block, Mapping):
        return None
    return TrackerTarget(
        target=target_from_dict(block.get("target"), where="pose tracker get_target.target"),
        camera=CameraModel.from_dict(
            block.get("camera", {}), where="pose tracker get_target.camera"
        ),
        camera_name=str(block.get("camera_name", "")),
    )


def tracker_observer(
    bridge: Bridge, tracker: Any, described: TrackerTarget | None, body_names: Sequence[str]
) -> Observer:
    """Images from a handeye tracker (`described`), else the poses of one tracked body."""
    if described is not None:
        camera = TrackerCamera(bridge, tracker, described.camera)
        return ImageObserver(camera, described.target)
    return PoseObserver(TrackerPoses(bridge, tracker, body_names))


async def with_retries(
    make: Callable[[], Awaitable[T]],
    *,
    attempts: int,
    sleep_s: float,
    what: str,
    logger: Any,
) -> T:
    """Await `make()` up to `attempts` times, `sleep_s` apart (the reference module's retry)."""
    for attempt in range(1, attempts + 1):
        try:
            return await make()
        except Exception as err:
            if attempt >= attempts or is_connection_error(err):
                raise
            logger.warning(
                "%s failed on attempt %d/%d: %s; retrying in %gs",
                what,
                attempt,
                attempts,
                one_line(err),
                sleep_s,
            )
            if sleep_s > 0:
                await asyncio.sleep(sleep_s)
    msg = f"{what}: expected at least 1 attempt, got {attempts}"  # pragma: no cover
    raise InvalidInputError(msg)


__all__ = [
    "CAPTURE_IMAGE_KEY",
    "GET_TARGET_KEY",
    "MOVE_POLL_SECONDS",
    "SDK_NOT_IMPLEMENTED_PREFIX",
    "Bridge",
    "DirectCamera",
    "LoopThread",
    "TrackerCamera",
    "TrackerPoses",
    "TrackerTarget",
    "ViamRobot",
    "call_or_raise",
    "describe_tracker",
    "is_connection_error",
    "is_unimplemented",
    "one_line",
    "tracked_body_pose",
    "tracker_observer",
    "with_retries",
]
