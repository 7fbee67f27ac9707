"""The correlated robot-error model (`handeye.solvers.bundle._correlated`).

The likelihood and the sandwich covariance are checked against dense reference formulas on a
random linear model (no Woodbury identity, no Schur complement); the base-frame map against a
finite difference of the bundle's correction convention; the error bar against the truth on
pose-only scenes of an arm with a DH error.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handeye.calibration import calibrate_prepared, fit_prepared
from handeye.calibration.prepare import prepare_frames
from handeye.choices import Setup
from handeye.io.results import calibration_document
from handeye.kinematics import UR5E, UR10E
from handeye.sim.cells import kinematic_cell
from handeye.sim.noise import RobotNoise
from handeye.solvers.bundle import BundleResult
from handeye.solvers.bundle._correlated import (
    FrameTerms,
    _Prior,
    _reml,
    _sandwich,
    _system,
    flange_from_base,
    lever_coupled,
    pose_geometry,
    turning_frames,
)

N_FRAMES = 12
ROWS = 14
NG = 12


def _linear_model(rng: np.random.Generator):
    """A random linear model z = Jg dg + Jl e + eps and its bundle terms at an optimum-free point."""
    jg = rng.normal(size=(N_FRAMES, ROWS, NG))
    jl = rng.normal(size=(N_FRAMES, ROWS, 6))
    z = rng.normal(size=(N_FRAMES, ROWS))
    delta = rng.normal(scale=0.3, size=(N_FRAMES, 6))
    r0 = np.einsum("nrk,nk->nr", jl, delta) - z
    prior = np.array([4.0, 4.0, 4.0, 9.0, 9.0, 9.0])
    terms = FrameTerms(
        U=np.einsum("nrg,nrh->ngh", jg, jg),
        bg=np.einsum("nrg,nr->ng", jg, r0),
        ss=np.sum(r0**2, axis=1),
        W=np.einsum("nrg,nrk->ngk", jg, jl),
        V=np.einsum("nrk,nrl->nkl", jl, jl) + np.diag(prior)[None],
        bl=np.einsum("nrk,nr->nk", jl, r0) + delta * prior,
        delta=delta,
        prior=prior,
        free=np.ones(6, dtype=bool),
        global_info=np.zeros((NG, NG)),
        global_grad=np.zeros(NG),
    )
    rot = Rotation.random(N_FRAMES, random_state=7).as_matrix()
    trans = rng.uniform(-0.4, 0.4, size=(N_FRAMES, 3))
    return jg, jl, z.reshape(-1), terms, rot, trans, prior


def _dense(jg, jl):
    m = N_FRAMES * ROWS
    big_jl = np.zeros((m, 6 * N_FRAMES))
    for i in range(N_FRAMES):
        big_jl[i * ROWS : (i + 1) * ROWS, 6 * i : 6 * i + 6] = jl[i]
    return jg.reshape(m, NG), big_jl


def _dense_prior(rot, trans, p, free):
    """`K` element by element: per pair of frames, each part's kernel times its maps."""
    phi = np.arctan2(trans[:, 1], trans[:, 0])
    turn = Rotation.from_euler("z", phi[:, None])
    back_r = (turn.inv() * Rotation.from_matrix(rot)).as_matrix()
    back_t = turn.inv().apply(trans)
    base = flange_from_base(rot, trans)
    spin = np.zeros((len(phi), 6, 6))
    spin[:, :3, :3] = spin[:, 3:, 3:] = turn.as_matrix()
    maps = [np.broadcast_to(np.eye(6), base.shape), base, base @ spin]

    def kernel(ra, ta, rb, tb):
        ang = (Rotation.from_matrix(ra).inv() * Rotation.from_matrix(rb)).magnitude()
        return (1.0 + np.sum((ta - tb) ** 2) / p[8] ** 2 + ang**2 / p[9] ** 2) ** -0.5

    n, f = len(phi), int(free.sum())
    K = np.zeros((n * f, n * f))
    for i in range(n):
        for j in range(n):
            k_fixed = kernel(rot[i], trans[i], rot[j], trans[j])
            k_turned = kernel(back_r[i], back_t[i], back_r[j], back_t[j])
            block = np.zeros((6, 6))
            for part in range(6):
                frame, cols = divmod(part, 2)
                k = k_turned if frame == 2 else k_fixed
                mi = maps[frame][i][:, 3 * cols : 3 * cols + 3]
                mj = maps[frame][j][:, 3 * cols : 3 * cols + 3]
                block += p[part] ** 2 * k * mi @ mj.T
            if i == j:
                block += np.diag(np.repeat(p[6:8] ** 2, 3))
            K[i * f : (i + 1) * f, j * f : (j + 1) * f] = block[free][:, free]
    return K


