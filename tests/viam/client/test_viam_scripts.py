"""`handeye touch-test` and `handeye capture-intrinsics` on fake machines (in process)."""

from __future__ import annotations

import asyncio
import json
import logging
import math
from typing import Any

import numpy as np
import pytest
from viam.components.arm import Arm
from viam.components.camera import Camera
from viam.components.pose_tracker import PoseTracker
from viam.proto.common import Pose as ViamPose
from viam.proto.common import PoseInFrame
from viam.resource.easy_resource import stub_model
from viam.services.generic import Generic
from viam.services.motion import Motion

import handeye.cli.main as cli_main
import handeye.viam.client.connection as connection
from handeye.viam.client.touch import TouchOptions, TouchTest, advanced, pretouch_pose
from handeye.viam.module.service import CameraCalibration
from helpers.viam_sim import SimCameraResource, component_config, make_cell

PROBE_MM = 113.0
OFFSET_MM = 30.0
CALIBRATION_ERROR_MM = 2.0
"""The fake frame system puts the corners this far short of the truth along the normal."""


@pytest.fixture(autouse=True)
def _registered(monkeypatch: pytest.MonkeyPatch) -> None:
    # Until the lead lists the commands in main.COMMANDS.
    extra = tuple(c for c in ("touch_test", "capture_intrinsics") if c not in cli_main.COMMANDS)
    monkeypatch.setattr(cli_main, "COMMANDS", (*cli_main.COMMANDS, *extra))


def test_touch_pretouch_pose_backs_off_along_the_orientation_vector():
    corner = PoseInFrame(
        reference_frame="world", pose=ViamPose(x=100, y=50, z=10, o_x=0, o_y=0, o_z=-2, theta=30)
    )
    pre = pretouch_pose(corner, probe_length_mm=PROBE_MM, offset_mm=OFFSET_MM)
    assert (pre.pose.x, pre.pose.y, pre.pose.z) == pytest.approx(
        (100, 50, 10 + PROBE_MM + OFFSET_MM)
    )
    assert (pre.pose.o_z, pre.pose.theta) == (-2, 30)
    assert corner.pose.z == 10  # not modified
    assert advanced(pre, 5.0).pose.z == pytest.approx(pre.pose.z - 5.0)


# ---- a fake machine: a board on a table, the probe along the tool +Z axis -------------------

NORMAL = np.array([0.0, 0.0, -1.0])
"""Board +Z (into the table) in the world frame."""

CORNERS = {"corner_0": np.array([400.0, 0.0, 20.0]), "corner_1": np.array([430.0, 0.0, 20.0])}


@stub_model
class FakeTracker(PoseTracker):
    async def get_poses(
        self, body_names: list[str], *, extra: Any = None, timeout: Any = None, **kwargs: Any
    ) -> Any:
        # Reported in a "camera" frame equal to the world frame shifted by 100 mm in x.
        return {
            name: PoseInFrame(
                reference_frame="cam",
                pose=ViamPose(x=p[0] - 100.0, y=p[1], z=p[2], o_x=0, o_y=0, o_z=-1, theta=0),
            )
            for name, p in CORNERS.items()
            if not body_names or name in body_names
        }


@stub_model
class ProbeArm(Arm):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.tcp = np.zeros(3)
        self.velocities: list[float] = []

    def touching(self) -> bool:
        tip = self.tcp + PROBE_MM * NORMAL
        return any(float((tip - c) @ NORMAL) >= -1e-9 for c in CORNERS.values())

    async def do_command(self, command: Any, *, timeout: Any = None, **kwargs: Any) -> Any:
        if "set_vel" in command:
            self.velocities.append(float(command["set_vel"]))
            return {}
        force = 20.0 if self.touching() else 0.5
        return {"tcp_forces_tool": {"Fx_N": 0.0, "Fy_N": 0.0, "Fz_N": force}}


@stub_model
class ProbeMotion(Motion):
    def __init__(self, name: str, arm: ProbeArm) -> None:
        super().__init__(name)
        self.arm = arm
        self.collision_moves = 0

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
        assert destination.reference_frame == "world"
        if constraints is not None:
            self.collision_moves += 1
            spec = constraints.collision_specification[0]
            assert [(a.frame1, a.frame2) for a in spec.allows] == [("probe", "board")]
        self.arm.tcp = np.array([destination.pose.x, destination.pose.y, destination.pose.z])
        return True


class FakeMachine:
    """What the commands use of a RobotClient: resources, transform_pose, close."""

    def __init__(self, resources: dict[Any, Any]) -> None:
        self.resources = resources
        self.closed = False

    def get_component(self, name: Any) -> Any:
        return self.resources[name]

    def get_service(self, name: Any) -> Any:
        return self.resources[name]

    async def transform_pose(self, pose: PoseInFrame, destination: str) -> PoseInFrame:
        assert pose.reference_frame == "cam"
        assert destination == "world"
        out = PoseInFrame()
        out.CopyFrom(pose)
        out.reference_frame = "world"
        out.pose.x += 100.0
        out.pose.z += CALIBRATION_ERROR_MM  # the "calibration" is 2 mm short along the normal
        return out

    async def close(self) -> None:
        self.closed = True


