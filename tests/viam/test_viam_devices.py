"""The capture engine's protocols over Viam resources: joints, unimplemented methods, trackers."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from grpclib import GRPCError, Status
from viam.components.arm import Arm
from viam.components.pose_tracker import PoseTracker
from viam.errors import MethodNotImplementedError
from viam.proto.common import PoseInFrame
from viam.resource.easy_resource import stub_model

from handeye.errors import TargetNotFoundError
from handeye.geometry import Pose
from handeye.session import CaptureError, PoseObserver, Robot
from handeye.viam.convert import pose_to_viam
from handeye.viam.devices import LoopThread, TrackerPoses, ViamRobot, is_unimplemented
from helpers.viam_sim import make_cell


@pytest.fixture
def loop() -> Any:
    thread = LoopThread()
    yield thread
    thread.close()


@stub_model
class PoseOnlyArm(Arm):
    """An arm that reports its end position but not its joints (the stub raises)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.calls = 0

    async def get_end_position(self, *, extra: Any = None, timeout: Any = None, **kwargs: Any):
        self.calls += 1
        return pose_to_viam(Pose.from_rotvec([0.0, 3.0, 0.0], [0.4, 0.0, 0.3]))


@stub_model
class Tracker(PoseTracker):
    def __init__(self, name: str, replies: list[Any]) -> None:
        super().__init__(name)
        self.replies = replies

    async def get_poses(
        self, body_names: list[str], *, extra: Any = None, timeout: Any = None, **kwargs: Any
    ) -> Any:
        reply = self.replies.pop(0)
        if isinstance(reply, BaseException):
            raise reply
        return reply


def test_devices_robot_reports_joints_in_radians(loop) -> None:
    cell = make_cell(seed=3, n_views=2)
    cell.scene.robot.move_to_pose(cell.views[1])
    robot = ViamRobot(loop.bridge, arm=cell.arm, arm_name="arm")
    assert isinstance(robot, Robot)
    joints = robot.joint_positions()
    assert joints is not None
    np.testing.assert_allclose(joints, cell.scene.robot.measured_joints_rad, atol=1e-12)


def test_devices_robot_without_joint_positions_reports_none_once(loop) -> None:
    arm = PoseOnlyArm("arm")
    robot = ViamRobot(loop.bridge, arm=arm, arm_name="arm")
    assert robot.joint_positions() is None
    assert robot.reports_joints is False  # not asked again at every stop
    assert robot.joint_positions() is None
    assert robot.flange_pose() is not None


def test_devices_unimplemented_is_recognised_in_process_and_on_the_wire() -> None:
    assert is_unimplemented(NotImplementedError())
    assert is_unimplemented(MethodNotImplementedError("get_joint_positions"))
    assert is_unimplemented(GRPCError(Status.UNIMPLEMENTED, "no"))
    # The SDK's server sends a resource's NotImplementedError as UNKNOWN with its name first.
    assert is_unimplemented(GRPCError(Status.UNKNOWN, "NotImplementedError -  - file_name=x"))
    assert not is_unimplemented(GRPCError(Status.UNKNOWN, "camera unplugged"))
    assert not is_unimplemented(RuntimeError("NotImplementedError"))


def test_devices_tracker_poses_take_one_body_and_classify_failures(loop) -> None:
    body = PoseInFrame(
        reference_frame="cam", pose=pose_to_viam(Pose.from_rotvec([0.1, 0, 0], [0, 0, 0.5]))
    )
    tracker = Tracker(
        "t",
        [
            {"tag_20": body},
            {},
            {"tag_20": body, "tag_21": body},
            RuntimeError("camera unplugged"),
            GRPCError(Status.UNAVAILABLE, "gone"),
        ],
    )
    observer = PoseObserver(TrackerPoses(loop.bridge, tracker, ["tag_20"]))
    seen = observer.observe().camera_T_target
    assert seen is not None
    assert seen.is_close(Pose.from_rotvec([0.1, 0, 0], [0, 0, 0.5]))
    with pytest.raises(TargetNotFoundError, match=r"looking for: \['tag_20'\]"):
        observer.observe()
    with pytest.raises(TargetNotFoundError, match="more than 1 body detected"):
        observer.observe()
    with pytest.raises(CaptureError, match="pose tracker get_poses: camera unplugged"):
        observer.observe()
    with pytest.raises(GRPCError):  # a lost connection ends the session
        observer.observe()


def test_devices_joint_moves_are_sent_in_degrees(loop) -> None:
    cell = make_cell(seed=3, n_views=2)
    target = cell.joint_positions[1]
    robot = ViamRobot(loop.bridge, arm=cell.arm, arm_name="arm")
    robot.move_to_joints(target)
    np.testing.assert_allclose(cell.scene.robot.joints_rad, target, atol=1e-12)
