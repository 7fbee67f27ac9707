"""`verify`'s verdict: are the predicted frames' errors the size the result's own fit makes expect?

New poses of the same cell must pass, the same frames with the mount moved 3 mm, or another
cell's frames, must FAIL (exit 3 on the command line). The scenes use seeds no other test uses.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handeye.calibration import calibrate_prepared
from handeye.calibration.prepare import PreparedFrames, prepare_frames, subset
from handeye.choices import Setup
from handeye.cli.main import main
from handeye.data import Dataset, Frame, save_dataset
from handeye.findings import Level
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.targets import Chessboard
from handeye.validation.verify import judge, verify_result


def _scene(seed: int, n: int, setup: Setup) -> SyntheticScene:
    config = SceneConfig(
        setup=setup, n_frames=n, pixel_noise_px=0.3, robot_trans_noise_m=2e-4,
        robot_rot_noise_rad=3e-4,
    )  # fmt: skip
    return make_scene(config, rng=np.random.default_rng(seed))


def _prepared(scene: SyntheticScene) -> PreparedFrames:
    c = scene.config
    return prepare_frames(
        setup=scene.setup,
        target=Chessboard((c.board_cols, c.board_rows), c.square_size_m),
        camera=scene.camera,
        base_T_flange=scene.base_T_flange,
        corners=scene.detections,
    )


@pytest.mark.parametrize("seed", range(7301, 7307))
def test_verdict_passes_new_poses_of_the_cell_and_fails_a_moved_mount(seed: int) -> None:
    setup = Setup.EYE_IN_HAND if seed % 2 else Setup.EYE_TO_HAND
    frames = _prepared(_scene(seed, 28, setup))
    fitted, new = subset(frames, range(14)), subset(frames, range(14, 28))
    cal = calibrate_prepared(fitted)
    residuals = {
        "fitted_translation_m": cal.residuals.translation_m,
        "fitted_rotation_rad": cal.residuals.rotation_rad,
    }

    def verdict(mount: Pose) -> Level:
        v = verify_result(new, mount=mount, target_pose=cal.target_pose, camera=frames.camera)
        return judge(v, **residuals).level

    # New poses of the same cell: the errors are the fit's own size (p >= 0.01).
    assert verdict(cal.mount) is Level.GOOD
    # The mount moved 3 mm along its x axis after the calibration: more than 10x the error
    # the fit's noise explains on these scenes, so the test rejects the hypothesis hard.
    moved = cal.mount @ Pose.from_rotvec(np.zeros(3), [0.003, 0.0, 0.0])
    assert verdict(moved) is Level.FAIL


def _save(scene: SyntheticScene, folder: Path) -> Path:
    c = scene.config
    frames = tuple(
        Frame(base_T_flange=g, corners=d)
        for g, d in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    board = Chessboard((c.board_cols, c.board_rows), c.square_size_m)
    save_dataset(
        Dataset(setup=scene.setup.value, target=board, camera=scene.camera, frames=frames), folder
    )
    return folder


def test_verify_of_one_cells_result_on_another_cells_data_fails_with_exit_3(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    own = _save(_scene(7311, 14, Setup.EYE_IN_HAND), tmp_path / "cell-a")
    other = _save(_scene(7312, 14, Setup.EYE_IN_HAND), tmp_path / "cell-b")
    result = tmp_path / "a.json"
    assert main(["-q", "solve", str(own), "--out", str(result)]) == 0
    capsys.readouterr()
    assert main(["verify", str(result), str(other), "--json"]) == 3
    doc = json.loads(capsys.readouterr().out)
    assert doc["verdict"]["level"] == "FAIL"
    assert doc["verdict"]["text"].startswith("FAIL: the result does not predict these frames")
    assert doc["verdict"]["p_value"] < 1e-4
    # Its own data set, each fold predicted from the others: the fit's own error size.
    assert main(["verify", str(result), str(own)]) == 0
    out = capsys.readouterr().out
    assert "\nverdict: GOOD: target errors" in out
