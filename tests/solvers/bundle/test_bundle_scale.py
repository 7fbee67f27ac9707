"""The target's size and image-calibrated intrinsics in the mount's error bar (`._scale`).

Two sessions of one mount with the same camera and robot program but two boards (one printed
0.3 % small), intrinsics calibrated from each session's own images: the issue's real-data gap,
rebuilt in the simulator. References are independent of the code under test: ground truth,
finite differences of whole solves, and OpenCV's calibration.
"""

from __future__ import annotations

import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.camera.intrinsics import calibrate_intrinsics
from handeye.choices import Setup
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.solvers.bundle import BundleOptions, BundleResult, pnp_pose, solve_bundle
from handeye.solvers.classic import solve_classic
from handeye.targets.base import Detection
from helpers.crb import mount_error

CAMERA = CameraModel.from_focal(
    1280, 1024, 1000.0, 1000.0, 640.0, 512.0, dist=[-0.1, 0.05, 0.0, 0.0, 0.0]
)
PIXEL_PX = 0.3
BOARDS = ((9, 6, 0.03, 1.0), (8, 5, 0.034, 0.997))
"""(columns, rows, nominal square m, true size / nominal): the second printed 0.3 % small."""


def _grid(cols: int, rows: int, square_m: float) -> np.ndarray:
    ids = np.arange(cols * rows)
    return np.column_stack([(ids % cols) * square_m, (ids // cols) * square_m, np.zeros(len(ids))])


def _scene(seed: int, setup: Setup, pixel_px: float = PIXEL_PX) -> SyntheticScene:
    config = SceneConfig(
        setup=setup,
        n_frames=15,
        pixel_noise_px=pixel_px,
        robot_trans_noise_m=1e-4,
        robot_rot_noise_rad=float(np.deg2rad(0.01)),
        camera=CAMERA,
    )
    return make_scene(config, rng=np.random.default_rng(seed))


def _session(
    scene: SyntheticScene, board: tuple[int, int, float, float], rng: np.random.Generator, px: float
) -> list[Detection]:
    """Corners of `board` (centred where the scene's board is) with the nominal object points."""
    cols, rows, square, size = board
    nominal = _grid(cols, rows, square)
    shift = scene.object_points.mean(axis=0) - size * nominal.mean(axis=0)
    out = []
    for pose in scene.camera_T_target_true:
        uv = CAMERA.project_target(pose, size * nominal + shift)
        out.append(
            Detection(np.arange(len(nominal)), uv + rng.normal(0.0, px, uv.shape), nominal + shift)
        )
    return out


def _solve(
    scene: SyntheticScene, dets: list[Detection], camera: CameraModel, **options: object
) -> BundleResult:
    cams = [pnp_pose(camera, d) for d in dets]
    start = solve_classic(list(scene.base_T_flange), cams, setup=scene.setup, method="PARK")
    return solve_bundle(
        setup=scene.setup,
        base_T_flange=list(scene.base_T_flange),
        observations=dets,
        camera=camera,
        init_mount=start.mount,
        options=BundleOptions(**options),  # type: ignore[arg-type]
    )


def _calibrated(dets: list[Detection]) -> tuple[CameraModel, tuple[tuple[float, ...], ...]]:
    intrinsics = calibrate_intrinsics(dets, (CAMERA.width, CAMERA.height))
    cov = np.zeros((9, 9))
    n = intrinsics.covariance.shape[0]
    cov[:n, :n] = intrinsics.covariance
    return intrinsics.camera, tuple(tuple(r) for r in cov)


def _two_sessions(seed: int, setup: Setup, *, shared_in_bar: bool) -> np.ndarray:
    """Per-axis |difference| of the two sessions' mounts over their combined 1 sigma."""
    scene = _scene(seed, setup)
    rng = np.random.default_rng(seed + 1)
    results = []
    for board in BOARDS:
        dets = _session(scene, board, rng, PIXEL_PX)
        camera, cov = _calibrated(dets)  # from the same images, as a session does
        options = {} if shared_in_bar else {"target_scale_std": 0.0}
        results.append(
            _solve(
                scene, dets, camera, intrinsics_covariance=cov if shared_in_bar else None, **options
            )
        )
    a, b = results
    diff = mount_error(a.mount, b.mount)
    return np.abs(diff) / np.sqrt(np.diag(a.covariance) + np.diag(b.covariance))


def test_two_boards_agree_within_two_combined_sigma() -> None:
    # Measured on seeds 9000-9003 (both setups): every axis within 2 combined sigma in 8 of 8,
    # RMS 0.84; with the target and the intrinsics taken as exact, 1 of 8, RMS 3.7 (up to 15).
    z = np.array([_two_sessions(9400, s, shared_in_bar=True) for s in Setup])
    assert np.all(z <= 2.0), z
    old = np.array([_two_sessions(9400, s, shared_in_bar=False) for s in Setup])
    assert old.max() > 3.0, old  # the same sessions disagree without the shared errors


@pytest.mark.slow
def test_two_boards_agreement_over_seeds() -> None:
    z = np.array(
        [_two_sessions(seed, s, shared_in_bar=True) for seed in range(9410, 9414) for s in Setup]
    )
    worst = z.max(axis=1)
    assert np.mean(worst <= 2.0) >= 0.75, worst
    assert 0.5 < np.sqrt(np.mean(z**2)) < 1.3, z


def test_a_board_printed_small_is_measured_and_used() -> None:
    # Exact robot metres and camera: robot motion measures the 0.3 % (a finding, not a FAIL).
    scene = _scene(9420, Setup.EYE_IN_HAND, pixel_px=0.2)
    dets = _session(scene, BOARDS[1], np.random.default_rng(5), 0.2)
    result = _solve(scene, dets, CAMERA, target_scale_std=0.002)
    scale = result.target_scale
    assert scale is not None
    assert scale.rejects_nominal
    assert not scale.conflicts_prior
    assert abs(scale.measured - 0.997) < 3.0 * scale.measured_std
    assert abs(scale.used - 0.997) < 3.0 * scale.used_std
    assert any("0.3" in w and "smaller" in w for w in result.warnings), result.warnings
    err = mount_error(result.mount, scene.mount)
    assert np.all(np.abs(err) <= 3.0 * np.sqrt(np.diag(result.covariance)))
    # With the nominal size taken as exact the same data put the mount many sigma off.
    exact = _solve(scene, dets, CAMERA, target_scale_std=0.0)
    err = mount_error(exact.mount, scene.mount)
    assert np.max(np.abs(err) / np.sqrt(np.diag(exact.covariance))) > 4.0


FIXED_NOISE: dict[str, object] = {
    "pixel_noise_px": 0.3,
    "robot_trans_noise_m": 1e-4,
    "robot_rot_noise_rad": 2e-4,
    "reject_outliers": False,
    "select_robot_model": False,
}
"""Given noise levels and no data-driven choices: the covariance is a fixed function of the
poses, so the finite differences below compare like with like."""


def _noise_free(setup: Setup) -> tuple[SyntheticScene, list[Detection]]:
    scene = _scene(9430, setup, pixel_px=0.0)
    return scene, list(scene.detections)


@pytest.mark.parametrize("setup", list(Setup))
def test_nominal_size_term_is_its_variance_through_the_solves_own_sensitivity(setup: Setup) -> None:
    """`g var g^T` against `g` from finite differences of whole solves (object points scaled)."""
    scene, dets = _noise_free(setup)
    fixed = FIXED_NOISE
    base = _solve(scene, dets, CAMERA, target_scale_std=0.002, **fixed)
    exact = _solve(scene, dets, CAMERA, target_scale_std=0.0, **fixed)
    eps = 1e-4
    scaled = [Detection(d.ids, d.pixels, d.object_points / (1.0 + eps)) for d in dets]
    moved = _solve(scene, scaled, CAMERA, target_scale_std=0.0, **fixed)
    # Nominal points shrunk by (1 + eps) is a target (1 + eps) larger than its nominal size.
    g = mount_error(moved.mount, exact.mount) / eps
    scale = base.target_scale
    assert scale is not None
    assert not scale.rejects_nominal
    expected = scale.used_std**2 * np.outer(g, g)
    np.testing.assert_allclose(
        base.covariance - exact.covariance, expected, rtol=0.02, atol=0.02 * np.abs(expected).max()
    )


def test_intrinsics_term_is_their_covariance_through_the_solves_own_sensitivity() -> None:
    scene, dets = _noise_free(Setup.EYE_IN_HAND)
    fixed = {**FIXED_NOISE, "target_scale_std": 0.0}
    exact = _solve(scene, dets, CAMERA, **fixed)
    cov = np.zeros((9, 9))
    cov[0, 0], cov[1, 1], cov[0, 1] = 4.0, 4.0, 3.6  # fx, fy in px^2, correlated
    cov[1, 0] = cov[0, 1]
    cov[2, 2] = cov[3, 3] = 1.0
    with_cov = _solve(scene, dets, CAMERA, intrinsics_covariance=tuple(map(tuple, cov)), **fixed)
    gains = []
    for k, step in enumerate((0.5, 0.5, 0.5, 0.5)):
        values = [CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy]
        values[k] += step
        cam = CameraModel.from_focal(CAMERA.width, CAMERA.height, *values, dist=CAMERA.dist)
        # The data were made by CAMERA; a solve that assumes `cam` moves by G dtheta.
        gains.append(mount_error(_solve(scene, dets, cam, **fixed).mount, exact.mount) / step)
    g = np.array(gains).T
    expected = g @ cov[:4, :4] @ g.T
    np.testing.assert_allclose(
        with_cov.covariance - exact.covariance,
        expected,
        rtol=0.03,
        atol=0.03 * np.abs(expected).max(),
    )
    assert with_cov.camera_share[1] > 0.0


def test_verdict_asks_for_camera_views_when_the_intrinsics_hold_the_bar() -> None:
    """A loose bar that is mostly the camera calibration's: more poses would not narrow it."""
    from handeye.calibration.assess import _bundle_verdict

    scene, dets = _noise_free(Setup.EYE_IN_HAND)
    fixed = {**FIXED_NOISE, "target_scale_std": 0.0}
    cov = np.zeros((9, 9))
    cov[0, 0] = cov[1, 1] = 400.0  # 20 px focal length 1 sigma
    cov[2, 2] = cov[3, 3] = 100.0
    loose = _solve(scene, dets, CAMERA, intrinsics_covariance=tuple(map(tuple, cov)), **fixed)
    assert loose.camera_share[1] > 0.5
    n = len(loose.frames)
    _, text = _bundle_verdict(loose, n, n, (), chain_rmse_px=None)
    assert float(np.sqrt(np.sum(loose.std_trans_m**2))) > 0.002
    assert "calibrate the intrinsics from more views" in text, text
    # The same pose set without the camera's share: the bar is not loose.
    tight = _solve(scene, dets, CAMERA, **fixed)
    assert "calibrate the intrinsics" not in _bundle_verdict(tight, n, n, (), chain_rmse_px=None)[1]
