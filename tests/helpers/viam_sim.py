"""Simulated Viam resources (SDK ABC subclasses) over `handeye.sim`, and config helpers.

`SimArm` (Arm), `SimCameraResource` (Camera) and `SimMotion` (Motion) share one simulated
cell: the camera renders the target from the arm's current true pose. Unimplemented
abstract methods are stubbed with `viam.resource.easy_resource.stub_model`.

Rendering and inverse kinematics run in a worker thread (`asyncio.to_thread`), as a real
viam-server answers while a component works: the module's connection to its parent checks it
every 10 s with a 1 s timeout and exits when three checks fail. With the work on the event loop,
a loaded machine (the full suite on 2 cores) blocked it long enough for that, and the module
process exited silently mid-session.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from viam.components.arm import Arm, JointPositions
from viam.components.camera import Camera
from viam.components.pose_tracker import PoseTracker
from viam.media.video import CameraMimeType, NamedImage
from viam.proto.app.robot import ComponentConfig
from viam.proto.common import PoseInFrame, ResponseMetadata
from viam.proto.component.camera import DistortionParameters, IntrinsicParameters
from viam.resource.easy_resource import stub_model
from viam.services.motion import Motion
from viam.utils import dict_to_struct

from handeye.choices import Setup
from handeye.geometry import Pose
from handeye.io.viam import pose_from_viam_frame
from handeye.sim import RobotNoise, SimScene, make_sim_scene, sample_views
from handeye.viam.convert import pose_from_viam, pose_to_viam, viam_pose_dict

ARM = "arm"
CAMERA = "cam"
MOTION = "motion"
TRACKER = "tracker"

REFERENCE_POSE_SAMPLING: dict[str, Any] = {
    "workspace_bounds": {
        "x": {"min": 200, "max": 600},
        "y": {"min": -300, "max": 300},
        "z": {"min": 200, "max": 500},
    },
    "look_at_point": [400, 0, 0],
    "n_poses": 12,
    "seed": 42,
}
"""A `pose_sampling` block as the reference module's README writes one (millimetres)."""


@stub_model
class SimArm(Arm):
    """A Viam arm over the simulated robot (moves complete before returning)."""

    def __init__(self, name: str, scene: SimScene) -> None:
        super().__init__(name)
        self.scene = scene
        self.moves: list[str] = []

    async def get_end_position(self, *, extra: Any = None, timeout: Any = None, **kwargs: Any):
        return pose_to_viam(self.scene.robot.measured_flange_pose())

    async def move_to_position(
        self, pose: Any, *, extra: Any = None, timeout: Any = None, **kwargs: Any
    ):
        self.moves.append("pose")
        await asyncio.to_thread(self.scene.robot.move_to_pose, pose_from_viam(pose))

    async def move_to_joint_positions(
        self, positions: JointPositions, *, extra: Any = None, timeout: Any = None, **kwargs: Any
    ):
        self.moves.append("joints")
        await asyncio.to_thread(self.scene.robot.move_to_joints, np.deg2rad(list(positions.values)))

    async def get_joint_positions(self, *, extra: Any = None, timeout: Any = None, **kwargs: Any):
        return JointPositions(values=np.rad2deg(self.scene.robot.measured_joints_rad).tolist())

    async def is_moving(self) -> bool:
        return False

    async def stop(self, *, extra: Any = None, timeout: Any = None, **kwargs: Any) -> None:
        return None


