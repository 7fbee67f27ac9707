"""The `run_calibration` reply through the module protocol: what `handeye solve` gives, no nulls.

Each test starts `python -m handeye.viam` under the simulated parent (`module_protocol`) and
calls the service as a Viam client does. A null in a reply would reach a Python client as 0
(`struct_to_dict`), so `_raw_command` reads the Struct itself and `_nulls` lists every null.
"""

from __future__ import annotations

import asyncio
import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from cells import dh_error_cell, one_axis_cell
from google.protobuf.struct_pb2 import Struct, Value
from module_protocol import DEPS, HAND_EYE, hand_eye_client, hand_eye_config, module_and_parent
from viam.proto.common import DoCommandRequest
from viam.proto.service.generic import GenericServiceStub
from viam.utils import dict_to_struct, struct_to_dict

import handeye.cli.main as cli_main
from helpers.viam_parent import ReconfigureResourceRequest
from helpers.viam_sim import SimCell, frame_pose

pytestmark = pytest.mark.slow


def _nulls(value: Value | Struct, path: str = "") -> list[str]:
    """Paths of every null in a Struct (what the SDK would hand a client as 0)."""
    if isinstance(value, Struct):
        return [p for k, v in value.fields.items() for p in _nulls(v, f"{path}.{k}")]
    kind = value.WhichOneof("kind")
    if kind == "null_value":
        return [path]
    if kind == "struct_value":
        return _nulls(value.struct_value, path)
    if kind == "list_value":
        return [p for i, v in enumerate(value.list_value.values) for p in _nulls(v, f"{path}[{i}]")]
    return []