def _options(**overrides: Any) -> TouchOptions:
    values: dict[str, Any] = {
        "arm_name": "arm",
        "pose_tracker_name": "tracker",
        "motion_service_name": "motion",
        "body_names": ("corner_1", "corner_0"),
        "probe_collision_frame": "probe",
        "allowed_collision_frames": ("board",),
        "touch_probe_length_mm": PROBE_MM,
        "pretouch_offset_mm": OFFSET_MM,
        "velocity_normal": 25.0,
        "velocity_slow": 10.0,
        "world_frame": "world",
        "scanning_pose": None,
        "force_threshold": 10.0,
        "force_check_step_mm": 0.5,
        "force_check_delay_s": 0.0,
        "force_sense": True,
        "confirm": False,
    }
    values.update(overrides)
    return TouchOptions(**values)


def _probe_cell() -> tuple[ProbeArm, ProbeMotion, FakeMachine]:
    arm = ProbeArm("arm")
    motion = ProbeMotion("motion", arm)
    machine = FakeMachine(
        {
            Arm.get_resource_name("arm"): arm,
            Motion.get_resource_name("motion"): motion,
            PoseTracker.get_resource_name("tracker"): FakeTracker("tracker"),
        }
    )
    return arm, motion, machine


def test_touch_force_sensing_measures_the_calibration_error():
    arm, motion, machine = _probe_cell()
    test = TouchTest(
        machine=machine,
        arm=arm,
        motion=motion,
        tracker=FakeTracker("tracker"),
        options=_options(),
        ask=input,
        say=lambda _: None,
    )
    results = asyncio.run(test.run())
    assert [r.body for r in results] == ["corner_0", "corner_1"]  # sorted by name
    for r in results:
        assert r.touched
        assert r.error_mm == pytest.approx(CALIBRATION_ERROR_MM, abs=0.5)
    assert motion.collision_moves > 0
    assert arm.velocities[:3] == [25.0, 10.0, 25.0]


def test_touch_manual_inching_asks_for_increments():
    arm, motion, machine = _probe_cell()
    answers = iter(["", "", "10", "abc", "21.5", "", "32", ""])
    prompts: list[str] = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        return next(answers)

    options = _options(force_sense=False, confirm=True, body_names=("corner_0", "corner_1"))
    results = asyncio.run(
        TouchTest(
            machine=machine,
            arm=arm,
            motion=motion,
            tracker=FakeTracker("tracker"),
            options=options,
            ask=ask,
            say=lambda _: None,
        ).run()
    )
    assert prompts[0].startswith("Press Enter to collect poses")
    assert prompts[1].startswith("Press Enter to start touches")
    assert results[0].travelled_mm == pytest.approx(31.5)
    assert results[0].error_mm == pytest.approx(1.5)
    assert results[1].travelled_mm == pytest.approx(32.0)


