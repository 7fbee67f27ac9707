"""The one held-out loop: pose-only frames, the data set's priors and a stream's offset per fold.

`handeye evaluate` and `handeye verify` score exactly what `handeye solve` runs: every fold fit
carries the data set's priors and, for a robot stream, estimates the clock offset on its own
training frames. Each test here would pass with the old loop's behaviour only if the feature
were broken (no priors in the folds, zero offset, corner frames only).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from handeye.calibration import DEFAULT_OPTIONS
from handeye.calibration.prepare import PreparedFrames, prepare_dataset, prepare_frames
from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.data.priors import ParameterPrior
from handeye.geometry import Pose
from handeye.io.importers.streams import import_streams
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.validation.crossval import cross_validate
from handeye.validation.verify import verify_heldout
from helpers.streams_sim import make_streams, write_streams

POSE_NOISE_M = 5e-4
"""Tracker translation noise per axis on the pose-only frames."""


def _pose_only(seed: int, *, n: int = 12, bias_frame: int | None = None) -> PreparedFrames:
    """Pose-only frames of a noiseless arm; the tracker adds POSE_NOISE_M per axis."""
    rng = np.random.default_rng(seed)
    scene = make_scene(SceneConfig(n_frames=n, pixel_noise_px=0.0), rng=rng)
    poses = [
        Pose.from_rotvec(np.zeros(3), rng.normal(0.0, POSE_NOISE_M, 3)) @ c
        for c in scene.camera_T_target_true
    ]
    flange = list(scene.base_T_flange)
    if bias_frame is not None:  # a robot pose 5 mm off along base x
        flange[bias_frame] = Pose.from_rotvec(np.zeros(3), [0.005, 0.0, 0.0]) @ flange[bias_frame]
    return prepare_frames(
        setup=Setup.EYE_IN_HAND, target=None, camera=None, base_T_flange=flange, poses=poses
    )


def test_pose_only_crossval_scores_held_out_poses_at_the_tracker_noise() -> None:
    cv = cross_validate(_pose_only(31), folds=4)
    names = [s.name for s in cv.solvers]
    assert "hybrid" not in names  # it refines on corners
    assert "bundle-intrinsics" not in names
    assert cv.pnp_floor_rmse_px is None
    floor = math.sqrt(3.0) * POSE_NOISE_M  # RMS length of the tracker's own error
    for s in cv.solvers:
        assert s.heldout_rmse_px is None
        assert s.failed_folds == 0
        assert np.all(np.isfinite(s.per_frame_heldout_m)), s.name
    # The default: about the tracker's noise (a held-out frame's own error) plus what a fit of
    # 9 frames adds to it; 12 frames of 3 axes put the RMS within about 12 % of its mean.
    assert 0.6 * floor < cv.score("bundle").heldout_rmse_m < 1.6 * floor
    doc = cv.as_dict()
    assert doc["solvers"]["bundle"]["heldout_rmse_mm"] == pytest.approx(
        1000.0 * cv.score("bundle").heldout_rmse_m
    )
    assert doc["pnp_floor_rmse_px"] is None


def test_pose_only_crossval_points_at_the_frame_whose_robot_pose_is_off() -> None:
    clean = cross_validate(_pose_only(32), folds=4, candidates=("bundle",))
    biased = cross_validate(_pose_only(32, bias_frame=5), folds=4, candidates=("bundle",))
    per = np.array(biased.score("bundle").per_frame_heldout_m)
    # The 5 mm shows in its own held-out error (less what the fit absorbs of it elsewhere).
    assert int(np.argmax(per)) == 5
    assert per[5] > 0.003
    assert np.all(np.isfinite(per))
    assert per[5] > 3.0 * np.array(clean.score("bundle").per_frame_heldout_m)[5]


def test_crossval_and_verify_fit_every_fold_with_the_data_sets_priors() -> None:
    rng = np.random.default_rng(33)
    scene = make_scene(SceneConfig(n_frames=10, pixel_noise_px=0.3), rng=rng)
    from handeye.targets import Chessboard

    config = scene.config
    prepared = prepare_frames(
        setup=scene.setup,
        target=Chessboard((config.board_cols, config.board_rows), config.square_size_m),
        camera=scene.camera,
        base_T_flange=scene.base_T_flange,
        corners=scene.detections,
    )
    z = float(scene.mount.translation[2])
    wrong = ParameterPrior(parameter="flange_T_camera.translation_z", value=z + 0.004, std=1e-6)
    with_prior = dataclasses.replace(prepared, priors=(wrong,))
    # The target's size taken as exact: a free size would take up part of the 4 mm (a target
    # scale moves the mount along the optical axis) and blur what this test checks.
    exact = dataclasses.replace(
        DEFAULT_OPTIONS, bundle=dataclasses.replace(DEFAULT_OPTIONS.bundle, target_scale_std=0.0)
    )
    plain = cross_validate(prepared, folds=5, candidates=("bundle",), options=exact)
    forced = cross_validate(with_prior, folds=5, candidates=("bundle",), options=exact)
    # A mount forced 4 mm off in z predicts every held-out target millimetres off; without the
    # prior in the folds both runs would score the same sub-millimetre fit.
    assert plain.score("bundle").heldout_rmse_m < 5e-4
    assert forced.score("bundle").heldout_rmse_m > 2e-3
    assert (
        verify_heldout(with_prior, exact, folds=5).corner_rms_m
        > 2e-3
        > 4 * (verify_heldout(prepared, exact, folds=5).corner_rms_m)
    )


@pytest.fixture(scope="module")
def stream_sets(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same simulated streams (camera clock 40 ms ahead) imported with and without the offset."""
    work = tmp_path_factory.mktemp("streams")
    sim = make_streams(rng=np.random.default_rng(34), offset_s=0.04, duration_s=12.0)
    robot, camera = write_streams(sim, work / "src")
    camera_stream = "camera_T_target"
    import_streams(robot, camera, work / "plain", camera_stream=camera_stream)
    import_streams(
        robot, camera, work / "offset", camera_stream=camera_stream, estimate_time_offset=True
    )
    return work / "plain", work / "offset"


