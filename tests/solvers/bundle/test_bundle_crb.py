"""The bundle against a Cramér-Rao bound computed here, independently of the bundle's own code.

The bound (`helpers.crb`) is the inverse Fisher information of the pixel measurements, from a
central finite-difference Jacobian of the camera's projection of every corner
(`CameraModel.project`) with respect to the mount and the target pose: none of the bundle's
model, data packing or normal equations (`build_data`, `ChainAt`, `fisher_information`) is
used. With an exact robot and the pixel noise given, the bundle is the maximum-likelihood estimator of this model, so
its reported covariance must be the bound, and its errors over fresh noise must follow it.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from handeye.choices import Setup
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.solvers.bundle import BundleOptions, BundleResult, solve_bundle
from handeye.targets.base import Detection
from helpers.crb import mount_bound, mount_error

PIXEL_PX = 0.5
N_FRAMES = 10
TRIALS = 10
"""Monte Carlo trials: 6 x 10 = 60 degrees of freedom (the band's power is asserted)."""

SCENE_SEED = 2351
NOISE_SEED = 2352
"""Seeds used by no other test."""


def _noisy_detections(scene: SyntheticScene, rng: np.random.Generator) -> list[Detection]:
    ids = np.arange(len(scene.object_points))
    dets = []
    for c in scene.camera_T_target_true:
        uv = scene.camera.project_target(c, scene.object_points)
        dets.append(Detection(ids, uv + rng.normal(0.0, PIXEL_PX, uv.shape), scene.object_points))
    return dets


def _solve(scene: SyntheticScene, dets: list[Detection]) -> BundleResult:
    return solve_bundle(
        setup=Setup.EYE_IN_HAND,
        base_T_flange=scene.base_T_flange_true,
        observations=dets,
        camera=scene.camera,
        init_mount=scene.mount,
        init_target=scene.target_pose,
        options=BundleOptions(
            pixel_noise_px=PIXEL_PX,
            robot_trans_noise_m=0.0,
            robot_rot_noise_rad=0.0,
            huber_k=np.inf,
            reject_outliers=False,
            select_robot_model=False,
            target_scale_std=0.0,  # the simulator's target is exact, as the bound has it
        ),
    )


def test_bundle_errors_follow_an_independent_cramer_rao_bound() -> None:
    scene = make_scene(
        SceneConfig(n_frames=N_FRAMES, pixel_noise_px=0.0), rng=np.random.default_rng(SCENE_SEED)
    )
    bound = mount_bound(
        Setup.EYE_IN_HAND,
        scene.camera,
        scene.object_points,
        scene.base_T_flange_true,
        scene.mount,
        scene.target_pose,
        pixel_px=PIXEL_PX,
    )
    rng = np.random.default_rng(NOISE_SEED)
    info = np.linalg.inv(bound)
    z2 = []
    for trial in range(TRIALS):
        result = _solve(scene, _noisy_detections(scene, rng))
        if trial == 0:
            # The model covariance (the reported one without the frame jackknife's variance
            # factors, which are data-driven) is the bound: every corner used once.
            d = np.sqrt(np.repeat(result.covariance_inflation, 3))
            model = result.covariance / np.outer(d, d)
            np.testing.assert_allclose(np.diag(model), np.diag(bound), rtol=0.01)
            np.testing.assert_allclose(model, bound, rtol=0.01, atol=1e-3 * float(bound.max()))
        err = mount_error(result.mount, scene.mount)
        z2.append(float(err @ info @ err))
    # Sum of z^2 over the trials is chi-square with 6 x TRIALS dof when the errors follow the
    # bound. Its 99 % band rejects errors 2x the bound's sigma (z^2 x 4), as an estimator that
    # used a quarter of the corners would make, with probability > 0.99.
    dof = 6 * TRIALS
    low, high = stats.chi2.ppf([0.005, 0.995], dof)
    assert stats.chi2.cdf(high / 4.0, dof) < 0.01
    assert low < sum(z2) < high, z2