@pytest.mark.parametrize(
    "signals",
    [
        (0.3, 0.2, 0.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.3, 0.2, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, 0.3, 0.2),
        (0.1, 0.25, 0.2, 0.05, 0.15, 0.1),
    ],
    ids=["flange", "base", "turning", "all"],
)
def test_likelihood_and_sandwich_match_dense_formulas(signals: tuple[float, ...]) -> None:
    rng = np.random.default_rng(41)
    jg, jl, z, terms, rot, trans, prior = _linear_model(rng)
    geometry = pose_geometry(rot, trans)
    p = np.array([*signals, 0.15, 0.1, 0.5, 1.2])
    K = _Prior(geometry, terms.free)(p)
    np.testing.assert_allclose(K, _dense_prior(rot, trans, p, terms.free), rtol=1e-10, atol=1e-14)
    g, lj = _dense(jg, jl)
    sigma = np.eye(g.shape[0]) + lj @ K @ lj.T
    si = np.linalg.inv(sigma)
    fixed = g.T @ si @ g
    gls = np.linalg.solve(fixed, g.T @ si @ z)
    resid = z - g @ gls
    want = np.linalg.slogdet(sigma)[1] + np.linalg.slogdet(fixed)[1] + resid @ si @ resid
    got = _reml(K, _system(terms, np.arange(N_FRAMES)))
    assert got == pytest.approx(want, rel=1e-9, abs=1e-8)

    k0 = np.diag(np.tile(1.0 / prior, N_FRAMES))
    s0 = np.linalg.inv(np.eye(g.shape[0]) + lj @ k0 @ lj.T)
    s_inv = np.linalg.inv(g.T @ s0 @ g)
    estimator = s_inv @ g.T @ s0
    corr = geometry.correlations(p[8], p[9])
    np.testing.assert_allclose(
        _sandwich(terms, s_inv, p, corr, geometry),
        estimator @ sigma @ estimator.T,
        rtol=1e-8,
        atol=1e-12,
    )


def test_sandwich_is_the_model_covariance_under_the_independent_prior() -> None:
    rng = np.random.default_rng(42)
    _, _, _, terms, rot, trans, prior = _linear_model(rng)
    s_inv = np.linalg.inv(
        terms.U.sum(axis=0) - np.einsum("ngk,nkl,nhl->gh", terms.W, np.linalg.inv(terms.V), terms.W)
    )
    sd = 1.0 / np.sqrt(prior)
    p = np.array([0.0] * 6 + [sd[0], sd[3], 0.5, 1.0])
    geometry = pose_geometry(rot, trans)
    corr = geometry.correlations(p[8], p[9])
    np.testing.assert_allclose(_sandwich(terms, s_inv, p, corr, geometry), s_inv, rtol=1e-10)