def test_crossval_of_a_stream_estimates_the_offset_inside_each_fold(
    stream_sets: tuple[Path, Path],
) -> None:
    plain_set, offset_set = stream_sets
    prepared = prepare_dataset(load_dataset(offset_set))
    assert prepared.time_offset is not None
    cv = cross_validate(prepared, folds=4, candidates=("PARK", "bundle"))
    bundle = cv.score("bundle")
    offsets = np.array(bundle.time_offsets_s)
    assert len(offsets) == 4
    # Each fold estimated its own offset from its training frames: four different values,
    # none the whole set's, all within the simulation's 1 ms accuracy of the truth.
    assert len(set(offsets.tolist())) == 4
    assert prepared.time_offset.seconds not in offsets.tolist()
    np.testing.assert_allclose(offsets, 0.04, atol=1e-3)
    # At the estimated offset the held-out poses are predicted about 3x better than at the
    # stored zero-offset poses (the flange moves about 0.1 m/s: 40 ms is about 4 mm).
    plain = cross_validate(
        prepare_dataset(load_dataset(plain_set)), folds=4, candidates=("bundle",)
    )
    assert plain.score("bundle").time_offsets_s == ()
    assert bundle.heldout_rmse_m < 0.5 * plain.score("bundle").heldout_rmse_m
    ratio = bundle.heldout_rmse_m / cv.score("PARK").heldout_rmse_m
    assert ratio < 1.2  # the closed form at the same offset does not beat the default by much


def test_verify_of_a_stream_predicts_at_each_folds_offset(stream_sets: tuple[Path, Path]) -> None:
    plain_set, offset_set = stream_sets
    aligned = verify_heldout(prepare_dataset(load_dataset(offset_set)), folds=4, processes=2)
    stored = verify_heldout(prepare_dataset(load_dataset(plain_set)), folds=4)
    assert aligned.failed_folds == ()
    assert aligned.rmse_px is None  # pose-only frames
    assert aligned.corner_rms_m < 0.5 * stored.corner_rms_m


def test_evaluate_and_verify_fit_every_fold_with_the_priors_options_and_offset_solve_uses(
    stream_sets: tuple[Path, Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Through the CLI, on one data set with a prior and a robot stream (in-process folds)."""
    import json
    import shutil

    import handeye.validation.folds as folds
    from handeye.cli.main import main

    folder = tmp_path / "with-prior"
    shutil.copytree(stream_sets[1], folder)
    doc = json.loads((folder / "dataset.json").read_text())
    prior = {"parameter": "flange_T_camera.translation_x", "value_m": 0.03, "std_m": 0.001}
    doc["priors"] = [prior]
    (folder / "dataset.json").write_text(json.dumps(doc))
    seen: list[tuple[PreparedFrames, object]] = []
    real = folds.fit_prepared

    def spy(prepared: PreparedFrames, options: object) -> object:
        seen.append((prepared, options))
        return real(prepared, options)  # type: ignore[arg-type]

    monkeypatch.setattr(folds, "fit_prepared", spy)
    whole = prepare_dataset(load_dataset(folder))
    assert whole.time_offset is not None
    flags = ["--workers", "1", "--robot-noise-mm", "0.05"]
    assert main(["-q", "evaluate", str(folder), "--folds", "3", "--solvers", "bundle", *flags]) == 0
    capsys.readouterr()
    result = tmp_path / "result.json"
    assert main(["-q", "solve", str(folder), "--out", str(result), *flags[2:]]) == 0
    capsys.readouterr()
    n_evaluate = len(seen)
    code = main(["-q", "verify", str(result), str(folder), "--folds", "3", "--workers", "1"])
    assert code in (0, 3)  # the verdict is judged elsewhere; here: what the folds were given
    assert n_evaluate == 3
    assert len(seen) == 6
    for prepared, options in seen:
        assert [p.parameter for p in prepared.priors] == ["flange_T_camera.translation_x"]
        assert prepared.alignment is not None
        offset = prepared.time_offset
        assert offset is not None
        assert offset.seconds != whole.time_offset.seconds  # estimated on the training frames
        assert abs(offset.seconds - 0.04) < 1e-3
        assert prepared.n_used < whole.n_used
        assert options.bundle.robot_trans_noise_m == pytest.approx(5e-5)  # type: ignore[attr-defined]
