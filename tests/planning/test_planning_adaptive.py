"""The adaptive plan: its prediction of the solve's covariance, the work-point goal, the plan."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from handeye.calibration import calibrate_dataset
from handeye.choices import Setup
from handeye.data import Dataset, load_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.planning import adaptive
from handeye.planning.advice import SigmaGoal, WorkPointGoal, stop_goal_from_dict
from handeye.session import start_capture
from handeye.sim.backend import PlanKind, SimBackend, SimSettings
from handeye.solvers.bundle._honesty import jackknife_covariance


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[SimBackend, Dataset]:
    """16 frames of the simulated UR5e eye-in-hand cell (joints recorded, DH error)."""
    backend = SimBackend(
        SimSettings(setup=Setup.EYE_IN_HAND, robot="ur5e", seed=1, plan=PlanKind.BEST)
    )
    folder = tmp_path_factory.mktemp("adaptive") / "s"
    start_capture(backend, folder, n_poses=16, max_attempts=48)
    return backend, load_dataset(folder)


def _first(dataset: Dataset, n: int) -> Dataset:
    return dataclasses.replace(dataset, frames=dataset.frames[:n])


def _model_sigma(cal: object, *, own: bool = False) -> np.ndarray:
    """The solve's per-axis 1-sigma before the jackknife's inflation (of the frames' part;
    the part every frame shares, target size and intrinsics, is not inflated; `own`: left
    out)."""
    bundle = cal.bundle  # type: ignore[attr-defined]
    f_rot, f_trans = bundle.covariance_inflation
    own_only = own
    shared = np.diag(np.asarray(bundle.shared_covariance))
    own = np.diag(np.asarray(bundle.covariance)) - shared
    factor = np.array([f_rot] * 3 + [f_trans] * 3)
    return np.sqrt(own / factor + (0.0 if own_only else shared))


def test_frame_informations_add_up_to_the_reduced_information(
    session: tuple[SimBackend, Dataset],
) -> None:
    backend, dataset = session
    cal = calibrate_dataset(_first(dataset, 12))
    estimate = adaptive.estimate_from(cal, backend.geometry)
    assert estimate is not None
    assert estimate.arm is not None
    assert estimate.kinematics
    from handeye.quality.covariance import predicted_detections
    from handeye.solvers.bundle import ChainAt

    g = estimate.geometry
    detections = predicted_detections(
        g.setup, g.mount, g.target_pose, estimate.kept, g.camera, g.object_points
    )
    chain = ChainAt(
        setup=g.setup,
        mount=g.mount,
        target_pose=g.target_pose,
        base_T_flange=estimate.kept,
        detections=[d for d in detections if d is not None],
        camera=g.camera,
        robot=estimate.arm,
        joints_rad=estimate.kept_joints,
        kinematics=estimate.kinematics,
    )
    frames, prior = chain.frame_informations(estimate.noise)
    whole = chain.reduced_information(estimate.noise)
    assert frames.shape == (len(estimate.kept), *whole.shape)
    assert np.any(prior != 0)  # the kinematic entries carry their prior
    np.testing.assert_allclose(
        frames.sum(axis=0) + prior, whole, rtol=1e-9, atol=1e-9 * np.abs(whole).max()
    )


def test_expected_jackknife_is_the_mean_of_the_bundles_jackknife_on_a_linear_model() -> None:
    # Frames of a linear-Gaussian model, two of them carrying most of the information about
    # some parameters (large leverage), the gradients at the optimum drawn as the model says.
    rng = np.random.default_rng(5)
    p, n = 8, 5
    frames = []
    for k in range(n):
        a = rng.normal(size=(12, p)) * (10.0 if k < 2 else 1.0) ** np.linspace(0, 1, p)
        frames.append(a.T @ a)
    si = np.array(frames)
    total = si.sum(axis=0)
    expected = adaptive.expected_jackknife(si, total)
    inv = np.linalg.inv(total)
    chol = [np.linalg.cholesky(s) for s in si]
    draws = []
    for _ in range(4000):
        g = np.array([c @ rng.normal(size=p) for c in chol])
        b = g - si @ (inv @ g.sum(axis=0))
        draws.append(jackknife_covariance(si, b)[:6, :6])
    mean = np.mean(draws, axis=0)
    spread = np.std([np.trace(d) for d in draws]) / math.sqrt(len(draws))
    assert abs(np.trace(mean) - np.trace(expected)) < 4 * spread
    # and it exceeds the model's variance: the jackknife's own excess under leverage
    assert np.trace(expected) > 1.2 * np.trace(inv[:6, :6])


def test_the_prediction_of_one_more_view_matches_the_solve(
    session: tuple[SimBackend, Dataset],
) -> None:
    backend, dataset = session
    before, after = calibrate_dataset(_first(dataset, 12)), calibrate_dataset(_first(dataset, 13))
    assert before.bundle is not None
    assert after.bundle is not None
    kinds = {c.bundle.robot_calibration.kind for c in (before, after)}  # type: ignore[union-attr]
    assert len(kinds) == 1  # the same kinematic model on both sides
    estimate = adaptive.estimate_from(before, backend.geometry)
    assert estimate is not None
    # the model part only: a misfit of zero switches the jackknife's inflation off
    estimate = dataclasses.replace(estimate, misfit=(0.0, 0.0))
    frame = dataset.frames[12]
    cov, seen = adaptive.predicted_covariances(estimate, [frame.base_T_flange], [frame.joints_rad])
    assert seen == [0]
    # The frames' own part (the target size's share every frame has is added unchanged).
    predicted = np.sqrt(np.diag(cov[0]) - np.diag(estimate.shared))
    solved = _model_sigma(after, own=True)
    now = _model_sigma(before, own=True)
    assert np.linalg.norm(solved[3:]) < 0.97 * np.linalg.norm(now[3:])  # the view helps
    np.testing.assert_allclose(np.linalg.norm(predicted[3:]), np.linalg.norm(solved[3:]), rtol=0.05)
    np.testing.assert_allclose(np.linalg.norm(predicted[:3]), np.linalg.norm(solved[:3]), rtol=0.05)


def test_work_point_error_is_the_rms_displacement_of_the_point() -> None:
    rng = np.random.default_rng(11)
    a = rng.normal(size=(6, 6)) * np.array([1e-4] * 3 + [1e-4] * 3)
    cov = a @ a.T
    mount = Pose.from_rotvec([0.3, -0.2, 1.1], [0.05, 0.02, 0.1])
    goal = WorkPointGoal(error_m=1e-4, point_m=(0.02, -0.01, 0.4))
    # Monte Carlo: X_true = (Exp(w) R, t + v), the point mapped through both
    p = np.asarray(goal.point_m)
    draws = rng.multivariate_normal(np.zeros(6), cov, size=20000)
    moved = [
        Pose.from_rotvec(d[:3], np.zeros(3)).rotation @ (mount.rotation @ p)
        + mount.translation
        + d[3:]
        for d in draws
    ]
    rms = math.sqrt(np.mean(np.sum((np.array(moved) - mount.apply(p[None])[0]) ** 2, axis=1)))
    assert goal.error(mount, cov) == pytest.approx(rms, rel=0.03)
    assert goal.ratio(mount, cov) == pytest.approx(goal.error(mount, cov) / 1e-4)
    assert stop_goal_from_dict(goal.as_dict(), where="w") == goal
    assert stop_goal_from_dict(SigmaGoal(translation_m=1e-4).as_dict(), where="s") == SigmaGoal(
        translation_m=1e-4
    )
    with pytest.raises(InvalidInputError, match=r"work point: expected 3 finite"):
        WorkPointGoal(error_m=1e-4, point_m=(0.0, math.nan, 0.4))
    with pytest.raises(
        InvalidInputError, match=r"w: work point error \(m\): expected a number > 0"
    ):
        stop_goal_from_dict({"rule": "work_point", "error_m": -1, "point_m": [0, 0, 1]}, where="w")
    with pytest.raises(InvalidInputError, match=r"w: point_m: expected 3 numbers"):
        stop_goal_from_dict({"rule": "work_point", "error_m": 1e-4, "point_m": "123"}, where="w")
    with pytest.raises(InvalidInputError, match=r"work point error \(m\): expected a finite"):
        WorkPointGoal(error_m=None, point_m=(0.0, 0.0, 0.4))  # type: ignore[arg-type]


def test_a_failing_prediction_never_ends_the_capture(caplog: pytest.LogCaptureFixture) -> None:
    poses = [Pose.from_rotvec([0.0, 0.0, 0.1 * k], [0.4, 0.0, 0.3]) for k in range(3)]

    def broken() -> None:
        msg = "solver exploded"
        raise RuntimeError(msg)

    plan = adaptive.AdaptivePlan(poses, goal=SigmaGoal(translation_m=1e-4), latest=broken)
    taken = list(plan)
    assert taken == poses  # the pool's order, every pose once
    assert "prediction failed" in caplog.text
