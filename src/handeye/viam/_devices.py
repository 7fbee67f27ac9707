"""Session `Robot` and `Camera` protocols over Viam resources (async clients, sync protocols).

The capture loop (`handeye.session`) is synchronous; Viam resources are asyncio clients. The
loop runs in a worker thread and every call is sent to the event loop that owns the clients
(`Bridge`), so the event loop keeps serving other requests (status queries, logs) while the
arm moves. Failures become the session's errors: a refused move skips the pose
(`PoseUnreachableError` / `MotionPlanningError`), a failed capture is retried (`CaptureError`),
a lost connection ends the session (its folder keeps everything taken so far).

Conventions:
    `base_T_flange` is the arm's end-effector pose in the arm's base frame (Viam's
    `get_end_position`, or `motion.get_pose(arm, arm + "_origin")`), metres inside.
    Goals for the motion service are expressed in `<arm>_origin` (the arm's base frame).
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Awaitable, Callable, Coroutine, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from grpclib import GRPCError, Status
from grpclib.exceptions import StreamTerminatedError
from viam.proto.common import PoseInFrame
from viam.proto.component.arm import JointPositions

from handeye._types import Image, Vector
from handeye.camera import CameraModel
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.session import CaptureError, MotionPlanningError, PoseUnreachableError
from handeye.targets import Target, target_from_dict
from handeye.units import deg_from_rad
from handeye.viam._camera import capture_image
from handeye.viam._tracker import CAPTURE_IMAGE_KEY, GET_TARGET_KEY
from handeye.viam.convert import decode_base64_image, pose_from_viam, pose_to_viam

T = TypeVar("T")

MOVE_POLL_SECONDS = 0.05
"""Interval of `arm.is_moving()` polls after a move, seconds (as the reference module)."""

LOST_CONNECTION = (Status.UNAVAILABLE, Status.CANCELLED)
"""gRPC statuses that mean the machine is gone (the session stops instead of skipping)."""


def is_connection_error(err: BaseException) -> bool:
    """True when `err` means the connection to the machine is lost."""
    if isinstance(err, GRPCError):
        return err.status in LOST_CONNECTION
    return isinstance(err, ConnectionError | StreamTerminatedError | TimeoutError)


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


@dataclass(frozen=True, slots=True, eq=False)
class JointTarget(Pose):
    """A plan entry given in joint space (radians).

    Viam reports no forward kinematics for arbitrary joints, so the commanded flange pose of
    such an entry is unknown: it carries the identity pose (what the session records as the
    commanded pose) and the joints; `ViamRobot.move_to_pose` moves in joint space. The kept
    frame records the pose the arm reports after the move.
    """

    joints_rad: tuple[float, ...] = ()

    @classmethod
    def of(cls, joints_rad: Sequence[float]) -> JointTarget:
        """A joint-space entry."""
        return cls(np.eye(3), np.zeros(3), tuple(float(v) for v in joints_rad))


class ViamRobot:
    """A Viam arm (optionally with the motion service) as a session `Robot`.

    Args:
        bridge: Runs the async client calls.
        arm: The arm client or resource.
        arm_name: Its component name.
        motion: The motion service, or None (moves go to the arm directly).
        read_with_motion: Read the achieved pose with `motion.get_pose` instead of
            `arm.get_end_position`.
        sleep: Sleep function for the `is_moving` polls.
    """

    def __init__(
        self,
        bridge: Bridge,
        *,
        arm: Any,
        arm_name: str,
        motion: Any = None,
        read_with_motion: bool = False,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.bridge = bridge
        self.arm = arm
        self.arm_name = arm_name
        self.motion = motion
        self.read_with_motion = read_with_motion
        self.sleep = sleep

    @property
    def origin_frame(self) -> str:
        """The arm's base frame in the frame system."""
        return f"{self.arm_name}_origin"

    def _call(self, make: Callable[[], Awaitable[T]], wrap: type[HandEyeError], what: str) -> T:
        async def call() -> T:
            return await make()

        try:
            return self.bridge.run(call())
        except Exception as err:
            if is_connection_error(err):
                raise
            msg = f"{what}: {one_line(err)}"
            raise wrap(msg) from err

    def _wait_stopped(self) -> None:
        while self._call(self.arm.is_moving, PoseUnreachableError, "arm.is_moving"):
            self.sleep(MOVE_POLL_SECONDS)

    def move_to_pose(self, base_T_flange: Pose) -> None:
        """Move the end effector to `base_T_flange` (motion planning if configured).

        Raises:
            MotionPlanningError: If the motion service refuses or fails the move.
            PoseUnreachableError: If the arm refuses a direct move.
        """
        if isinstance(base_T_flange, JointTarget):
            self.move_to_joints(base_T_flange.joints_rad)
            return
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
        values = [deg_from_rad(float(v)) for v in np.asarray(joints_rad, dtype=float).reshape(-1)]
        self._call(
            lambda: self.arm.move_to_joint_positions(positions=JointPositions(values=values)),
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


def _decoded_capture(reply: Any) -> Image:
    block = reply.get(CAPTURE_IMAGE_KEY) if isinstance(reply, Mapping) else None
    if not isinstance(block, Mapping) or not isinstance(block.get("image"), str):
        msg = f"pose tracker capture_image: expected {{'image': base64, ...}}, got {block!r:.80}"
        raise CaptureError(msg)
    try:
        return decode_base64_image(block["image"])
    except InvalidInputError as err:
        raise CaptureError(str(err)) from err


class TrackerCamera:
    """A handeye pose tracker's camera as a session `Camera` (images via `capture_image`).

    Args:
        bridge: Runs the async client calls.
        tracker: The pose tracker client or resource.
        camera: The intrinsics the tracker uses.
    """

    def __init__(self, bridge: Bridge, tracker: Any, camera: CameraModel | None) -> None:
        self.bridge = bridge
        self.tracker = tracker
        self.camera = camera

    def capture(self) -> Image:
        """One image.

        Raises:
            CaptureError: If the tracker or its camera fails.
        """

        async def call() -> Any:
            return await self.tracker.do_command({CAPTURE_IMAGE_KEY: True})

        try:
            reply = self.bridge.run(call())
        except Exception as err:
            if is_connection_error(err):
                raise
            msg = f"pose tracker capture_image: {one_line(err)}"
            raise CaptureError(msg) from err
        return _decoded_capture(reply)

    def intrinsics(self) -> CameraModel | None:
        """The tracker's intrinsics."""
        return self.camera


class DirectCamera:
    """A Viam camera as a session `Camera` (for `handeye calibrate --viam`)."""

    def __init__(self, bridge: Bridge, camera: Any, model: CameraModel | None) -> None:
        self.bridge = bridge
        self.camera = camera
        self.model = model

    def capture(self) -> Image:
        """One image.

        Raises:
            CaptureError: If the camera fails or sends no usable image.
        """
        try:
            return self.bridge.run(capture_image(self.camera)).image
        except Exception as err:
            if is_connection_error(err):
                raise
            msg = f"camera get_images: {one_line(err)}"
            raise CaptureError(msg) from err

    def intrinsics(self) -> CameraModel | None:
        """The camera's intrinsics."""
        return self.model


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
    except NotImplementedError:
        return None
    except GRPCError as err:
        if err.status is Status.UNIMPLEMENTED:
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
    "MOVE_POLL_SECONDS",
    "Bridge",
    "DirectCamera",
    "JointTarget",
    "LoopThread",
    "TrackerCamera",
    "TrackerTarget",
    "ViamRobot",
    "describe_tracker",
    "is_connection_error",
    "one_line",
    "with_retries",
]
