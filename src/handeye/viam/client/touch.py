"""The touch test: check a hand-eye calibration by touching tracked corners with a probe.

The pose tracker reports the corners in the camera frame; the machine's frame system (with
the calibrated camera frame) puts them in the world frame; the arm, carrying a probe of known
length along its tool +Z axis, stops short of each corner by `pretouch_offset_mm` along the
corner's +Z axis (the board normal, into the board), then approaches along that axis, by hand
(typed increments) or by force sensing, until the probe touches. The distance travelled
minus the pretouch offset is the calibration's error along the approach axis.

Conventions:
    Viam units: millimetres, orientation vectors, degrees. The pretouch pose keeps the
    corner's orientation, so the tool +Z points into the board.
"""

from __future__ import annotations

import asyncio
import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from viam.proto.common import Pose as ViamPose
from viam.proto.common import PoseInFrame

from handeye.errors import HandEyeError, InvalidInputError

FORCE_OVERTRAVEL_MM = 10.0
"""Force sensing stops without contact this far past the expected touch point."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TouchOptions:
    """Settings of one touch test (the reference module's touch-test script's flags; defaults in `handeye.cli.touch_test`)."""

    arm_name: str
    pose_tracker_name: str
    motion_service_name: str
    body_names: tuple[str, ...]
    probe_collision_frame: str
    allowed_collision_frames: tuple[str, ...]
    touch_probe_length_mm: float
    pretouch_offset_mm: float
    velocity_normal: float
    velocity_slow: float
    world_frame: str
    scanning_pose: tuple[float, ...] | None
    force_threshold: float
    force_check_step_mm: float
    force_check_delay_s: float
    force_sense: bool = False
    confirm: bool = True

    def __post_init__(self) -> None:
        if not self.body_names:
            msg = "--body-names: expected at least one body name, got none"
            raise InvalidInputError(msg)
        for name in ("touch_probe_length_mm", "pretouch_offset_mm", "force_check_step_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                msg = f"--{name.replace('_', '-')}: expected a positive number, got {value}"
                raise InvalidInputError(msg)
        if self.scanning_pose is not None and len(self.scanning_pose) != 7:
            msg = (
                f"--scanning-pose: expected x y z o_x o_y o_z theta, got {list(self.scanning_pose)}"
            )
            raise InvalidInputError(msg)


@dataclass(frozen=True, slots=True, kw_only=True)
class TouchResult:
    """The outcome at one body.

    Attributes:
        body: The tracked body's name.
        touched: Whether contact was made (force sensing) or the operator finished.
        travelled_mm: Distance moved from the pretouch pose along the approach axis.
        error_mm: `travelled_mm - pretouch_offset_mm` (positive: the corner is farther than
            the calibration says), None when not touched.
        detail: What stopped the approach.
    """

    body: str
    touched: bool
    travelled_mm: float
    error_mm: float | None
    detail: str

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON (the field names)."""
        return asdict(self)


def pretouch_pose(corner: PoseInFrame, *, probe_length_mm: float, offset_mm: float) -> PoseInFrame:
    """The pose `probe_length_mm + offset_mm` back from `corner` along its orientation vector."""
    out = copy.deepcopy(corner)
    o = (out.pose.o_x, out.pose.o_y, out.pose.o_z)
    norm = math.sqrt(sum(v * v for v in o))
    if norm < 1e-12:
        msg = "corner pose: expected a non-zero orientation vector, got (0, 0, 0)"
        raise InvalidInputError(msg)
    back = -(probe_length_mm + offset_mm) / norm
    out.pose.x += o[0] * back
    out.pose.y += o[1] * back
    out.pose.z += o[2] * back
    return out


def advanced(pose: PoseInFrame, distance_mm: float) -> PoseInFrame:
    """`pose` moved `distance_mm` along its orientation vector."""
    out = copy.deepcopy(pose)
    o = (out.pose.o_x, out.pose.o_y, out.pose.o_z)
    norm = math.sqrt(sum(v * v for v in o))
    out.pose.x += o[0] * distance_mm / norm
    out.pose.y += o[1] * distance_mm / norm
    out.pose.z += o[2] * distance_mm / norm
    return out


def _collision_constraints(options: TouchOptions) -> Any:
    from viam.proto.service.motion import CollisionSpecification, Constraints

    spec = CollisionSpecification()
    spec.allows.extend(
        [
            CollisionSpecification.AllowedFrameCollisions(
                frame1=options.probe_collision_frame, frame2=frame
            )
            for frame in options.allowed_collision_frames
        ]
    )
    return Constraints(collision_specification=[spec])


