"""Verification: held-out and new-pose predictions, and the symptoms that name a cause."""

from __future__ import annotations

import json
import re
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


Z_BOUND = 3.3
"""A measured number against its independent reference: within 3.3 of its standard errors
(two-sided 0.1 %)."""


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.\d+", text)]


def _symptom(verification: object, name: str) -> object:
    return next(s for s in verification.symptoms if s.name == name)  # type: ignore[attr-defined]


def _errors_m(verification: object) -> np.ndarray:
    return np.array([f.error_m for f in verification.frames])  # type: ignore[attr-defined]


def test_verify_result_names_a_tcp_offset() -> None:
    scene = _scene()
    tcp = np.array([0.004, 0.0, 0.0])  # 4 mm TCP shift
    moved = [g @ Pose.from_rotvec(np.zeros(3), tcp) for g in scene.base_T_flange]
    v = verify_result(
        _prepared(scene, moved),
        mount=scene.mount,
        target_pose=scene.target_pose,
        camera=scene.camera,
    )
    # The flange moved by o puts the camera at flange @ o @ mount: the predicted target origin
    # moves by -R_mount^T o in the camera frame, the same in every frame.
    expected_mm = -1000.0 * scene.mount.rotation.T @ tcp
    offset_row = _symptom(v, "offset")
    assert offset_row.seen  # type: ignore[attr-defined]
    assert "TCP" in offset_row.cause  # type: ignore[attr-defined]
    errors = _errors_m(v)
    se_mm = 1000.0 * errors.std(axis=0, ddof=1) / np.sqrt(len(errors))
    shown_mm = np.array(_numbers(offset_row.measured)[:3])  # type: ignore[attr-defined]
    assert np.all(np.abs(shown_mm - expected_mm) <= Z_BOUND * se_mm + 0.005), (
        shown_mm,
        expected_mm,
        se_mm,
    )
    assert v.corner_rms_m == pytest.approx(0.004, rel=0.2)
    # Not a scale, a workspace trend or a drift, and not noise. (The offset moves every corner
    # along the camera's x axis, u 7.4 px against v 0.3 px, so 'rows' is seen too.)
    assert not _seen(v) & {"scale", "workspace", "drift", "noise"}, _seen(v)


def test_verify_result_names_a_scale_error() -> None:
    scene = _scene()
    scaled = [Pose(g.rotation, g.translation * 1.03) for g in scene.base_T_flange]
    v = verify_result(
        _prepared(scene, scaled),
        mount=scene.mount,
        target_pose=scene.target_pose,
        camera=scene.camera,
    )
    row = _symptom(v, "scale")
    assert row.seen  # type: ignore[attr-defined]
    # Robot translations 3 % long (about the base origin) do not scale the camera-target
    # distance by 1.03: the factor each frame sees follows from the geometry, computed here from
    # the reported poses, the true mount and target and the true camera-target distance.
    predicted = [((g @ scene.mount).inverse() @ scene.target_pose).translation for g in scaled]
    expected = np.mean(
        [
            np.linalg.norm(p) / np.linalg.norm(c.translation)
            for p, c in zip(predicted, scene.camera_T_target_true, strict=True)
        ]
    )
    mean, se = _numbers(row.measured)  # type: ignore[attr-defined]
    assert abs(mean - expected) <= Z_BOUND * se + 1e-4, (mean, se, expected)
    # Nothing trends over the workspace or the capture order, and it is not noise. (The longer
    # translations move every camera the same way, so 'offset' is seen too, and 'rows'.)
    assert not _seen(v) & {"workspace", "drift", "noise"}, _seen(v)


def test_verify_result_names_drift() -> None:
    scene = _scene(n=20)
    step = np.array([0.0002, -0.0001, 0.0])  # the flange creeps 0.22 mm per frame
    drifting = [
        g @ Pose.from_rotvec([0.0, 0.0, 0.0], step * k) for k, g in enumerate(scene.base_T_flange)
    ]
    v = verify_result(
        _prepared(scene, drifting),
        mount=scene.mount,
        target_pose=scene.target_pose,
        camera=scene.camera,
    )
    assert _symptom(v, "drift").seen  # type: ignore[attr-defined]
    # The errors grow by -R_mount^T step per frame (camera frame): the least-squares slope of
    # the errors over the frame index is that, within its standard error.
    errors = _errors_m(v)
    k = np.array([f.index for f in v.frames], dtype=float)
    design = np.stack([np.ones_like(k), k], axis=1)
    coef, *_ = np.linalg.lstsq(design, errors, rcond=None)
    residual = errors - design @ coef
    se_slope = np.sqrt((residual**2).sum(axis=0) / (len(k) - 2) / ((k - k.mean()) ** 2).sum())
    expected = -scene.mount.rotation.T @ step
    assert np.all(np.abs(coef[1] - expected) <= Z_BOUND * se_slope), (coef[1], expected, se_slope)
    # Not a scale, a workspace trend or noise, and the pixels are not row-bound. (The mean of
    # a drift is not zero, so 'offset' is seen too.)
    assert not _seen(v) & {"scale", "workspace", "rows", "noise"}, _seen(v)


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
