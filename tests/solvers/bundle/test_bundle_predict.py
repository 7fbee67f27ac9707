"""Tests of the bundle model at given poses (`handeye.solvers.bundle._predict`)."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.errors import SolverError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers.bundle import ChainAt, NoiseLevels, mount_covariance_from_information
from handeye.solvers.bundle import _model as bm


@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_chain_squared_errors_match_camera_projection(setup: Setup) -> None:
    scene = make_scene(
        SceneConfig(setup=setup, n_frames=3, pixel_noise_px=0.5), rng=np.random.default_rng(2)
    )
    mount = scene.mount @ Pose.from_rotvec([0.0, 0.002, 0.0], [0.001, 0.0, 0.0])
    sq, counts = ChainAt(
        setup=setup,
        mount=mount,
        target_pose=scene.target_pose,
        base_T_flange=scene.base_T_flange,
        detections=scene.detections,
        camera=scene.camera,
    ).squared_errors()
    np.testing.assert_array_equal(counts, [54, 54, 54])
    for i, (flange, det) in enumerate(zip(scene.base_T_flange, scene.detections, strict=True)):
        g_inv = flange.inverse() if setup is Setup.EYE_IN_HAND else flange
        predicted = scene.camera.project_target(
            mount.inverse() @ g_inv @ scene.target_pose, det.object_points
        )
        np.testing.assert_allclose(sq[i], np.sum((predicted - det.pixels) ** 2), rtol=1e-9)


def test_bundle_reduced_information_is_the_pixel_information_for_an_exact_robot() -> None:
    scene = make_scene(SceneConfig(n_frames=5, pixel_noise_px=0.0), rng=np.random.default_rng(3))

    def information(noise: NoiseLevels) -> np.ndarray:
        return ChainAt(
            setup=scene.setup,
            mount=scene.mount,
            target_pose=scene.target_pose,
            base_T_flange=scene.base_T_flange,
            detections=scene.detections,
            camera=scene.camera,
        ).reduced_information(noise)

    exact = information(NoiseLevels(pixel_noise_px=0.5))
    data = bm.build_data(scene.setup, scene.base_T_flange, scene.detections, scene.camera)
    state = bm.ModelState.from_poses(scene.mount, scene.target_pose, data.n_frames)
    jac = bm.linearize(data, state).pix_jg
    assert jac is not None
    j = jac.reshape(-1, 12)
    np.testing.assert_allclose(exact, j.T @ j / 0.25, rtol=1e-9, atol=1e-6)
    noisy = information(
        NoiseLevels(pixel_noise_px=0.5, robot_trans_noise_m=1e-3, robot_rot_noise_rad=1e-3)
    )
    np.testing.assert_array_equal(noisy, noisy.T)
    # Robot noise can only remove information.
    assert np.linalg.eigvalsh(exact - noisy).min() > -1e-6 * np.abs(exact).max()


def test_bundle_mount_covariance_from_information_scales_and_refuses_singular() -> None:
    info = np.diag([4.0, 4.0, 4.0, 1.0, 1.0, 1.0, 2.0, 2.0])
    cov = mount_covariance_from_information(info, scale=2.0)
    np.testing.assert_allclose(cov, np.diag([0.5, 0.5, 0.5, 2.0, 2.0, 2.0]))
    with pytest.raises(SolverError, match="not constrain"):
        mount_covariance_from_information(np.zeros((12, 12)))
