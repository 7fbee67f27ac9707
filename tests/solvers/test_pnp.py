"""PnP candidates (planar two-fold ambiguity), branch resolution, symmetric-board flips."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import DegenerateMotionError, InvalidInputError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, board_points, make_scene
from handeye.solvers import (
    PnPCandidates,
    pnp_candidates,
    resolve_pnp,
    resolve_symmetric_flips,
)
from handeye.targets.base import Detection
from helpers import assert_pose_close

CAMERA = CameraModel.from_focal(1280, 1024, 1000.0, 1000.0, 640.0, 512.0)

FAR_SCENE = {  # small board far away: most views ambiguous, some with the wrong branch best
    "pixel_noise_px": 1.0,
    "distance_range_m": (1.5, 2.5),
    "tilt_max_rad": float(np.deg2rad(30.0)),
    "board_cols": 8,
    "board_rows": 6,
    "square_size_m": 0.03,
    "roll_max_rad": float(np.pi),
}


def _view(tilt_rad: float, distance_m: float, points: np.ndarray) -> Pose:
    """camera_T_target looking at the board centre, tilted about the board x axis."""
    rotation = Pose.from_rotvec([tilt_rad, 0.0, 0.0], np.zeros(3)).rotation
    return Pose(rotation, -rotation @ points.mean(axis=0) + np.array([0.0, 0.0, distance_m]))


def _truth_branch(candidates: PnPCandidates, truth: Pose) -> int:
    return int(np.argmin([p.rotation_angle_to(truth) for p in candidates.candidates]))


# ---- pnp_candidates ------------------------------------------------------------------------


def test_pnp_candidates_noise_free_recovers_pose() -> None:
    points = board_points(9, 6, 0.03)
    truth = _view(np.deg2rad(30.0), 0.6, points)
    det = Detection(np.arange(len(points)), CAMERA.project_target(truth, points), points)
    result = pnp_candidates(CAMERA, det)
    assert_pose_close(result.best, truth, rot_tol_rad=1e-8, trans_tol_m=1e-8)
    assert result.rms_px[0] < 1e-6
    assert result.ambiguous is False
    assert list(result.rms_px) == sorted(result.rms_px)


def test_pnp_candidates_fronto_parallel_view_has_two_ambiguous_branches() -> None:
    points = board_points(8, 6, 0.02)
    truth = _view(np.deg2rad(10.0), 1.5, points)  # 10° off fronto-parallel, 1.5 m away
    rng = np.random.default_rng(11)
    pixels = CAMERA.project_target(truth, points) + rng.normal(0.0, 0.5, (len(points), 2))
    result = pnp_candidates(CAMERA, Detection(np.arange(len(points)), pixels, points))
    assert len(result.candidates) == 2
    assert result.ambiguous is True
    assert result.rms_px[1] < 1.5 * result.rms_px[0]
    angles = sorted(p.rotation_angle_to(truth) for p in result.candidates)
    assert angles[0] < np.deg2rad(4.0)  # one branch is the truth (up to noise) ...
    assert angles[1] > np.deg2rad(12.0)  # ... the other its mirror image (about 2 x tilt)
    separation = result.candidates[0].rotation_angle_to(result.candidates[1])
    assert separation > np.deg2rad(12.0)


def test_pnp_candidates_needs_four_corners() -> None:
    points = board_points(3, 1, 0.03)
    det = Detection(np.arange(3), np.zeros((3, 2)) + 100.0, points)
    with pytest.raises(InvalidInputError, match="expected >= 4 corners for PnP, got 3"):
        pnp_candidates(CAMERA, det)


def test_pnp_candidates_value_validation() -> None:
    with pytest.raises(InvalidInputError, match="expected >= 1 candidate"):
        PnPCandidates(candidates=(), rms_px=(), ambiguous=False)
    with pytest.raises(InvalidInputError, match="got 1 candidates and 2 RMS values"):
        PnPCandidates(candidates=(Pose.identity(),), rms_px=(0.1, 0.2), ambiguous=False)


# ---- resolve_pnp ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_resolve_pnp_corrects_wrong_best_branch(seed: int) -> None:
    scene = make_scene(SceneConfig(**FAR_SCENE), rng=np.random.default_rng(seed))  # type: ignore[arg-type]
    cands = [pnp_candidates(scene.camera, d) for d in scene.detections]
    truth = [_truth_branch(c, t) for c, t in zip(cands, scene.camera_T_target_true, strict=True)]
    wrong_best = tuple(i for i, b in enumerate(truth) if b != 0)
    assert wrong_best, "scene should contain a view whose best-reprojection branch is wrong"
    res = resolve_pnp(Setup.EYE_IN_HAND, scene.base_T_flange, cands)
    assert res.branch == tuple(truth)
    assert res.branch_corrections == wrong_best
    assert set(res.ambiguous) >= set(wrong_best)
    for i, pose in enumerate(res.camera_T_target):
        assert pose is cands[i].candidates[res.branch[i]]


@pytest.mark.parametrize("setup", list(Setup))
def test_resolve_pnp_repairs_swapped_branches(setup: Setup) -> None:
    config = dataclasses.replace(SceneConfig(**FAR_SCENE), setup=setup, pixel_noise_px=0.3)  # type: ignore[arg-type]
    scene = make_scene(config, rng=np.random.default_rng(21))
    cands = [pnp_candidates(scene.camera, d) for d in scene.detections]
    # Put the wrong branch first in three two-branch views, as a bad reprojection tie would.
    two = [i for i, c in enumerate(cands) if len(c.candidates) == 2][:3]
    assert len(two) == 3
    for i in two:
        c = cands[i]
        good = _truth_branch(c, scene.camera_T_target_true[i])
        order = (1 - good, good)
        cands[i] = PnPCandidates(
            candidates=tuple(c.candidates[k] for k in order),
            rms_px=tuple(c.rms_px[k] for k in order),
            ambiguous=True,
        )
    res = resolve_pnp(setup, scene.base_T_flange, cands)
    assert set(two) <= set(res.branch_corrections)
    for i in range(len(cands)):
        assert res.branch[i] == _truth_branch(cands[i], scene.camera_T_target_true[i])


def test_resolve_pnp_validates_lengths() -> None:
    scene = make_scene(SceneConfig(n_frames=4), rng=np.random.default_rng(0))
    cands = [pnp_candidates(scene.camera, d) for d in scene.detections]
    with pytest.raises(InvalidInputError, match="expected equal lengths, got 3 and 4"):
        resolve_pnp(Setup.EYE_IN_HAND, scene.base_T_flange[:3], cands)
    with pytest.raises(DegenerateMotionError, match="got 2") as info:
        resolve_pnp(Setup.EYE_IN_HAND, scene.base_T_flange[:2], cands[:2])
    assert info.value.n_pairs == 1


# ---- symmetric-board flips -----------------------------------------------------------------


class _Board:
    """Minimal symmetric-target stand-in (renumbers k -> n-1-k like Chessboard.flip_detection)."""

    def __init__(self, cols: int, rows: int, square_m: float) -> None:
        self.cols, self.rows = cols, rows
        self.points = board_points(cols, rows, square_m)

    @property
    def symmetric(self) -> bool:
        return self.cols % 2 == self.rows % 2

    def flip_detection(self, detection: Detection) -> Detection:
        ids = self.cols * self.rows - 1 - np.asarray(detection.ids)
        return Detection(ids, detection.pixels, self.points[ids])


def _flipped_scene(setup: Setup, board: object, seed: int = 4):
    scene = make_scene(
        SceneConfig(setup=setup, board_cols=8, board_rows=6, pixel_noise_px=0.5),
        rng=np.random.default_rng(seed),
    )
    dets = list(scene.detections)
    for i in (3, 11):
        dets[i] = board.flip_detection(dets[i])  # type: ignore[attr-defined]
    return scene, dets


@pytest.mark.parametrize("setup", list(Setup))
def test_resolve_symmetric_flips_renumbers_flipped_frames(setup: Setup) -> None:
    board = _Board(8, 6, 0.03)
    scene, dets = _flipped_scene(setup, board)
    # The flipped frames' target pose is turned by 180° about the board-centre normal.
    flipped_pose = pnp_candidates(scene.camera, dets[3]).best
    turn = scene.camera_T_target_true[3].inverse() @ flipped_pose
    assert abs(turn.rotation_angle_to(Pose.identity()) - np.pi) < np.deg2rad(1.0)
    res = resolve_symmetric_flips(setup, scene.base_T_flange, scene.camera, dets, target=board)
    assert res.flipped_indices == (3, 11)
    assert res.rejected == ()
    for got, truth in zip(res.detections, scene.detections, strict=True):
        order = np.argsort(got.ids)
        np.testing.assert_array_equal(got.ids[order], truth.ids)
        np.testing.assert_allclose(got.pixels[order], truth.pixels)
        np.testing.assert_allclose(got.object_points[order], truth.object_points)


def test_resolve_symmetric_flips_with_chessboard_target() -> None:
    chessboard = pytest.importorskip("handeye.targets.chessboard")
    board = chessboard.Chessboard(inner_corners=(8, 6), square_size_m=0.03)
    assert board.symmetric
    scene, dets = _flipped_scene(Setup.EYE_IN_HAND, board, seed=9)
    res = resolve_symmetric_flips(
        Setup.EYE_IN_HAND, scene.base_T_flange, scene.camera, dets, target=board
    )
    assert res.flipped_indices == (3, 11)


def test_resolve_symmetric_flips_rejects_inconsistent_frame() -> None:
    board = _Board(8, 6, 0.03)
    scene, dets = _flipped_scene(Setup.EYE_IN_HAND, board)
    flanges = list(scene.base_T_flange)
    flanges[7] = flanges[7] @ Pose.from_rotvec([0.0, 0.9, 0.0], [0.0, 0.0, 0.0])  # bad robot pose
    res = resolve_symmetric_flips(Setup.EYE_IN_HAND, flanges, scene.camera, dets, target=board)
    assert res.rejected_indices == (7,)
    assert "frame 7: target pose under either corner numbering" in res.rejected[0].reason
    assert res.flipped_indices == (3, 11)


def test_resolve_symmetric_flips_leaves_asymmetric_targets_alone() -> None:
    board = _Board(9, 6, 0.03)
    scene = make_scene(SceneConfig(), rng=np.random.default_rng(0))
    res = resolve_symmetric_flips(
        Setup.EYE_IN_HAND, scene.base_T_flange, scene.camera, scene.detections, target=board
    )
    assert res.flipped_indices == ()
    assert res.detections == scene.detections
