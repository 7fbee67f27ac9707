"""Next-best-pose planning on the predicted mount covariance."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.planning import (
    DEFAULT_NOISE,
    NbvCriterion,
    ViewGeometry,
    WorkspaceBounds,
    plan_next_best_poses,
    predicted_mount_covariance,
    sample_pose_set,
    view_information,
)
from handeye.planning.nbv import sigmas
from handeye.quality.covariance import MountCovariance, fisher_information
from handeye.sim import make_sim_scene, sample_views
from handeye.solvers.bundle import NoiseLevels

CAMERA = CameraModel.from_focal(1280, 720, 900.0, 900.0, 639.5, 359.5, dist=[-0.05, 0.01, 0, 0, 0])
CORNERS = np.array([[x * 0.03, y * 0.03, 0.0] for y in range(6) for x in range(9)])
CENTRE = CORNERS.mean(axis=0)
LOOK_AT = np.array([0.5, 0.0, 0.0])
# Target flat on the table (z into the table), centred on the look-at point.
TABLE_TARGET = Pose(np.diag([1.0, -1.0, -1.0]), LOOK_AT - np.diag([1.0, -1.0, -1.0]) @ CENTRE)
MOUNT = Pose.from_rotvec([0.02, -0.03, 0.05], [0.01, 0.05, 0.03])


def _geometry(setup: Setup = Setup.EYE_IN_HAND) -> ViewGeometry:
    if setup is Setup.EYE_IN_HAND:
        return ViewGeometry(
            setup=setup, camera=CAMERA, object_points=CORNERS, mount=MOUNT, target_pose=TABLE_TARGET
        )
    tripod = Pose(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]), [-0.2, 0.0, 0.4])
    held = Pose(np.diag([1.0, -1.0, -1.0]), [-0.12, 0.08, 0.02])
    return ViewGeometry(
        setup=setup, camera=CAMERA, object_points=CORNERS, mount=tripod, target_pose=held
    )


def _candidates(n: int, seed: int) -> tuple[Pose, ...]:
    bounds = WorkspaceBounds.from_limits((0.3, 0.7), (-0.2, 0.2), (0.3, 0.6))
    poses = sample_pose_set(n, bounds, LOOK_AT, rng=np.random.default_rng(seed))
    geometry = _geometry()
    return tuple(p for p in poses if geometry.sees_target(p))


@pytest.mark.parametrize("setup", list(Setup), ids=lambda s: s.value)
def test_nbv_prediction_is_the_estimators_covariance(setup: Setup) -> None:
    scene = make_sim_scene(rng=np.random.default_rng(5), setup=setup)
    geometry = ViewGeometry(
        setup=setup,
        camera=CAMERA,
        object_points=CORNERS,
        mount=scene.mount,
        target_pose=scene.target_pose,
    )
    poses = list(sample_views(scene, 6, rng=np.random.default_rng(6)))
    ours = predicted_mount_covariance(geometry, poses, noise=DEFAULT_NOISE)
    theirs = MountCovariance.from_information(
        fisher_information(
            setup=setup,
            base_T_flange=poses,
            camera=CAMERA,
            object_points=CORNERS,
            noise=DEFAULT_NOISE,
            mount=geometry.mount,
            target_pose=geometry.target_pose,
        )
    )
    # Equal up to the weak prior (1 rad, 1 m) that keeps small sets invertible.
    assert np.linalg.norm(ours - theirs.covariance) <= 1e-4 * np.linalg.norm(theirs.covariance)


def test_nbv_information_is_symmetric_and_positive_semidefinite() -> None:
    info = view_information(_geometry(), _candidates(20, 0)[0], noise=DEFAULT_NOISE)
    assert np.allclose(info, info.T)
    assert np.linalg.eigvalsh(info).min() > -1e-6 * np.abs(info).max()
    # One planar view cannot separate the mount from the target pose: rank-deficient.
    assert np.linalg.matrix_rank(info, tol=1e-8 * np.abs(info).max()) < 12


def test_nbv_prediction_scales_with_pixel_noise() -> None:
    poses = _candidates(40, 1)[:8]
    a = predicted_mount_covariance(_geometry(), poses, noise=NoiseLevels(pixel_noise_px=0.2))
    b = predicted_mount_covariance(_geometry(), poses, noise=NoiseLevels(pixel_noise_px=0.4))
    assert sigmas(b)[1] == pytest.approx(2.0 * sigmas(a)[1], rel=1e-3)
    many = predicted_mount_covariance(_geometry(), _candidates(80, 2)[:30], noise=DEFAULT_NOISE)
    few = predicted_mount_covariance(_geometry(), _candidates(80, 2)[:5], noise=DEFAULT_NOISE)
    assert np.trace(many) < np.trace(few)


@pytest.mark.parametrize("criterion", list(NbvCriterion), ids=lambda c: c.value)
def test_nbv_beats_random_selection_for_the_same_number_of_poses(criterion: NbvCriterion) -> None:
    candidates = _candidates(300, 3)
    geometry = _geometry()
    n = 8
    plan = plan_next_best_poses(candidates, n, geometry=geometry, criterion=criterion)
    assert len(set(plan.indices)) == n
    nbv_sigma = plan.translation_sigma_m[-1]
    rng = np.random.default_rng(0)
    random_sigmas = []
    for _ in range(20):
        pick = rng.choice(len(candidates), size=n, replace=False)
        cov = predicted_mount_covariance(
            geometry, [candidates[i] for i in pick], noise=DEFAULT_NOISE
        )
        random_sigmas.append(sigmas(cov)[1])
    assert nbv_sigma < 0.8 * float(np.median(random_sigmas))
    assert nbv_sigma <= min(random_sigmas)
    # The predicted accuracy improves with every pick.
    assert all(b <= a for a, b in zip(plan.objective, plan.objective[1:], strict=False))


def test_nbv_counts_already_chosen_poses_and_skips_invisible_ones() -> None:
    candidates = list(_candidates(200, 4))
    geometry = _geometry()
    away = Pose(np.eye(3), [0.5, 0.0, 0.5])  # looks up, away from the table
    assert not geometry.sees_target(away)
    plan = plan_next_best_poses([away, *candidates], 4, geometry=geometry)
    assert 0 not in plan.indices
    first = plan_next_best_poses(candidates, 3, geometry=geometry)
    others = [p for i, p in enumerate(candidates) if i != first.indices[0]]
    rest = plan_next_best_poses(others, 2, geometry=geometry, chosen=first.poses[:1])
    # Greedy: continuing from the first pick gives the same next picks and accuracy.
    for a, b in zip(rest.poses, first.poses[1:], strict=True):
        assert a.is_close(b, rot_tol_rad=0.0, trans_tol_m=0.0)
    assert rest.objective[-1] == pytest.approx(first.objective[-1], rel=1e-9)
    with pytest.raises(
        InvalidInputError, match="expected at least 4 candidates with the target in view"
    ):
        plan_next_best_poses([away] * 5, 4, geometry=geometry)
    with pytest.raises(InvalidInputError, match="n_poses >= 1"):
        plan_next_best_poses(candidates, 0, geometry=geometry)