def test_turning_frame_follows_a_turn_about_the_base_z_axis() -> None:
    """An error rigid with the links after the first joint: the same twist in the turning frame.

    Two poses that differ only by a turn about the base z axis are at turned distance 0, and a
    twist given in the turning frame moves each pose as that twist conjugated by the pose's
    turn about z (a finite motion, read back in the bundle's correction convention).
    """
    rng = np.random.default_rng(44)
    rot = Rotation.random(8, random_state=5)
    azimuth = np.linspace(-3.0, 3.0, 8)  # every quadrant
    radius, height = rng.uniform(0.2, 0.8, size=8), rng.uniform(-0.3, 0.6, size=8)
    trans = np.column_stack([radius * np.cos(azimuth), radius * np.sin(azimuth), height])
    turn = Rotation.from_euler("z", 0.8)
    rot2, trans2 = turn * rot, turn.apply(trans)
    geometry = pose_geometry(
        np.concatenate([rot.as_matrix(), rot2.as_matrix()]), np.concatenate([trans, trans2])
    )
    for d in geometry.turned:
        np.testing.assert_allclose(np.diag(d[:8, 8:]), 0.0, atol=1e-7)
    assert np.all(np.diag(geometry.dist[0][:8, 8:]) > 0.1)
    np.testing.assert_allclose(
        Rotation.from_matrix(turning_frames(trans)).as_euler("xyz")[:, 2], azimuth, atol=1e-12
    )
    xi = 1e-6 * rng.normal(size=6)
    spin = Rotation.from_euler("z", azimuth[:, None])
    # The motion: turn back by the azimuth, apply the twist about the base origin, turn again.
    step = spin * Rotation.from_rotvec(xi[:3]) * spin.inv()
    moved = step * rot
    moved_t = step.apply(trans) + spin.apply(xi[3:])
    # The bundle's correction: R exp(w), t + R v.
    w = (rot.inv() * moved).as_rotvec()
    v = rot.inv().apply(moved_t - trans)
    np.testing.assert_allclose(
        np.einsum("nij,j->ni", geometry.maps[2, :8], xi),
        np.column_stack([w, v]),
        rtol=1e-5,
        atol=1e-15,
    )


def _prepared(cell):
    """The frames of a simulated cell without joints (poses and detections only)."""
    return prepare_frames(
        setup=cell.setup,
        target=cell.scene.target,
        camera=cell.camera,
        base_T_flange=list(cell.base_T_flange),
        corners=list(cell.detections),
    )


def test_loose_advice_names_what_narrows_the_bar() -> None:
    """Camera views where the intrinsics hold most of a loose part; poses where the part stays
    loose without them (1-sigma 2 mm / 0.2 deg is loose)."""
    from handeye.calibration.assess import _loose_advice

    scene = kinematic_cell(
        rng=np.random.default_rng(5211),
        setup=Setup.EYE_IN_HAND,
        robot_model=UR5E,
        n_poses=12,
        pixel_noise_px=0.2,
    )
    fit = fit_prepared(_prepared(scene))
    assert fit.bundle is not None

    def advice(share: tuple[float, float], bar: tuple[float, float]) -> tuple[bool, bool]:
        text = _loose_advice(dataclasses.replace(fit.bundle, camera_share=share), bar)
        return "calibrate the intrinsics" in text, "add poses" in text

    assert advice((0.0, 0.9), (0.1, 5.0)) == (True, False)  # 5 mm x sqrt(0.1) = 1.6 mm
    assert advice((0.0, 0.6), (0.1, 5.0)) == (True, True)  # 3.2 mm left without the camera
    assert advice((0.1, 0.9), (0.5, 5.0)) == (True, True)  # the rotation is the poses'
    assert advice((0.0, 0.2), (0.1, 5.0)) == (False, True)
    assert advice((float("nan"), 0.0), (0.5, 1.0)) == (False, True)


COVERAGE_SEEDS = range(5200, 5205)
"""Seeds of the pose-only scenes (no test or benchmark uses 5200-5204)."""


def _pose_only_errors(setup: Setup, arm: object, seed: int) -> tuple[float, float, float, float]:
    cell = kinematic_cell(
        rng=np.random.default_rng(seed),
        setup=setup,
        robot_model=arm,
        n_poses=25,
        pixel_noise_px=0.2,
        robot_noise=RobotNoise(dh_length_sigma_m=2e-4, dh_angle_sigma_rad=float(np.deg2rad(0.02))),
    )
    fit = fit_prepared(_prepared(cell))
    assert fit.bundle is not None
    assert fit.bundle.robot_error_field is not None
    cov = fit.covariance
    return (
        fit.mount.translation_distance_to(cell.mount),
        float(np.sqrt(np.trace(cov[3:, 3:]))),
        fit.mount.rotation_angle_to(cell.mount),
        float(np.sqrt(np.trace(cov[:3, :3]))),
    )


