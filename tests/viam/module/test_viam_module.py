"""The module as viam-server runs it: a subprocess on a unix socket, driven by ModuleService.

The test process plays viam-server: it serves the simulated arm, camera and motion service
with the SDK's gRPC services on a second socket (`SimParent`), sends Ready with that address,
validates and adds resources, proxies the module's own pose tracker back to it (as the
server does), and calls the hand-eye service through the SDK's generic-service client.
"""

from __future__ import annotations

import asyncio
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from grpclib import GRPCError, Status
from module_protocol import (
    DEPS,
    GENERIC_API,
    HAND_EYE,
    TRACKER,
    add_tracker,
    hand_eye_config,
    module_and_parent,
)
from viam.services.generic import GenericClient

import handeye.cli.main as cli_main
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.geometry import Pose
from helpers.viam_parent import (
    ReconfigureResourceRequest,
    RemoveResourceRequest,
    ValidateConfigRequest,
    add_request,
)
from helpers.viam_sim import MOTION, component_config, frame_pose, make_cell

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("setup", [Setup.EYE_IN_HAND, Setup.EYE_TO_HAND])
def test_module_protocol_run_calibration_recovers_the_true_mount(
    setup: Setup, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cell = make_cell(seed=6 if setup is Setup.EYE_IN_HAND else 4, setup=setup, n_views=8)
    copy = tmp_path / "session"
    if setup is Setup.EYE_IN_HAND:
        # Motion planning mode, with the bundle options the CLI also takes.
        attrs: dict[str, Any] = {"motion": MOTION, "robot_noise_mm": 0.05, "keep_outliers": True}
    else:
        attrs = {"poses": None, "joint_positions": cell.joint_positions}  # joint mode

    async def scenario() -> Pose:
        async with module_and_parent(cell) as (parent, module, stub, data_dir):
            await add_tracker(parent, module, stub)
            config = hand_eye_config(cell, calibration_type=setup.value, solver="bundle", **attrs)
            validated = await stub.ValidateConfig(ValidateConfigRequest(config=config))
            assert list(validated.dependencies) == ["arm", TRACKER]
            assert list(validated.optional_dependencies) == ([MOTION] if "motion" in attrs else [])
            await stub.AddResource(add_request(config, DEPS if "motion" in attrs else DEPS[:2]))
            assert module.channel is not None
            client = GenericClient(HAND_EYE, module.channel)
            reply = await client.do_command({"run_calibration": True})
            result = reply["run_calibration"]
            # Kept for the offline solve below (the module removes its data with the test's
            # parent; solving here would block the parent's loop while the module runs).
            shutil.copytree(result["session_dir"], copy)
            estimate = frame_pose(result["frame"])
            # Within 3 of its own RSS 1-sigma, and as close as the in-process bundle runs on
            # such cells get (0.05 mm / 0.02 deg).
            err_mm = estimate.translation_distance_to(cell.scene.mount) * 1000.0
            err_deg = math.degrees(estimate.rotation_angle_to(cell.scene.mount))
            assert err_mm <= 3.0 * float(np.linalg.norm(result["std"]["translation_mm"]))
            assert err_deg <= 3.0 * float(np.linalg.norm(result["std"]["rotation_deg"]))
            assert err_mm <= 0.05
            assert err_deg <= 0.02
            expected_parent = "arm" if setup is Setup.EYE_IN_HAND else "arm_origin"
            assert result["frame"]["parent"] == expected_parent
            assert result["solver"] == "bundle"
            assert len(result["std"]["translation_mm"]) == 3
            if "robot_noise_mm" in attrs:  # the bundle ran with the configured options
                assert result["options"]["robot_noise_mm"] == pytest.approx(0.05)
                assert result["options"]["keep_outliers"] is True
                assert result["noise"]["robot_translation_mm"] == pytest.approx(0.05)
                assert "robot_trans_noise_m" not in result["noise"]["estimated"]
            else:
                assert "robot_trans_noise_m" in result["noise"]["estimated"]
            # The session folder is a data set in the module's data directory.
            session = Path(result["session_dir"])
            assert session.parent == data_dir / "sessions"
            frames = load_dataset(session).frames
            assert len(frames) == 8
            # The arm's joints reached the module over gRPC in degrees; frames hold radians.
            model = cell.scene.robot.model
            for frame in frames:
                assert frame.joints_rad is not None
                fk = model.flange_pose(np.array(frame.joints_rad))
                assert fk.is_close(frame.base_T_flange, rot_tol_rad=1e-6, trans_tol_m=1e-6)
            status = await client.get_status()
            assert status["state"] == "done"
            assert status["kept"] == 8.0  # a Struct carries every number as a float
            # The module's logs reach the parent (as viam-server collects them).
            for _ in range(200):
                if any("calibration done" in line for line in parent.logs):
                    break
                await asyncio.sleep(0.05)
            assert any("calibration done" in line for line in parent.logs)
            return frame_pose(result["frame"])

    online = asyncio.run(scenario())
    # The module's answer is what `handeye solve` gives for its session folder with the options
    # it ran with (the CLI does not read them from the folder: without the flags the eye-in-hand
    # answer moves by 0.011 mm).
    flags = ["--robot-noise-mm", "0.05", "--keep-outliers"] if "robot_noise_mm" in attrs else []
    capsys.readouterr()
    assert cli_main.main(["-q", "solve", str(copy), "--solver", "bundle", *flags, "--json"]) == 0
    offline = Pose.from_matrix(
        json.loads(capsys.readouterr().out)[
            "flange_T_camera" if setup is Setup.EYE_IN_HAND else "base_T_camera"
        ]
    )
    assert offline.translation_distance_to(online) < 1e-6
    assert offline.rotation_angle_to(online) < 1e-6


def test_module_protocol_bad_config_reconfigure_and_remove() -> None:
    cell = make_cell(seed=6, n_views=4)

    async def scenario() -> None:
        async with module_and_parent(cell) as (parent, module, stub, _):
            bad = hand_eye_config(cell, arm_name=None)
            with pytest.raises(GRPCError, match=r"Missing required arm_name attribute\."):
                await stub.ValidateConfig(ValidateConfigRequest(config=bad))
            await add_tracker(parent, module, stub)
            with pytest.raises(GRPCError, match=r"'magic' is not a valid solver"):
                await stub.AddResource(add_request(hand_eye_config(cell, solver="magic"), DEPS[:2]))
            await stub.AddResource(add_request(hand_eye_config(cell), DEPS[:2]))
            assert module.channel is not None
            client = GenericClient(HAND_EYE, module.channel)
            assert (await client.get_status())["solver"] == "opencv"
            changed = hand_eye_config(cell, solver="hybrid", sleep_seconds=0.25)
            await stub.ReconfigureResource(
                ReconfigureResourceRequest(config=changed, dependencies=DEPS[:2])
            )
            status = await client.get_status()
            assert (status["solver"], status["sleep_seconds"]) == ("hybrid", 0.25)
            # At a view of the whole board (the arm moved through the module), every corner.
            moved = await client.do_command({"move_arm_to_position": 0})
            assert moved == {"move_arm_to_position": 54}
            reply = await client.do_command({"check_bodies": True})
            assert reply == {"check_bodies": "Number of tracked bodies seen: 54"}
            await stub.RemoveResource(RemoveResourceRequest(name=f"{GENERIC_API}/{HAND_EYE}"))
            with pytest.raises(GRPCError, match=r"No resource with name \"hand-eye\" found"):
                await client.do_command({"get_status": True})
            # The module keeps serving its other resources.
            camcal = component_config(
                "camcal",
                GENERIC_API,
                "handeye:calibration:camera_calibration",
                {"pattern_size": [9, 6], "square_size_mm": 30},
            )
            await stub.AddResource(add_request(camcal, []))
            reply = await GenericClient("camcal", module.channel).do_command(
                {"calibrate_camera": {"images": []}}
            )
            assert reply == {
                "success": False,
                "error": "At least one image is required for calibration.",
            }

    asyncio.run(scenario())


async def _refused(call: Any) -> GRPCError:
    """The `GRPCError` an awaited module call fails with."""
    with pytest.raises(GRPCError) as info:
        await call
    return info.value


def test_module_protocol_refuses_units_and_kinematics_without_model_in_clean_errors() -> None:
    cell = make_cell(seed=6, n_views=4)
    metres = {"solver": "bundle", "stop_when": {"sigma_mm": 0.0001}}  # 0.1 mm written in metres
    empty = {"solver": "bundle", "stop_when": {}}
    no_model = {"solver": "bundle", "kinematics": "dh"}

    async def scenario() -> None:
        async with module_and_parent(cell) as (parent, module, stub, _):
            await add_tracker(parent, module, stub)
            checked = []
            for attrs in (metres, empty, no_model):
                config = hand_eye_config(cell, **attrs)
                validated = await _refused(
                    stub.ValidateConfig(ValidateConfigRequest(config=config))
                )
                added = await _refused(stub.AddResource(add_request(config, DEPS[:2])))
                assert validated.status is added.status is Status.INVALID_ARGUMENT
                assert validated.message == added.message  # no prefix, no source path
                checked.append(validated.message)
            assert checked[0] == (
                "'stop_when.sigma_mm': expected a 1-sigma goal from 0.001 to 100 mm, got 0.0001 mm "
                "(in metres? 0.0001 m is 0.1 mm)"
            )
            assert checked[1].startswith("'stop_when': expected 'sigma_mm' (mm) and/or 'sigma_deg'")
            assert checked[2].startswith("'kinematics': 'dh' calibrates the arm's kinematics")
            assert "set 'robot_model' (one of ['ur3e'" in checked[2]
            # DoCommand errors: the message alone.
            few = hand_eye_config(cell, poses=cell.pose_dicts[:2])
            await stub.AddResource(add_request(few, DEPS[:2]))
            assert module.channel is not None
            client = GenericClient(HAND_EYE, module.channel)
            with pytest.raises(NotImplementedError):  # the SDK's service answers UNIMPLEMENTED
                await client.do_command({"move_arm": True})
            too_few = await _refused(client.do_command({"run_calibration": True}))
            assert too_few.status is Status.FAILED_PRECONDITION
            assert too_few.message is not None
            assert too_few.message.startswith(
                "not enough valid measurements collected. Got 2, need at least 3."
            )
            assert "file_name=" not in too_few.message
            assert "line_num=" not in too_few.message
            assert ".py" not in too_few.message

    asyncio.run(scenario())


def test_module_protocol_runs_the_adaptive_plan_to_its_goal() -> None:
    # pose_sampling.plan "adaptive" through viam-server's protocol: the module samples
    # candidates, chooses each next pose from its solve so far, and stops at stop_when.
    from module_protocol import hand_eye_client

    from helpers.viam_sim import sampling_around

    cell = make_cell(seed=3, n_views=1)
    sampling = sampling_around(cell, 150.0, n_poses=14, max_attempts=40, seed=2, plan="adaptive")
    attrs: dict[str, Any] = {
        "poses": None,
        "pose_selection": "auto",
        "pose_sampling": sampling,
        "motion": MOTION,
        "solver": "bundle",
        "robot_model": "ur5e",
        "stop_when": {"sigma_mm": 0.5, "sigma_deg": 0.05},
    }

    async def scenario() -> tuple[dict[str, Any], list[Any]]:
        from handeye.session import load_session

        async with module_and_parent(cell) as (parent, module, stub, _):
            client = await hand_eye_client(parent, module, stub, cell, **attrs)
            reply = await client.do_command({"run_calibration": True})
            result = dict(reply["run_calibration"])
            attempts = load_session(Path(result["session_dir"])).attempts
            return result, [a.entry for a in attempts]

    result, tried = asyncio.run(scenario())
    assert result["goal"]["reached"] is True
    assert 5 <= result["goal"]["n_frames"] < 14
    estimate = frame_pose(result["frame"])
    err_mm = estimate.translation_distance_to(cell.scene.mount) * 1000.0
    assert err_mm <= 3.0 * float(np.linalg.norm(result["std"]["translation_mm"]))
    # Each attempt is one of the seeded sampler's draws, each once, and the plan left the
    # draws' order once the first solve came in (5 frames).
    from handeye.io.viam import parse_pose_sampling
    from handeye.planning import sampled_plan

    draws = list(sampled_plan(parse_pose_sampling(sampling)))
    indices = [
        next(k for k, d in enumerate(draws) if d.is_close(t, rot_tol_rad=1e-9, trans_tol_m=1e-9))
        for t in tried
    ]
    assert len(set(indices)) == len(indices)
    assert indices != sorted(indices)
