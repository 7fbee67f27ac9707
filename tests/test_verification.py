"""Verification: held-out and new-pose predictions, and the symptoms that name a cause."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handeye.calibration import calibrate_prepared
from handeye.calibration.prepare import PreparedFrames, prepare_frames
from handeye.cli.main import main as cli_main
from handeye.data import Dataset, Frame, save_dataset
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.targets import Chessboard
from handeye.validation.verify import verify_heldout, verify_result

BOARD = Chessboard((9, 6), 0.03)


def _scene(seed: int = 3, n: int = 16) -> SyntheticScene:
    return make_scene(
        SceneConfig(n_frames=n, pixel_noise_px=0.2, robot_trans_noise_m=5e-5),
        rng=np.random.default_rng(seed),
    )


def _prepared(scene: SyntheticScene, base_T_flange: list[Pose] | None = None) -> PreparedFrames:
    return prepare_frames(
        setup=scene.setup,
        target=BOARD,
        camera=scene.camera,
        base_T_flange=base_T_flange or list(scene.base_T_flange),
        corners=scene.detections,
    )


def _seen(verification: object) -> set[str]:
    return {s.name for s in verification.symptoms if s.seen}  # type: ignore[attr-defined]


def test_verify_result_on_clean_frames_sees_nothing_wrong() -> None:
    scene = _scene()
    v = verify_result(
        _prepared(scene), mount=scene.mount, target_pose=scene.target_pose, camera=scene.camera
    )
    assert not v.heldout
    assert len(v.frames) == 16
    assert v.rmse_px < 1.0
    assert v.corner_rms_m < 1e-3
    assert _seen(v) <= {"noise"}


def test_verify_result_names_a_tcp_offset() -> None:
    scene = _scene()
    offset = Pose.from_rotvec(np.zeros(3), [0.004, 0.0, 0.0])  # 4 mm TCP shift
    moved = [g @ offset for g in scene.base_T_flange]
    v = verify_result(
        _prepared(scene, moved),
        mount=scene.mount,
        target_pose=scene.target_pose,
        camera=scene.camera,
    )
    assert "offset" in _seen(v)
    offset_row = next(s for s in v.symptoms if s.name == "offset")
    assert "TCP" in offset_row.cause
    assert v.corner_rms_m == pytest.approx(0.004, rel=0.2)


def test_verify_result_names_a_scale_error() -> None:
    scene = _scene()
    scaled = [Pose(g.rotation, g.translation * 1.03) for g in scene.base_T_flange]
    v = verify_result(
        _prepared(scene, scaled),
        mount=scene.mount,
        target_pose=scene.target_pose,
        camera=scene.camera,
    )
    assert "scale" in _seen(v)


def test_verify_result_names_drift() -> None:
    scene = _scene(n=20)
    drifting = [
        g @ Pose.from_rotvec([0.0, 0.0, 0.0], [0.0002 * k, -0.0001 * k, 0.0])
        for k, g in enumerate(scene.base_T_flange)
    ]
    v = verify_result(
        _prepared(scene, drifting),
        mount=scene.mount,
        target_pose=scene.target_pose,
        camera=scene.camera,
    )
    assert "drift" in _seen(v)


def test_verify_heldout_predicts_every_frame_from_the_others() -> None:
    scene = _scene()
    prepared = _prepared(scene)
    v = verify_heldout(prepared, folds=4)
    assert v.heldout
    assert v.folds == 4
    assert [f.index for f in v.frames] == list(range(16))
    full = calibrate_prepared(prepared)
    assert v.rmse_px > full.reprojection_rmse_px  # held out is harder than fitted
    assert "noise" in _seen(v)


def test_cli_verify_held_out_and_on_new_poses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = _scene()
    frames = tuple(
        Frame(base_T_flange=g, corners=d)
        for g, d in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    save_dataset(
        Dataset(setup="eye-in-hand", target=BOARD, camera=scene.camera, frames=frames),
        tmp_path / "set",
    )
    assert (
        cli_main(["solve", str(tmp_path / "set"), "--out", str(tmp_path / "r.json"), "--json"]) == 0
    )
    capsys.readouterr()
    assert (
        cli_main(["verify", str(tmp_path / "r.json"), str(tmp_path / "set"), "--folds", "4"]) == 0
    )
    out = capsys.readouterr().out
    assert out.startswith("16 frames, held-out: 4 folds, each predicted from a fit of the others")
    assert "symptoms ([x] seen" in out
    other = _scene(seed=9)
    moved = tuple(
        Frame(base_T_flange=g @ Pose.from_rotvec(np.zeros(3), [0.0, 0.005, 0.0]), corners=d)
        for g, d in zip(other.base_T_flange, other.detections, strict=True)
    )
    save_dataset(
        Dataset(setup="eye-in-hand", target=BOARD, camera=other.camera, frames=moved),
        tmp_path / "new",
    )
    # Another cell's frames (another mount, the flange 5 mm off): the verdict FAILs (exit 3).
    assert cli_main(["verify", str(tmp_path / "r.json"), str(tmp_path / "new"), "--json"]) == 3
    doc = json.loads(capsys.readouterr().out)
    assert doc["verdict"]["level"] == "FAIL"
    assert doc["format"] == "handeye.verification/1"
    assert doc["heldout"] is False
    assert len(doc["frames"]) == 16
    assert {"name", "symptom", "measured", "seen", "cause", "action"} <= set(doc["symptoms"][0])
    swapped = Dataset(setup="eye-to-hand", target=BOARD, camera=other.camera, frames=moved)
    save_dataset(swapped, tmp_path / "swapped")
    assert cli_main(["verify", str(tmp_path / "r.json"), str(tmp_path / "swapped")]) != 0
    err = capsys.readouterr().err
    assert "dataset: setup: expected eye-in-hand (as the result was solved), got eye-to-hand" in err


def test_cli_verify_default_folds_match_the_library() -> None:
    from handeye.cli import verify as cli_verify
    from handeye.validation.verify import DEFAULT_FOLDS

    assert cli_verify.DEFAULT_FOLDS == DEFAULT_FOLDS