@pytest.mark.slow
def test_pose_only_error_bar_covers_an_arms_dh_error() -> None:
    """Issue 20's scenes without joints or an arm named: the bar covers the physical mount.

    Both setups, five seeds each; issue 20's criterion (>= 80 % within 2 sigma, RMS error /
    sigma 0.6-1.5). Measured: translations within 2 sigma 10 of 10, RMS error / sigma 0.97
    (rotation 10 of 10, 0.73); without the lever coupling 9 of 10 and 1.15 (rotation 10 of 10,
    0.94); before the turning frame 7 of 10 and 1.59 (rotation 9 of 10, 1.15); with independent
    corrections only (the correlated model's weight 0) 4 of 10 and 9.0
    (rotation 7 of 10, 1.83).
    """
    rows = [
        _pose_only_errors(setup, arm, seed)
        for setup, arm in ((Setup.EYE_IN_HAND, UR5E), (Setup.EYE_TO_HAND, UR10E))
        for seed in COVERAGE_SEEDS
    ]
    z_trans = np.array([e / s for e, s, _, _ in rows])
    z_rot = np.array([e / s for _, _, e, s in rows])
    for z in (z_trans, z_rot):
        assert np.sum(z <= 2.0) >= 8, z
        assert 0.6 <= np.sqrt(np.mean(z**2)) <= 1.5, z


def test_verdict_and_documents_say_the_robot_error_field_is_in_the_1_sigma() -> None:
    cell = kinematic_cell(
        rng=np.random.default_rng(5210),
        setup=Setup.EYE_IN_HAND,
        robot_model=UR5E,
        n_poses=25,
        pixel_noise_px=0.2,
        robot_noise=RobotNoise(dh_length_sigma_m=2e-4, dh_angle_sigma_rad=float(np.deg2rad(0.02))),
    )
    cal = calibrate_prepared(_prepared(cell))
    bundle = cal.refinement
    assert isinstance(bundle, BundleResult)
    field = bundle.robot_error_field
    assert field is not None
    assert field.weight > 0.5
    assert "robot error modelled as a field over the poses" in cal.verdict
    doc = calibration_document(cal)
    block = doc["robot_error_field"]
    assert block["length_mm"] == pytest.approx(1e3 * field.length_m)
    assert block["base_mm"] == pytest.approx(1e3 * field.base_m)
    assert block["frames_fitted"] == sum(f.used for f in bundle.frames)


def test_lever_coupled_floors_each_parts_rotation_at_its_translation_over_the_lever() -> None:
    p = np.array([1e-6, 2e-4, 3e-4, 1e-4, 0.0, 5e-4, 1e-5, 1e-5, 0.5, 1.0])
    q = lever_coupled(p, 0.5)
    np.testing.assert_allclose(q[[0, 2, 4]], [4e-4, 3e-4, 1e-3])
    np.testing.assert_array_equal(q[[1, 3, 5, 6, 7, 8, 9]], p[[1, 3, 5, 6, 7, 8, 9]])


@pytest.mark.slow
def test_pose_only_rotation_bar_holds_what_the_translation_field_implies() -> None:
    """UR5e eye-in-hand without joints, seeds 700-711 (the lever coupling's development seeds;
    no benchmark uses them): the poses show the arm's error in translation and hardly in
    rotation, so the rotation parts alone leave the mount's rotation uncovered. Measured with
    the coupling: 12 of 12 rotations within 2 sigma, RMS error / sigma 1.20; without it 9 of 12,
    1.50.
    """
    rows = [_pose_only_errors(Setup.EYE_IN_HAND, UR5E, seed) for seed in range(700, 712)]
    z_rot = np.array([e / s for _, _, e, s in rows])
    assert np.sum(z_rot <= 2.0) >= 11, z_rot
    assert 0.6 <= np.sqrt(np.mean(z_rot**2)) <= 1.4, z_rot