def _force_norm(reply: Mapping[str, Any]) -> float:
    forces = reply.get("tcp_forces_tool") if isinstance(reply, Mapping) else None
    if not isinstance(forces, Mapping):
        msg = (
            "arm do_command get_tcp_forces_tool: expected {'tcp_forces_tool': {Fx_N, Fy_N, "
            f"Fz_N}}, got {reply!r:.80}"
        )
        raise HandEyeError(msg)
    return math.sqrt(sum(float(forces.get(k, 0.0)) ** 2 for k in ("Fx_N", "Fy_N", "Fz_N")))


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class TouchTest:
    """The procedure over a machine's clients (see the module docstring).

    Attributes:
        machine: The `RobotClient` (for `transform_pose`).
        arm: The arm client (`do_command` set_vel / get_tcp_forces_tool).
        motion: The motion service client.
        tracker: The pose tracker client.
        options: The settings.
        ask: Prompt for a line of input (interactive steps).
        say: Report a line of progress.
    """

    machine: Any
    arm: Any
    motion: Any
    tracker: Any
    options: TouchOptions
    ask: Callable[[str], str]
    say: Callable[[str], None]

    async def _set_velocity(self, velocity: float) -> None:
        try:
            await self.arm.do_command({"set_vel": velocity})
        except Exception as err:  # set_vel is a UR-driver command; other arms go on
            self.say(f"arm does not take set_vel ({err}); continuing at its own speed")

    async def _move(self, pose: PoseInFrame, *, allow_probe_contact: bool = False) -> None:
        constraints = _collision_constraints(self.options) if allow_probe_contact else None
        ok = await self.motion.move(
            component_name=self.options.arm_name, destination=pose, constraints=constraints
        )
        if ok is False:
            msg = f"motion.move: could not move {self.options.arm_name} (returned false)"
            raise HandEyeError(msg)

    async def pretouch_poses(self) -> dict[str, PoseInFrame]:
        """The pretouch pose of every body in the world frame, sorted by body name.

        Raises:
            HandEyeError: If the tracker reports no bodies or not the requested ones.
        """
        options = self.options
        poses = await self.tracker.get_poses(body_names=list(options.body_names))
        if not poses:
            msg = "No poses found from pose tracker in camera frame"
            raise HandEyeError(msg)
        if len(poses) != len(options.body_names):
            msg = (
                f"Number of poses found from pose tracker in camera frame ({len(poses)}) does not "
                f"match number of body names ({len(options.body_names)}): got {sorted(poses)}"
            )
            raise HandEyeError(msg)
        out: dict[str, PoseInFrame] = {}
        for name in sorted(poses):
            world = await self.machine.transform_pose(poses[name], options.world_frame)
            out[name] = pretouch_pose(
                world,
                probe_length_mm=options.touch_probe_length_mm,
                offset_mm=options.pretouch_offset_mm,
            )
        return out

    async def _inch(self, name: str, start: PoseInFrame) -> TouchResult:
        travelled = 0.0
        while True:
            answer = self.ask(
                f"{name}: keep going? By how many mm (number, or Enter to finish)? "
            ).strip()
            if not answer:
                return TouchResult(
                    body=name,
                    touched=True,
                    travelled_mm=travelled,
                    error_mm=travelled - self.options.pretouch_offset_mm,
                    detail="operator finished",
                )
            try:
                step = float(answer)
            except ValueError:
                self.say(f"not a number: {answer!r}")
                continue
            try:
                await self._move(advanced(start, travelled + step), allow_probe_contact=True)
            except Exception as err:
                return TouchResult(
                    body=name, touched=False, travelled_mm=travelled, error_mm=None, detail=str(err)
                )
            travelled += step

    async def _force(self, name: str, start: PoseInFrame) -> TouchResult:
        options = self.options
        baseline = _force_norm(await self.arm.do_command({"get_tcp_forces_tool": ""}))
        travelled = 0.0
        limit = options.pretouch_offset_mm + FORCE_OVERTRAVEL_MM
        while travelled < limit:
            travelled += options.force_check_step_mm
            await self._move(advanced(start, travelled), allow_probe_contact=True)
            if options.force_check_delay_s > 0:
                await asyncio.sleep(options.force_check_delay_s)
            force = _force_norm(await self.arm.do_command({"get_tcp_forces_tool": ""}))
            if abs(force - baseline) >= options.force_threshold:
                return TouchResult(
                    body=name,
                    touched=True,
                    travelled_mm=travelled,
                    error_mm=travelled - options.pretouch_offset_mm,
                    detail=f"contact: |F| changed by {abs(force - baseline):.1f} N",
                )
        return TouchResult(
            body=name,
            touched=False,
            travelled_mm=travelled,
            error_mm=None,
            detail=f"no contact within {limit:g} mm",
        )

    async def run(self) -> list[TouchResult]:
        """Scan, compute the pretouch poses, touch every body, return the results."""
        options = self.options
        await self._set_velocity(options.velocity_normal)
        if options.scanning_pose is not None:
            x, y, z, ox, oy, oz, theta = options.scanning_pose
            self.say(f"moving to the scanning pose {list(options.scanning_pose)}")
            await self._move(
                PoseInFrame(
                    reference_frame=options.world_frame,
                    pose=ViamPose(x=x, y=y, z=z, o_x=ox, o_y=oy, o_z=oz, theta=theta),
                )
            )
        if options.confirm:
            self.ask("Press Enter to collect poses...")
        poses = await self.pretouch_poses()
        for name, pose in poses.items():
            p = pose.pose
            self.say(f"{name}: pretouch at x={p.x:.2f} y={p.y:.2f} z={p.z:.2f} mm")
        if options.confirm:
            self.ask("Press Enter to start touches...")
        results: list[TouchResult] = []
        for name, start in poses.items():
            self.say(f"moving to the pretouch pose of {name}")
            await self._move(start)
            await self._set_velocity(options.velocity_slow)
            result = await (
                self._force(name, start) if options.force_sense else self._inch(name, start)
            )
            results.append(result)
            self.say(f"{name}: {result.detail}; moved {result.travelled_mm:.2f} mm")
            await self._set_velocity(options.velocity_normal)
            await self._move(start)
        return results


def summary(results: Sequence[TouchResult]) -> dict[str, Any]:
    """Mean and largest absolute error over the touched bodies (mm)."""
    errors = [abs(r.error_mm) for r in results if r.error_mm is not None]
    return {
        "touched": len(errors),
        "bodies": len(results),
        "mean_abs_error_mm": sum(errors) / len(errors) if errors else None,
        "max_abs_error_mm": max(errors) if errors else None,
    }


__all__ = [
    "FORCE_OVERTRAVEL_MM",
    "TouchOptions",
    "TouchResult",
    "TouchTest",
    "advanced",
    "pretouch_pose",
    "summary",
]
