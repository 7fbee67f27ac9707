"""The arm-demos workflow: calib_samples.npz -> import -> solve -> one <origin> per method."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest

import handeye.cli.main as cli_main
from handeye.calibration import calibrate_prepared
from handeye.calibration.prepare import prepare_dataset
from handeye.data import load_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose, matrix_from_rpy
from handeye.io.exporters.urdf import optical_to_body
from handeye.io.results import calibration_document, pose_to_list
from handeye.ros.urdf import urdf_report
from handeye.sim.synthetic import SceneConfig, make_scene
from helpers import assert_pose_close

TAG = re.compile(r'^<origin xyz="([^"]+)" rpy="([^"]+)" />$')
OPENCV_METHODS = ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS")


def _origin(line: str) -> Pose:
    match = TAG.match(line)
    assert match is not None, line
    xyz = [float(v) for v in match.group(1).split()]
    rpy = [float(v) for v in match.group(2).split()]
    return Pose(matrix_from_rpy(rpy), xyz)


def _blocks(text: str) -> dict[str, str]:
    """Name line -> the tag (or failure) line that follows it."""
    lines = text.splitlines()
    return {lines[i]: lines[i + 1] for i in range(2, len(lines) - 1) if lines[i] and lines[i + 1]}


def _npz_workflow(
    tmp_path: Path, rng: np.random.Generator, *, tag_noise_m: float
) -> tuple[dict, Pose]:
    scene = make_scene(SceneConfig(n_frames=14, pixel_noise_px=0.0), rng=rng)
    tags = [
        c @ Pose.from_rotvec(rng.normal(0.0, tag_noise_m * 2.0, 3), rng.normal(0.0, tag_noise_m, 3))
        for c in scene.camera_T_target_true
    ]
    np.savez(
        tmp_path / "calib_samples.npz",
        arm_rotations=np.array([p.rotation for p in scene.base_T_flange]),
        arm_translations=np.array([p.translation for p in scene.base_T_flange])[:, :, None],
        tag_rotations=np.array([p.rotation for p in tags]),
        tag_translations=np.array([p.translation for p in tags])[:, :, None],
    )
    out = tmp_path / "set"
    assert cli_main.main(["import", "npz", str(tmp_path / "calib_samples.npz"), str(out)]) == 0
    cal = calibrate_prepared(prepare_dataset(load_dataset(out)))
    return calibration_document(cal, dataset=str(out)), scene.mount


def test_urdf_report_reproduces_the_seed_output_shape(
    tmp_path: Path, rng: np.random.Generator, capsys: pytest.CaptureFixture[str]
) -> None:
    document, truth = _npz_workflow(tmp_path, rng, tag_noise_m=0.0003)
    capsys.readouterr()
    text = urdf_report(document, optical_to_body=False)
    lines = text.splitlines()
    assert lines[0].startswith("flange_T_camera as URDF <origin> (flange -> camera optical frame")
    blocks = _blocks(text)
    for name in (*OPENCV_METHODS, "SHAH", "LI"):
        pose = _origin(blocks[name])  # a name line, then its tag
        assert_pose_close(pose, truth, rot_tol_rad=math.radians(0.3), trans_tol_m=3e-3)
    label = next(k for k in blocks if k.startswith("RESULT") or "(" in k)
    assert document["solver"] in label.lower()
    assert _origin(blocks[label]).is_close(
        Pose.from_matrix(document["flange_T_camera"]), rot_tol_rad=2e-6, trans_tol_m=2e-6
    )
    agreement = next(line for line in lines if line.startswith("agreement:"))
    assert re.match(
        r"agreement: the 7 methods agree within \d+\.\d\d mm and \d+\.\d{3} deg", agreement
    )
    assert not any(line.startswith("warning:") for line in lines)


def test_urdf_report_optical_to_body_and_disagreement_warning(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    document, _ = _npz_workflow(tmp_path, rng, tag_noise_m=0.0003)
    body = _blocks(urdf_report(document, optical_to_body=True))
    optical = _blocks(urdf_report(document, optical_to_body=False))
    for name in OPENCV_METHODS:
        assert _origin(body[name]).is_close(
            optical_to_body(_origin(optical[name])), rot_tol_rad=5e-6, trans_tol_m=2e-6
        )
    doctored = copy.deepcopy(document)
    moved = Pose.from_matrix(doctored["methods"]["PARK"]["flange_T_camera"]) @ Pose.from_rotvec(
        [0.0, 0.0, math.radians(1.0)], [0.01, 0.0, 0.0]
    )
    doctored["methods"]["PARK"]["flange_T_camera"] = pose_to_list(moved)
    warning = [
        line
        for line in urdf_report(doctored, optical_to_body=False).splitlines()
        if line.startswith("warning:")
    ]
    assert len(warning) == 1
    assert "more than 3 mm / 0.3 deg" in warning[0]


def test_urdf_report_hand_computed_body_frame_and_pose_only_label() -> None:
    # Optical axis along flange x, image x along -y: the body frame is aligned with the flange.
    optical = Pose(
        np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]), [0.1, 0.0, 0.05]
    )
    document = {
        "format": "handeye.result/1",
        "setup": "eye-in-hand",
        "solver": "bundle",
        "method": "TSAI",
        "flange_T_camera": pose_to_list(optical),
        "frames": [{"index": i, "kind": "pose", "used": True} for i in range(3)],
        "methods": {
            "TSAI": {"failed": False, "flange_T_camera": pose_to_list(optical)},
            "PARK": {"failed": True, "reason": "degenerate"},
        },
    }
    blocks = _blocks(urdf_report(document, optical_to_body=True))
    assert (
        blocks["TSAI"]
        == '<origin xyz="0.100000 0.000000 0.050000" rpy="0.000000 0.000000 0.000000" />'
    )
    assert blocks["PARK"] == "(failed: degenerate)"
    assert blocks["BUNDLE (pose-only refinement, from TSAI; the result)"].startswith("<origin")
    assert "only 1 method(s) produced a result" in urdf_report(document, optical_to_body=False)


def test_urdf_report_rejects_a_non_result() -> None:
    with pytest.raises(InvalidInputError, match=r"result: is a data set .*expected a result"):
        urdf_report({"format": "handeye.dataset/1"}, optical_to_body=False)
    with pytest.raises(InvalidInputError, match=r"result\.format: expected 'handeye\.result/1'"):
        urdf_report({"format": "other/1"}, optical_to_body=False)
