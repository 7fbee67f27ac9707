"""K-fold cross-validation through the calibration path (`handeye.validation.crossval`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from handeye.calibration import CalibrationOptions, Solver
from handeye.calibration.prepare import PreparedFrames, prepare_frames
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.solvers.bundle import BundleOptions
from handeye.targets import Chessboard
from handeye.validation.crossval import CANDIDATES, FORMAT_TAG, candidate_options, cross_validate
from handeye.validation.folds import fold_assignment


def _prepared(scene: SyntheticScene, n: int | None = None) -> PreparedFrames:
    n = len(scene.base_T_flange) if n is None else n
    config = scene.config
    return prepare_frames(
        setup=scene.setup,
        target=Chessboard((config.board_cols, config.board_rows), config.square_size_m),
        camera=scene.camera,
        base_T_flange=scene.base_T_flange[:n],
        corners=scene.detections[:n],
    )


def test_crossval_scores_every_solver_and_bundle_predicts_best_with_robot_noise() -> None:
    scene = make_scene(
        SceneConfig(
            n_frames=20, pixel_noise_px=0.3, robot_trans_noise_m=2e-4, robot_rot_noise_rad=3e-4
        ),
        rng=np.random.default_rng(2),
    )
    cv = cross_validate(_prepared(scene), folds=4)
    assert [s.name for s in cv.solvers] == list(CANDIDATES)
    assert cv.default == "bundle"
    assert cv.folds == 4
    assert cv.n_frames == 20
    assert all(s.failed_folds == 0 for s in cv.solvers)
    assert 0.25 < cv.pnp_floor_rmse_px < 0.35
    best_classic = min(cv.score(m).heldout_rmse_px for m in ("TSAI", "PARK", "HORAUD", "SHAH"))
    assert cv.score("bundle").heldout_rmse_px <= 1.02 * best_classic
    assert all(s.heldout_rmse_px > cv.pnp_floor_rmse_px for s in cv.solvers)
    doc = cv.as_dict()
    assert doc["format"] == FORMAT_TAG
    assert set(doc["solvers"]) == set(CANDIDATES)
    assert doc["default"] == "bundle"
    assert doc["frame_indices"] == list(range(20))
    assert doc["solvers"]["bundle"]["heldout_rmse_px"] == cv.score("bundle").heldout_rmse_px
    json.dumps(doc)


def test_crossval_leave_one_out_and_subsets_of_solvers() -> None:
    scene = make_scene(
        SceneConfig(setup=Setup.EYE_TO_HAND, n_frames=6, pixel_noise_px=0.2),
        rng=np.random.default_rng(3),
    )
    done: list[tuple[int, int]] = []
    cv = cross_validate(
        _prepared(scene),
        folds=None,
        candidates=("PARK", "hybrid"),
        progress=lambda d, t: done.append((d, t)),
    )
    assert cv.folds == 6
    assert [s.name for s in cv.solvers] == ["PARK", "hybrid"]
    assert done[-1] == (12, 12)
    assert len(cv.score("hybrid").per_frame_heldout_rmse_px) == 6
    assert cv.score("hybrid").heldout_rmse_px < cv.score("PARK").heldout_rmse_px
    with pytest.raises(InvalidInputError, match="expected one of"):
        cv.score("bundle")


def test_crossval_in_worker_processes_scores_exactly_as_in_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import handeye.validation.folds as evaluation

    scene = make_scene(
        SceneConfig(n_frames=8, pixel_noise_px=0.3, robot_trans_noise_m=2e-4),
        rng=np.random.default_rng(6),
    )
    prepared = _prepared(scene)
    in_this_process: list[int] = []
    real = evaluation.fit_fold

    def counted(*args: object) -> object:
        in_this_process.append(1)
        return real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(evaluation, "fit_fold", counted)
    docs = []
    fits_here = []
    for workers in (1, 2):
        in_this_process.clear()
        done: list[tuple[int, int]] = []
        cv = cross_validate(
            prepared,
            folds=4,
            candidates=("PARK", "bundle"),
            progress=lambda d, t, done=done: done.append((d, t)),
            processes=workers,
        )
        assert done[-1] == (8, 8)
        assert [d for d, _ in done] == list(range(1, 9))
        docs.append(cv.as_dict())
        fits_here.append(len(in_this_process))
    assert fits_here == [8, 0]  # two processes: no fit ran in this one
    assert docs[0] == docs[1]
    assert np.isfinite(docs[0]["solvers"]["bundle"]["heldout_rmse_px"])


def test_crossval_input_errors() -> None:
    scene = make_scene(SceneConfig(n_frames=5), rng=np.random.default_rng(4))
    with pytest.raises(InvalidInputError, match="candidate"):
        cross_validate(_prepared(scene), candidates=("magic",))
    with pytest.raises(InvalidInputError, match="training frames"):
        cross_validate(_prepared(scene, 4), folds=2)
    with pytest.raises(InvalidInputError, match=">= 3 frames"):
        cross_validate(_prepared(scene, 2), folds=2)


def test_crossval_bundle_candidate_is_what_solve_runs() -> None:
    base = CalibrationOptions(method="PARK", bundle=BundleOptions(pixel_noise_px=0.5))
    assert candidate_options("bundle", base) == base
    assert candidate_options("bundle-intrinsics", base).bundle.refine_intrinsics
    assert candidate_options("shah").solver is Solver.ROBOT_WORLD
    assert candidate_options("TSAI").solver is Solver.OPENCV
    assert candidate_options("hybrid", base).method is None


def test_crossval_fits_folds_through_the_calibration_path(monkeypatch: pytest.MonkeyPatch) -> None:
    import handeye.validation.folds as evaluation

    seen: list[tuple[int, CalibrationOptions]] = []
    real = evaluation.fit_prepared

    def spy(prepared: object, options: CalibrationOptions) -> object:
        seen.append((prepared.n_used, options))  # type: ignore[attr-defined]
        return real(prepared, options)  # type: ignore[arg-type]

    monkeypatch.setattr(evaluation, "fit_prepared", spy)
    scene = make_scene(SceneConfig(n_frames=6, pixel_noise_px=0.2), rng=np.random.default_rng(5))
    # One process (the default): the spy sees the fits.
    options = CalibrationOptions(bundle=BundleOptions(robot_trans_noise_m=1e-4))
    cross_validate(_prepared(scene), folds=3, candidates=("bundle",), options=options)
    assert [n for n, _ in seen] == [4, 4, 4]
    assert all(o == options for _, o in seen)


def test_crossval_fold_assignment_interleaves() -> None:
    np.testing.assert_array_equal(fold_assignment(7, 3), [0, 1, 2, 0, 1, 2, 0])
    np.testing.assert_array_equal(fold_assignment(4, 4), [0, 1, 2, 3])
    with pytest.raises(InvalidInputError, match="folds"):
        fold_assignment(4, 5)
    with pytest.raises(InvalidInputError, match="folds"):
        fold_assignment(4, 1)
