"""Next-best-pose planning on the predicted mount covariance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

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
from handeye.sim import make_sim_scene, sample_views
from handeye.solvers.bundle import BundleOptions, NoiseLevels, solve_bundle
from handeye.targets.base import Detection
from helpers.crb import camera_T_target, mount_bound, mount_error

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


NBV_TRIALS = 50
"""Monte Carlo captures at the planned poses: chi-square with 6 x 50 = 300 degrees of freedom
(its 99 % band rejects errors 1.25x the predicted sigma, either way; asserted in the test)."""


def _capture(
    setup: Setup, poses: list[Pose], mount: Pose, target: Pose, rng: np.random.Generator
) -> tuple[list[Pose], list[Detection]]:
    """Measured flange poses and corners at `poses` with the DEFAULT_NOISE levels (the
    simulator's robot noise model: the measured pose moved in the flange frame)."""
    noise = DEFAULT_NOISE
    ids = np.arange(len(CORNERS))
    measured, detections = [], []
    for flange in poses:
        uv = CAMERA.project_target(camera_T_target(setup, flange, mount, target), CORNERS)
        uv = uv + rng.normal(0.0, noise.pixel_noise_px, uv.shape)
        detections.append(Detection(ids, uv, CORNERS))
        jitter = Pose.from_rotvec(
            rng.normal(0.0, noise.robot_rot_noise_rad, 3),
            rng.normal(0.0, noise.robot_trans_noise_m, 3),
        )
        measured.append(flange @ jitter)
    return measured, detections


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
    # The prediction is the Cramér-Rao bound of the noise model, computed independently of the
    # planner and the bundle (helpers.crb), up to the weak prior (1 rad, 1 m) that keeps small
    # sets invertible (measured: 5e-6).
    bound = mount_bound(
        setup,
        CAMERA,
        CORNERS,
        poses,
        geometry.mount,
        geometry.target_pose,
        pixel_px=DEFAULT_NOISE.pixel_noise_px,
        robot_trans_m=DEFAULT_NOISE.robot_trans_noise_m,
        robot_rot_rad=DEFAULT_NOISE.robot_rot_noise_rad,
    )
    assert np.linalg.norm(ours - bound) <= 1e-4 * np.linalg.norm(bound)
    # And the estimator's errors over fresh captures at those poses follow the prediction:
    # sum of z^2 is chi-square(6 x trials) (seed 2371: no other test's).
    rng = np.random.default_rng(2371)
    information = np.linalg.inv(ours)
    z2 = 0.0
    for _ in range(NBV_TRIALS):
        measured, detections = _capture(setup, poses, scene.mount, scene.target_pose, rng)
        result = solve_bundle(
            setup=setup,
            base_T_flange=measured,
            observations=detections,
            camera=CAMERA,
            init_mount=scene.mount,
            init_target=scene.target_pose,
            options=BundleOptions(
                pixel_noise_px=DEFAULT_NOISE.pixel_noise_px,
                robot_trans_noise_m=DEFAULT_NOISE.robot_trans_noise_m,
                robot_rot_noise_rad=DEFAULT_NOISE.robot_rot_noise_rad,
                huber_k=np.inf,
                reject_outliers=False,
                select_robot_model=False,
            ),
        )
        err = mount_error(result.mount, scene.mount)
        z2 += float(err @ information @ err)
    dof = 6 * NBV_TRIALS
    low, high = stats.chi2.ppf([0.005, 0.995], dof)
    assert stats.chi2.cdf(high / 1.25**2, dof) < 0.01  # errors 1.25x the prediction fail
    assert stats.chi2.sf(low * 1.25**2, dof) < 0.01  # and 1/1.25x
    assert low < z2 < high, (z2, low, high)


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
