"""Tests of the bundle's measurement model and its Levenberg-Marquardt/Schur solver."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.errors import SolverError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers.bundle import NoiseLevels, _lm, _so3
from handeye.solvers.bundle import _model as bm
from handeye.solvers.bundle._noise import huber_consistency
from handeye.solvers.chain import camera_T_target_from_chain

CAMERA = CameraModel.from_focal(
    1280, 1024, 1000.0, 1010.0, 640.0, 512.0, [0.1, -0.05, 1e-3, 2e-3, 0.01]
)


def _problem(setup: Setup, seed: int = 1) -> tuple[bm.ModelData, bm.ModelState]:
    rng = np.random.default_rng(seed)
    scene = make_scene(SceneConfig(setup=setup, n_frames=4, camera=CAMERA), rng=rng)
    obs: list[object] = list(scene.detections)
    obs[1] = scene.camera_T_target_true[1]  # one pose-only frame
    data = bm.build_data(setup, scene.base_T_flange, obs, scene.camera)  # type: ignore[arg-type]
    state = bm.ModelState.from_poses(
        scene.mount, scene.target_pose, 4, bm.intrinsics_vector(CAMERA)
    )
    return data, state.with_delta(rng.normal(0.0, 0.05, (4, 6)))


@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_model_jacobians_match_finite_differences(setup: Setup) -> None:
    data, state = _problem(setup)
    lin = bm.linearize(data, state)
    assert lin.pix_jg is not None
    assert lin.pix_jl is not None
    assert lin.pose_jg is not None
    assert lin.pose_jl is not None
    ng = state.n_global
    zero_l = np.zeros((4, 6))
    for k in range(ng):
        eps = 1e-7 if k < 12 else 1e-7 * max(1.0, abs(float(state.intrinsics[k - 12])))  # type: ignore[index]
        g = np.zeros(ng)
        g[k] = eps
        plus = bm.linearize(data, state.retract(g, zero_l), jacobian=False)
        minus = bm.linearize(data, state.retract(-g, zero_l), jacobian=False)
        num_pix = (plus.pix_res - minus.pix_res) / (2 * eps)
        num_pose = (plus.pose_res - minus.pose_res) / (2 * eps)
        scale = max(1.0, float(np.abs(num_pix).max()))
        assert np.abs(lin.pix_jg[:, :, k] - num_pix).max() < 2e-5 * scale, f"pixel column {k}"
        assert np.abs(lin.pose_jg[:, :, k] - num_pose).max() < 1e-6, f"pose column {k}"
    for k in range(6):
        d = np.zeros((4, 6))
        d[:, k] = 1e-7
        plus = bm.linearize(data, state.retract(np.zeros(ng), d), jacobian=False)
        minus = bm.linearize(data, state.retract(np.zeros(ng), -d), jacobian=False)
        num_pix = (plus.pix_res - minus.pix_res) / 2e-7
        num_pose = (plus.pose_res - minus.pose_res) / 2e-7
        scale = max(1.0, float(np.abs(num_pix).max()))
        assert np.abs(lin.pix_jl[:, :, k] - num_pix).max() < 2e-5 * scale, f"local column {k}"
        assert np.abs(lin.pose_jl[:, :, k] - num_pose).max() < 1e-6, f"pose local column {k}"


def test_bundle_model_per_frame_products_with_unequal_corner_counts() -> None:
    # Frames with different corner counts (partial views) take the padded path; equal counts
    # take the reshape path. Both must equal one product per corner.
    rng = np.random.default_rng(4)
    scene = make_scene(SceneConfig(n_frames=5, camera=CAMERA), rng=rng)
    from handeye.targets.base import Detection

    partial = [
        Detection(d.ids[:keep], d.pixels[:keep], d.object_points[:keep])
        for d, keep in zip(scene.detections, (54, 20, 37, 54, 5), strict=True)
    ]
    for detections in (partial, list(scene.detections)):
        data = bm.build_data(Setup.EYE_IN_HAND, scene.base_T_flange, detections, CAMERA)
        a = rng.normal(size=(data.n_corners, 2, 7))
        b = rng.normal(size=(data.n_corners, 2, 3))
        m = rng.normal(size=(data.n_frames, 7, 4))
        naive_gram = data.frame_sums(np.matmul(np.transpose(a, (0, 2, 1)), b))
        np.testing.assert_allclose(data.frame_gram(a, b), naive_gram, rtol=1e-12, atol=1e-12)
        naive_apply = a @ m[data.corner_frame]
        np.testing.assert_allclose(data.frame_apply(a, m), naive_apply, rtol=1e-12, atol=1e-12)


def test_bundle_model_so3_helpers_are_consistent() -> None:
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 1.0, (20, 3))
    v = v / np.linalg.norm(v, axis=1)[:, None] * rng.uniform(0.0, 3.0, (20, 1))
    np.testing.assert_allclose(_so3.so3_log(_so3.so3_exp(v)), v, atol=1e-12)
    small = rng.normal(0.0, 1e-9, (5, 3))
    np.testing.assert_allclose(_so3.so3_exp(small), np.eye(3) + _so3.hat(small), atol=1e-15)
    # Exp(phi + d) ~ Exp(phi) Exp(J_r d)
    phi, d = rng.normal(0.0, 0.5, 3), rng.normal(0.0, 1e-6, 3)
    lhs = _so3.so3_exp(phi + d)
    rhs = _so3.so3_exp(phi) @ _so3.so3_exp(_so3.right_jacobian(phi) @ d)
    np.testing.assert_allclose(lhs, rhs, atol=1e-11)
    np.testing.assert_allclose(
        _so3.right_jacobian(phi) @ _so3.right_jacobian_inv(phi), np.eye(3), atol=1e-12
    )
    for angle in (0.3, 2.5):
        w = np.array([angle, 0.0, 0.0])
        np.testing.assert_allclose(_so3.so3_log(_so3.so3_exp(w)), w, atol=1e-12)


def test_bundle_model_corrections_from_poses_reproduce_the_chain() -> None:
    for setup in Setup:
        data, state = _problem(setup, 5)
        ch = bm.chain(data, state)
        frames = np.arange(data.n_frames)
        zero = state.with_delta(np.zeros_like(state.delta))
        delta = bm.corrections_from_poses(data, zero, frames, ch.c_R, ch.c_t)
        np.testing.assert_allclose(delta, state.delta, atol=1e-10)


@pytest.mark.parametrize("setup", list(Setup))
def test_bundle_lm_schur_step_equals_dense_solve(setup: Setup) -> None:
    data, state = _problem(setup, 7)
    weights = NoiseLevels(
        pixel_noise_px=0.5, robot_trans_noise_m=1e-3, robot_rot_noise_rad=1e-3
    ).weights(np.inf)
    lin = bm.linearize(data, state)
    neq = _lm.normal_equations(data, state, lin, weights)
    dg, dl = _lm.solve_step(neq, 0.0)
    # Dense normal equations for comparison.
    n, ng = data.n_frames, state.n_global
    size = ng + 6 * n
    rows, res, wts = [], [], []
    assert lin.pix_jg is not None
    assert lin.pix_jl is not None
    for c in range(data.n_corners):
        for i in range(2):
            row = np.zeros(size)
            row[:ng] = lin.pix_jg[c, i]
            f = data.corner_frame[c]
            row[ng + 6 * f : ng + 6 * f + 6] = lin.pix_jl[c, i]
            rows.append(row)
            res.append(lin.pix_res[c, i])
            wts.append(1.0 / 0.5**2)
    assert lin.pose_jg is not None
    assert lin.pose_jl is not None
    for p, f in enumerate(data.pose_frame):
        for i in range(6):
            row = np.zeros(size)
            row[:ng] = lin.pose_jg[p, i]
            row[ng + 6 * f : ng + 6 * f + 6] = lin.pose_jl[p, i]
            rows.append(row)
            res.append(lin.pose_res[p, i])
            wts.append(weights.pose_info[i])
    for f in range(n):
        for i in range(6):
            row = np.zeros(size)
            row[ng + 6 * f + i] = 1.0
            rows.append(row)
            res.append(state.delta[f, i])
            wts.append(weights.prior_info[i])
    j = np.array(rows)
    w = np.array(wts)
    normal = j.T @ (w[:, None] * j)
    step = np.linalg.solve(normal, -j.T @ (w * np.array(res)))
    np.testing.assert_allclose(dg, step[:ng], rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(dl.reshape(-1), step[ng:], rtol=1e-6, atol=1e-10)
    s_inv, local, _ = _lm.covariance_blocks(neq)
    dense_inv = np.linalg.inv(normal)
    np.testing.assert_allclose(s_inv, dense_inv[:ng, :ng], rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(
        local[2], dense_inv[ng + 12 : ng + 18, ng + 12 : ng + 18], rtol=1e-6, atol=1e-14
    )


def test_bundle_lm_exact_components_stay_zero() -> None:
    data, state = _problem(Setup.EYE_IN_HAND, 9)
    weights = NoiseLevels(
        pixel_noise_px=0.5, robot_trans_noise_m=1e-3, robot_rot_noise_rad=0.0
    ).weights(1.345)
    fitted, info = _lm.levenberg_marquardt(data, state, weights)
    assert info.success
    np.testing.assert_array_equal(fitted.delta[:, :3], 0.0)
    assert np.abs(fitted.delta[:, 3:]).max() > 0.0


def test_bundle_lm_singular_information_raises() -> None:
    rng = np.random.default_rng(2)
    scene = make_scene(SceneConfig(n_frames=3), rng=rng)
    ids = np.arange(1)
    obs = [type(d)(ids, d.pixels[:1], d.object_points[:1]) for d in scene.detections]
    data = bm.build_data(Setup.EYE_IN_HAND, scene.base_T_flange, obs, scene.camera)
    state = bm.ModelState.from_poses(scene.mount, scene.target_pose, 3)
    weights = NoiseLevels().weights(1.345)
    neq = _lm.normal_equations(data, state, bm.linearize(data, state), weights)
    with pytest.raises(SolverError, match="do not constrain"):
        _lm.covariance_blocks(neq)


def test_bundle_huber_consistency_matches_simulation() -> None:
    rng = np.random.default_rng(4)
    e = rng.normal(size=(200_000, 2))
    s = np.linalg.norm(e, axis=1)
    for k in (1.0, 1.345, 2.0):
        w = np.minimum(1.0, k / s)
        assert abs(huber_consistency(k) - float(np.mean(w * s**2)) / 2.0) < 5e-3
    assert huber_consistency(np.inf) == 1.0


def test_bundle_model_predicted_pixels_match_camera_projection() -> None:
    rng = np.random.default_rng(8)
    for setup in Setup:
        scene = make_scene(SceneConfig(setup=setup, n_frames=2, pixel_noise_px=0.0), rng=rng)
        uv = bm.predicted_pixels(
            setup,
            scene.mount,
            scene.target_pose,
            scene.base_T_flange[0],
            scene.camera,
            scene.object_points,
        )
        np.testing.assert_allclose(uv, scene.detections[0].pixels, atol=1e-8)
        c = camera_T_target_from_chain(
            setup, scene.mount, scene.target_pose, scene.base_T_flange[1]
        )
        assert c.is_close(scene.camera_T_target_true[1], rot_tol_rad=1e-10, trans_tol_m=1e-10)
        assert isinstance(c, Pose)