@stub_model
class SimCameraResource(Camera):
    """A Viam camera that renders the simulated cell (PNG), with intrinsics.

    Args:
        properties: "brown_conrady" (Viam order k1 k2 k3 p1 p2), "half_res" (the same at
            half the image size), "none" (no focal length: fall back to get_camera_params).
        fail_first: The first captures raise (USB drop-outs).
        fail_captures: 1-based numbers of further captures that raise.
    """

    def __init__(
        self,
        name: str,
        scene: SimScene,
        *,
        properties: str = "brown_conrady",
        fail_first: int = 0,
        fail_captures: Sequence[int] = (),
    ) -> None:
        super().__init__(name)
        self.scene = scene
        self.properties_mode = properties
        self.fail_remaining = fail_first
        self.fail_captures = set(fail_captures)
        self.captures = 0

    async def get_images(
        self,
        *,
        filter_source_names: Any = None,
        extra: Any = None,
        timeout: Any = None,
        **kwargs: Any,
    ):
        self.captures += 1
        if self.fail_remaining > 0 or self.captures in self.fail_captures:
            self.fail_remaining = max(0, self.fail_remaining - 1)
            msg = "simulated camera drop-out"
            raise RuntimeError(msg)
        image = await asyncio.to_thread(self.scene.camera.capture)
        ok, buffer = cv2.imencode(".png", image)
        assert ok
        return [NamedImage("color", buffer.tobytes(), CameraMimeType.PNG)], ResponseMetadata()

    async def get_properties(self, *, timeout: Any = None, **kwargs: Any):
        cam = self.scene.camera_model
        if self.properties_mode == "none":
            return Camera.Properties(supports_pcd=False)
        scale = 0.5 if self.properties_mode == "half_res" else 1.0
        k1, k2, p1, p2, k3 = (float(v) for v in cam.dist5[:5])
        return Camera.Properties(
            supports_pcd=False,
            intrinsic_parameters=IntrinsicParameters(
                width_px=int(cam.width * scale),
                height_px=int(cam.height * scale),
                focal_x_px=cam.fx * scale,
                focal_y_px=cam.fy * scale,
                center_x_px=(cam.cx + 0.5) * scale - 0.5,
                center_y_px=(cam.cy + 0.5) * scale - 0.5,
            ),
            distortion_parameters=DistortionParameters(
                model="brown_conrady", parameters=[k1, k2, k3, p1, p2]
            ),
        )

    async def do_command(self, command: Mapping[str, Any], *, timeout: Any = None, **kwargs: Any):
        if "get_camera_params" in command:
            cam = self.scene.camera_model
            k1, k2, p1, p2, k3 = (float(v) for v in cam.dist5[:5])
            return {
                "Color": {
                    "intrinsics": {"fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy},
                    "distortion": {"k1": k1, "k2": k2, "p1": p1, "p2": p2, "k3": k3},
                }
            }
        return {key: "unsupported key" for key in command}


@stub_model
class SimMotion(Motion):
    """A Viam motion service that moves the simulated arm by IK (goals in `<arm>_origin`)."""

    def __init__(self, name: str, scene: SimScene, *, arm_name: str = ARM) -> None:
        super().__init__(name)
        self.scene = scene
        self.arm_name = arm_name
        self.moves = 0

    async def move(
        self,
        component_name: Any,
        destination: PoseInFrame,
        world_state: Any = None,
        constraints: Any = None,
        *,
        extra: Any = None,
        timeout: Any = None,
        **kwargs: Any,
    ) -> bool:
        assert component_name == self.arm_name
        assert destination.reference_frame == f"{self.arm_name}_origin"
        self.moves += 1
        await asyncio.to_thread(self.scene.robot.move_to_pose, pose_from_viam(destination.pose))
        return True

    async def get_pose(
        self,
        component_name: Any,
        destination_frame: str,
        supplemental_transforms: Any = None,
        *,
        extra: Any = None,
        timeout: Any = None,
        **kwargs: Any,
    ) -> PoseInFrame:
        assert destination_frame == f"{self.arm_name}_origin"
        return PoseInFrame(
            reference_frame=destination_frame,
            pose=pose_to_viam(self.scene.robot.measured_flange_pose()),
        )


@stub_model
class ForeignTracker(PoseTracker):
    """A pose tracker of another module: `get_poses` only (like an AprilTag tracker)."""

    def __init__(self, name: str, inner: Any) -> None:
        super().__init__(name)
        self.inner = inner

    async def get_poses(
        self, body_names: list[str], *, extra: Any = None, timeout: Any = None, **kwargs: Any
    ) -> Any:
        return await self.inner.get_poses(body_names)

    async def do_command(self, command: Any, *, timeout: Any = None, **kwargs: Any) -> Any:
        raise NotImplementedError


@dataclass
class SimCell:
    """A simulated cell as Viam resources, with its ground truth and a view plan."""

    scene: SimScene
    arm: SimArm
    camera: SimCameraResource
    motion: SimMotion
    views: tuple[Pose, ...]

    @property
    def pose_dicts(self) -> list[dict[str, float]]:
        """The views as the `poses` attribute (mm, orientation vector in degrees)."""
        return [viam_pose_dict(pose_to_viam(p)) for p in self.views]

    @property
    def joint_positions(self) -> list[list[float]]:
        """The views as the `joint_positions` attribute (radians)."""
        return [self.scene.robot.solve(p).joints_rad.tolist() for p in self.views]

    def dependencies(self, *extra: Any) -> dict[Any, Any]:
        deps: dict[Any, Any] = {
            Arm.get_resource_name(self.arm.name): self.arm,
            Camera.get_resource_name(self.camera.name): self.camera,
            Motion.get_resource_name(self.motion.name): self.motion,
        }
        for resource in extra:
            deps[type(resource).get_resource_name(resource.name)] = resource
        return deps


def sampling_around(cell: SimCell, margin_mm: float, **more: Any) -> dict[str, Any]:
    """A `pose_sampling` block: a box of `margin_mm` around the cell's home flange position,
    looking at its target (mm), with `more` keys (n_poses, seed, plan, ...)."""
    home = cell.scene.nominal_flange_pose.translation * 1000.0
    return {
        "workspace_bounds": {
            axis: {"min": float(home[k] - margin_mm), "max": float(home[k] + margin_mm)}
            for k, axis in enumerate("xyz")
        },
        "look_at_point": (cell.scene.look_at_point * 1000.0).tolist(),
        **more,
    }


def make_cell(
    *,
    seed: int = 3,
    setup: Setup = Setup.EYE_IN_HAND,
    n_views: int = 8,
    properties: str = "brown_conrady",
    fail_first: int = 0,
    fail_captures: Sequence[int] = (),
    arm_name: str = ARM,
    camera_name: str = CAMERA,
    motion_name: str = MOTION,
) -> SimCell:
    """A noise-free simulated cell with `n_views` reachable views of the whole target."""
    rng = np.random.default_rng(seed)
    scene = make_sim_scene(rng=rng, setup=setup, robot_noise=RobotNoise.none())
    views = sample_views(scene, n_views, rng=rng)
    return SimCell(
        scene=scene,
        arm=SimArm(arm_name, scene),
        camera=SimCameraResource(
            camera_name,
            scene,
            properties=properties,
            fail_first=fail_first,
            fail_captures=fail_captures,
        ),
        motion=SimMotion(motion_name, scene, arm_name=arm_name),
        views=views,
    )


def component_config(
    name: str, api: str, model: str, attributes: Mapping[str, Any]
) -> ComponentConfig:
    """A `ComponentConfig` as viam-server sends it (attributes through a protobuf Struct)."""
    return ComponentConfig(
        name=name, api=api, model=model, attributes=dict_to_struct(dict(attributes))
    )


def tracker_attributes(**overrides: Any) -> dict[str, Any]:
    attrs: dict[str, Any] = {"camera_name": CAMERA, "pattern_size": [9, 6], "square_size_mm": 30}
    attrs.update(overrides)
    return attrs


def hand_eye_attributes(cell: SimCell | None = None, **overrides: Any) -> dict[str, Any]:
    attrs: dict[str, Any] = {
        "arm_name": ARM,
        "pose_tracker": TRACKER,
        "calibration_type": "eye-in-hand",
        "method": "CALIB_HAND_EYE_PARK",
        "sleep_seconds": 0,
        "camera_retry_sleep_seconds": 0,
    }
    if cell is not None:
        attrs["poses"] = cell.pose_dicts
    attrs.update(overrides)
    return attrs


def frame_pose(frame: Mapping[str, Any]) -> Pose:
    """The `frame` block of a run_calibration reply as a Pose (metres)."""
    return pose_from_viam_frame(frame)


def views_as(cell: SimCell, kind: str) -> Sequence[Any]:
    return cell.pose_dicts if kind == "poses" else cell.joint_positions


def interrupt_move(
    monkeypatch: Any, move: int, error: BaseException | None = None
) -> Callable[[], None]:
    """Make the `move`-th `ViamRobot.move_to_pose` raise `error` (default: the machine drops
    the connection, ConnectionError; KeyboardInterrupt for Ctrl-C).

    Returns:
        A function that restores the real move (reconnects).
    """
    from handeye.viam.devices import ViamRobot

    real = ViamRobot.move_to_pose
    calls = {"n": 0}

    def interrupted(self: ViamRobot, pose: Pose) -> None:
        calls["n"] += 1
        if calls["n"] == move:
            raise error or ConnectionError("machine connection lost")
        real(self, pose)

    monkeypatch.setattr(ViamRobot, "move_to_pose", interrupted)
    return lambda: monkeypatch.setattr(ViamRobot, "move_to_pose", real)