def _connect_to(machine: FakeMachine, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the CLI's `connect` return `machine` (the address comes from the environment)."""

    async def fake_connect(connection: Any) -> FakeMachine:
        return machine

    monkeypatch.setattr(connection, "connect", fake_connect)
    monkeypatch.setenv("VIAM_MACHINE_ADDRESS", "machine.local")


def _touch_argv(body_names: list[str], *extra: str) -> list[str]:
    """`handeye -q touch-test` on the probe cell's resources, touching `body_names`."""
    return [
        "-q",
        "touch-test",
        *("--arm-name", "arm", "--pose-tracker-name", "tracker"),
        *("--motion-service-name", "motion", "--body-names", *body_names),
        *("--probe-collision-frame", "probe", "--allowed-collision-frames", "board"),
        *extra,
        "--yes",
    ]


def test_touch_test_command_prints_json(monkeypatch, capsys):
    _arm, _motion, machine = _probe_cell()
    _connect_to(machine, monkeypatch)
    argv = _touch_argv(
        ["corner_0", "corner_1"],
        "--force-sense",
        "--force-check-step-mm",
        "0.5",
        "--force-check-delay-s",
        "0",
        "--scanning-pose",
        *("400", "0", "300", "0", "0", "-1", "0"),
        "--json",
    )
    assert cli_main.main(argv) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["summary"]["touched"] == 2
    assert document["summary"]["max_abs_error_mm"] == pytest.approx(CALIBRATION_ERROR_MM, abs=0.5)
    assert machine.closed


def test_touch_test_command_rejects_a_count_mismatch(monkeypatch, capsys):
    _arm, _motion, machine = _probe_cell()
    _connect_to(machine, monkeypatch)
    argv = _touch_argv(["corner_0", "corner_7"])
    assert cli_main.main(argv) == 1
    assert "does not match number of body names (2)" in capsys.readouterr().err


# ---- capture-intrinsics ----------------------------------------------------------------------


class MovingCamera(SimCameraResource):
    """A sim camera whose view changes at every capture (the board is moved between shots)."""

    def __init__(self, name: str, cell: Any) -> None:
        super().__init__(name, cell.scene)
        self.views = cell.views

    async def get_images(self, **kwargs: Any) -> Any:
        self.scene.robot.move_to_pose(self.views[self.captures % len(self.views)])
        return await super().get_images(**kwargs)


def _camcal_machine() -> tuple[Any, FakeMachine]:
    cell = make_cell(seed=11, n_views=5)
    camera = MovingCamera("cam", cell)
    service = CameraCalibration.new(
        component_config(
            "camcal",
            "rdk:service:generic",
            "handeye:calibration:camera_calibration",
            {"pattern_size": [9, 6], "square_size_mm": 30},
        ),
        {},
    )
    service.logger.setLevel(logging.WARNING)  # in process, the SDK logger would print to stdout
    machine = FakeMachine(
        {Camera.get_resource_name("cam"): camera, Generic.get_resource_name("camcal"): service}
    )
    return cell, machine


def test_capture_intrinsics_captures_saves_and_calibrates(tmp_path, monkeypatch, capsys):
    cell, machine = _camcal_machine()
    _connect_to(machine, monkeypatch)
    out = tmp_path / "shots"
    argv = [
        "-q",
        "capture-intrinsics",
        "--camera-name",
        "cam",
        "--service-name",
        "camcal",
        "--num-images",
        "5",
        "--out-dir",
        str(out),
        "--yes",
        "--json",
    ]
    assert cli_main.main(argv) == 0
    document = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == [f"image_{i:03d}.jpg" for i in range(1, 6)]
    assert document["success"] is True
    assert document["num_images"] == 5
    assert document["camera_intrinsics"]["K"]["fx"] == pytest.approx(
        cell.scene.camera_model.fx, rel=0.02
    )
    assert set(document["camera_intrinsics"]["dist"]) == {"k1", "k2", "k3", "p1", "p2"}

    # The saved folder can be sent again; the reply then matches.
    _, machine2 = _camcal_machine()

    _connect_to(machine2, monkeypatch)
    assert (
        cli_main.main(
            [
                "-q",
                "capture-intrinsics",
                "--service-name",
                "camcal",
                "--from-dir",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    again = json.loads(capsys.readouterr().out)
    assert again["camera_matrix"]["fx"] == pytest.approx(document["camera_matrix"]["fx"], rel=1e-9)
    assert again["images_dir"] is None

    # A second capture into the same folder keeps the first run's images.
    first_bytes = (out / "image_001.jpg").read_bytes()
    _, machine3 = _camcal_machine()
    _connect_to(machine3, monkeypatch)
    assert cli_main.main(argv) == 0
    capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == [f"image_{i:03d}.jpg" for i in range(1, 11)]
    assert (out / "image_001.jpg").read_bytes() == first_bytes


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--service-name", "camcal"], "--camera-name: expected the camera to capture with"),
        (
            ["--service-name", "camcal", "--camera-name", "cam", "--num-images", "2"],
            "--num-images: expected >= 3, got 2",
        ),
        (
            ["--service-name", "camcal", "--from-dir", "nowhere"],
            "--from-dir: expected a folder of images",
        ),
    ],
)
def test_capture_intrinsics_reports_user_errors(argv, message, monkeypatch, capsys):
    _, machine = _camcal_machine()
    _connect_to(machine, monkeypatch)
    assert cli_main.main(["-q", "capture-intrinsics", *argv]) == 1
    assert message in capsys.readouterr().err


def test_capture_intrinsics_reports_a_failed_calibration(tmp_path, monkeypatch, capsys):
    _, machine = _camcal_machine()
    for i in range(3):
        (tmp_path / f"blank_{i}.png").write_bytes(_blank_png())

    _connect_to(machine, monkeypatch)
    assert (
        cli_main.main(
            ["-q", "capture-intrinsics", "--service-name", "camcal", "--from-dir", str(tmp_path)]
        )
        == 1
    )
    assert "Only found chessboard pattern in 0/3 images" in capsys.readouterr().err


def _blank_png() -> bytes:
    import cv2

    ok, buffer = cv2.imencode(".png", np.full((60, 80), 200, dtype=np.uint8))
    assert ok
    return buffer.tobytes()


def test_touch_options_validation():
    with pytest.raises(Exception, match=r"--body-names: expected at least one body name"):
        _options(body_names=())
    with pytest.raises(
        Exception, match=r"--pretouch-offset-mm: expected a positive number, got -1"
    ):
        _options(pretouch_offset_mm=-1.0)
    assert math.isclose(_options().pretouch_offset_mm, OFFSET_MM)
