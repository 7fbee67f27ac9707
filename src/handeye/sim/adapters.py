"""The simulator behind the session protocols: `SimRobot` as a `Robot`, `SimCamera` as a `Camera`.

The robot reports the measured flange pose and the encoder readings (`joint_positions`), as a
real controller does.

The adapters translate the simulator's failures into the session's: an unreachable pose
(out of reach, joint limits, no IK solution) becomes `PoseUnreachableError`, a broken
straight-line path `MotionPlanningError`, an injected capture failure `CaptureError`.
"""

from __future__ import annotations

from collections.abc import Sequence

from handeye._types import Image, Vector
from handeye.camera import CameraModel
from handeye.geometry import Pose
from handeye.kinematics.arm import UnreachablePoseError, UnreachableReason
from handeye.session.devices import CaptureError, MotionPlanningError, PoseUnreachableError
from handeye.sim.robot import SimulatedArm
from handeye.sim.scene import CaptureFailedError, SimCamera, SimScene


def _translated(err: UnreachablePoseError) -> PoseUnreachableError | MotionPlanningError:
    if err.reason is UnreachableReason.PATH_DISCONTINUOUS:
        return MotionPlanningError(str(err))
    return PoseUnreachableError(f"{err} ({err.reason.value})")


class SimRobotAdapter:
    """A `SimRobot` as a session `Robot` (reports the measured flange pose).

    Args:
        robot: The simulated arm.
        linear: Move along a straight line (`move_linear`, may fail with a broken path)
            instead of in joint space (`move_to_pose`).
    """

    def __init__(self, robot: SimulatedArm, *, linear: bool = False) -> None:
        self.robot = robot
        self.linear = linear

    def move_to_pose(self, base_T_flange: Pose) -> None:
        """Move so that the controller reports `base_T_flange`.

        Raises:
            PoseUnreachableError: If the simulated IK finds no configuration.
            MotionPlanningError: If a straight-line path breaks (with `linear`).
        """
        try:
            if self.linear:
                self.robot.move_linear(base_T_flange)
            else:
                self.robot.move_to_pose(base_T_flange)
        except UnreachablePoseError as err:
            raise _translated(err) from err

    def move_to_joints(self, joints_rad: Sequence[float] | Vector) -> None:
        """Move in joint space to `joints_rad`, radians.

        Raises:
            PoseUnreachableError: If the configuration is outside the joint limits.
        """
        try:
            self.robot.move_to_joints(joints_rad)
        except UnreachablePoseError as err:
            raise _translated(err) from err

    def flange_pose(self) -> Pose:
        """The measured `base_T_flange` (nominal kinematics of the encoder readings)."""
        return self.robot.measured_flange_pose()

    def joint_positions(self) -> tuple[float, ...]:
        """The encoder readings, radians (what `flange_pose` is computed from)."""
        return tuple(float(v) for v in self.robot.measured_joints_rad)

    def __repr__(self) -> str:
        return f"SimRobotAdapter({self.robot!r})"


class SimCameraAdapter:
    """A `SimCamera` as a session `Camera`.

    Args:
        camera: The rendering camera.
        report_intrinsics: Report the true intrinsics (as a factory-calibrated camera
            would); False makes the session calibrate them from the images.
    """

    def __init__(self, camera: SimCamera, *, report_intrinsics: bool = True) -> None:
        self.camera = camera
        self.report_intrinsics = report_intrinsics

    def capture(self) -> Image:
        """Render the current view, grey uint8 (height, width).

        Raises:
            CaptureError: For each injected capture failure.
        """
        try:
            return self.camera.capture()
        except CaptureFailedError as err:
            raise CaptureError(str(err)) from err

    def intrinsics(self) -> CameraModel | None:
        """The true intrinsics, or None when they are not reported."""
        return self.camera.camera if self.report_intrinsics else None

    def __repr__(self) -> str:
        return f"SimCameraAdapter({self.camera!r})"


def scene_devices(
    scene: SimScene, *, linear: bool = False, report_intrinsics: bool = True
) -> tuple[SimRobotAdapter, SimCameraAdapter]:
    """The robot and camera of a simulated cell (observe with `handeye.session.ImageObserver`)."""
    return (
        SimRobotAdapter(scene.robot, linear=linear),
        SimCameraAdapter(scene.camera, report_intrinsics=report_intrinsics),
    )


__all__ = ["SimCameraAdapter", "SimRobotAdapter", "scene_devices"]