async def _raw_command(channel: Any, command: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """DoCommand on the hand-eye service: the reply as a client reads it, and its nulls."""
    request = DoCommandRequest(name=HAND_EYE, command=dict_to_struct(command))
    response = await GenericServiceStub(channel).DoCommand(request)
    return struct_to_dict(response.result), _nulls(response.result)


def _mount_error_mm(reply: dict[str, Any], cell: SimCell) -> float:
    return 1e3 * frame_pose(reply["frame"]).translation_distance_to(cell.scene.mount)


def _offline_solve(folder: Path, capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    """`handeye solve FOLDER --solver bundle --json` of the session folder."""
    capsys.readouterr()
    assert cli_main.main(["-q", "solve", str(folder), "--solver", "bundle", "--json"]) == 0
    return json.loads(capsys.readouterr().out)  # type: ignore[no-any-return]


def test_module_protocol_reply_carries_the_kinematic_calibration(capsys, tmp_path):
    cell = dh_error_cell()
    session = tmp_path / "session"

    async def scenario() -> tuple[dict[str, Any], list[str]]:
        async with module_and_parent(cell) as (parent, module, stub, _):
            await hand_eye_client(parent, module, stub, cell, solver="bundle", robot_model="ur5e")
            reply, nulls = await _raw_command(module.channel, {"run_calibration": True})
            # Kept for the offline solve (the parent's loop must not block while the module runs).
            shutil.copytree(reply["run_calibration"]["session_dir"], session)
            return reply["run_calibration"], nulls

    run, nulls = asyncio.run(scenario())
    stored = json.loads((session / "calibration.json").read_text())
    offline = _offline_solve(session, capsys)
    assert nulls == []
    kinematic = run["robot_calibration"]
    assert kinematic["model"] == "ur5e"
    assert kinematic["kinematics"] in ("joint-offsets", "dh")  # the set the held-out poses chose
    assert kinematic["reason"]
    scores = {c["kinematics"]: c["heldout_rmse_px"] for c in kinematic["candidates"]}
    assert scores[kinematic["kinematics"]] < scores["none"]
    assert all(isinstance(p["std"], float) and p["std"] > 0 for p in kinematic["parameters"])
    # A joint offset kept at nominal has no std: the word, not a null read as 0.
    assert "not estimated" in kinematic["std_rad"]
    # What `handeye solve` of the session folder gives.
    expected = offline["robot_calibration"]
    assert [p["name"] for p in kinematic["parameters"]] == [
        p["name"] for p in expected["parameters"]
    ]
    for got, want in zip(kinematic["parameters"], expected["parameters"], strict=True):
        assert got["value"] == pytest.approx(want["value"], rel=1e-6, abs=1e-12)
    assert run["unobservable"] == offline["unobservable"] == []
    assert run["motion_class"] == "6-dof"
    # The target's size: the one the mount used, and what the robot's motion measures of it
    # (undetermined here, with the arm's lengths calibrated: a word, not a null).
    scale = run["target_scale"]
    assert scale["used"] == pytest.approx(offline["target_scale"]["used"], rel=1e-9)
    assert scale["used_std"] == pytest.approx(offline["target_scale"]["used_std"], rel=1e-6)
    assert all(v is not None for v in scale.values())
    assert run["verdict"] == offline["verdict"]
    assert run["diagnosis"] == offline["diagnosis"]
    assert "arm kinematics calibrated" in run["verdict"]["text"]
    # The noise model is not named like the arm model attribute.
    assert run["refinement"]["robot_noise_model"] in ("exact", "estimated", "deflated", "inflated")
    assert "robot_model" not in run["refinement"]
    assert run["options"]["robot_noise_mm"] == "estimated"
    assert run["options"]["pixel_noise_px"] == "estimated"
    # The session folder holds the same reply.
    assert set(stored) == set(run)
    assert stored["robot_calibration"]["parameters"] == kinematic["parameters"]
    assert stored["refinement"]["robot_noise_model"] == run["refinement"]["robot_noise_model"]


def test_module_protocol_one_axis_reply_says_undetermined_and_priors_determine_it():
    cell = one_axis_cell()
    true_z_m = float(cell.scene.mount.translation[2])
    attrs = {"solver": "bundle", "stop_when": {"sigma_mm": 0.05}}

    async def scenario() -> tuple[Any, ...]:
        async with module_and_parent(cell) as (parent, module, stub, _):
            await hand_eye_client(parent, module, stub, cell, **attrs)
            open_axis = await _raw_command(module.channel, {"run_calibration": True})
            diversity = await _raw_command(module.channel, {"compute_pose_diversity": True})
            prior = f"flange_T_camera.translation_z={true_z_m:.4f}+-0.0005"
            changed = hand_eye_config(cell, **attrs, priors=[prior])
            await stub.ReconfigureResource(
                ReconfigureResourceRequest(config=changed, dependencies=DEPS[:2])
            )
            with_prior = await _raw_command(module.channel, {"run_calibration": True})
            return open_axis, diversity, with_prior

    (run, nulls), (diversity, diversity_nulls), (prior_run, prior_nulls) = asyncio.run(scenario())
    run, diversity, prior_run = (
        run["run_calibration"],
        diversity["compute_pose_diversity"],
        prior_run["run_calibration"],
    )
    assert nulls == diversity_nulls == prior_nulls == []
    # The axis the data leave open: a word and `determined: false`, not a std of 0.
    assert run["motion_class"] == "one-axis"
    assert run["std"]["translation_mm"][2] == "undetermined"
    assert run["std"]["determined"] == {
        "translation": [True, True, False],
        "rotation": [True, True, True],
    }
    (open_param,) = run["unobservable"]
    assert open_param["parameter"] == "flange_T_camera.translation_z"
    # The fix names the module's attribute, not the CLI's flag.
    fix = '"priors": ["flange_T_camera.translation_z=VALUE+-STD"]'
    assert fix in open_param["fix"]
    assert any(fix in w for w in run["warnings"])
    assert not any("--prior" in text for text in [open_param["fix"], *run["warnings"]])
    # A translation-only goal has no rotation goal (not a goal of 0 rad).
    assert run["goal"]["rotation_rad"] == "no goal"
    assert run["goal"]["translation_m"] == pytest.approx(5e-5)
    assert diversity["translation_condition_number"] == "infinite"
    # The `priors` attribute measures the open axis.
    assert prior_run["options"]["priors"] == [
        {
            "parameter": "flange_T_camera.translation_z",
            "value_m": pytest.approx(true_z_m, abs=1e-4),
            "std_m": 0.0005,
        }
    ]
    assert prior_run["unobservable"] == []
    assert prior_run["std"]["determined"]["translation"] == [True, True, True]
    assert 0.0 < prior_run["std"]["translation_mm"][2] <= 0.5 + 1e-6
    assert _mount_error_mm(prior_run, cell) < 0.1
