"""The simulator as a capture backend: re-created from its settings, same cell, same plan."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.data import load_dataset
from handeye.errors import InvalidInputError
from handeye.session import Backend, load_session, resume_capture, start_capture
from handeye.sim.backend import PlanKind, SimBackend, SimSettings, perturbed


def _backend(**overrides: object) -> SimBackend:
    values: dict[str, object] = {"setup": Setup.EYE_IN_HAND, "robot": "ur5e", "seed": 5}
    values.update(overrides)
    return SimBackend(SimSettings(**values))  # type: ignore[arg-type]


def test_sim_backend_is_recreated_from_its_meta_with_the_same_cell_and_plan() -> None:
    first = _backend()
    again = SimBackend.from_meta(first.meta(), where="session.json")
    assert again.scene.mount.is_close(first.scene.mount, rot_tol_rad=0.0, trans_tol_m=0.0)
    plan_a = list(itertools.islice(first.plan(max_attempts=10), 5))
    plan_b = list(itertools.islice(again.plan(max_attempts=10), 5))
    assert all(
        a.is_close(b, rot_tol_rad=0.0, trans_tol_m=0.0) for a, b in zip(plan_a, plan_b, strict=True)
    )
    # The plan aims with a guess that is off by the configured error, not with the truth.
    assert first.geometry.mount.translation_distance_to(first.scene.mount) > 1e-4
    assert first.robot_description.model == "ur5e"
    with pytest.raises(InvalidInputError, match="expected a simulator block of version 1"):
        SimBackend.from_meta({"backend": "sim", "sim": {"version": 9}}, where="x")


def test_sim_backend_sessions_record_joints_and_the_arm(tmp_path: Path) -> None:
    backend: Backend = _backend(robot="panda", realistic_noise=False)
    result = start_capture(backend, tmp_path / "s", n_poses=3, max_attempts=12)
    assert result.complete
    dataset = load_dataset(tmp_path / "s")
    assert dataset.robot is not None
    assert dataset.robot.model == "panda"
    model = dataset.robot.arm()
    for frame in dataset.frames:
        assert frame.joints_rad is not None
        assert len(frame.joints_rad) == model.n_joints
        fk = model.flange_pose(np.array(frame.joints_rad))
        assert fk.is_close(frame.base_T_flange, rot_tol_rad=1e-9, trans_tol_m=1e-9)
    more = resume_capture(
        SimBackend.from_meta(load_session(tmp_path / "s").meta, where="s"),
        tmp_path / "s",
        n_poses=4,
    )
    assert len(more.frames) == 4


def test_sim_backend_best_plan_is_reachable_and_in_view() -> None:
    backend = _backend(setup=Setup.EYE_TO_HAND, plan=PlanKind.BEST)
    plan = list(backend.plan(max_attempts=20))
    assert 20 <= len(plan) <= 60
    assert all(backend.scene.robot.is_reachable(p) for p in plan)
    assert all(backend.geometry.sees_target(p) for p in plan)


def test_sim_backend_guess_error_is_the_configured_size() -> None:
    pose = _backend().scene.mount
    moved = perturbed(pose, np.random.default_rng(0))
    assert moved.rotation_angle_to(pose) == pytest.approx(0.03)
    assert moved.translation_distance_to(pose) < 0.005 * np.sqrt(3) + 1e-12


@pytest.mark.parametrize(
    ("robot", "setup"), [("scara", Setup.EYE_IN_HAND), ("gantry", Setup.EYE_TO_HAND)]
)
def test_sim_backend_best_plan_of_a_planar_robot_beats_its_random_views(
    robot: str, setup: Setup
) -> None:
    # SCARA and gantry sessions take the next-best-pose order over their planar views too:
    # at the truth, 8 planned views predict a smaller mount covariance on the axes the motion
    # determines than the first 8 random ones (the open axes keep the planner's weak prior).
    from handeye.planning.nbv import predicted_mount_covariance
    from handeye.sim.scene import view_geometry

    best = _backend(robot=robot, setup=setup, plan=PlanKind.BEST)
    random = _backend(robot=robot, setup=setup, plan=PlanKind.RANDOM)
    planned = list(itertools.islice(best.plan(max_attempts=30), 8))
    drawn = list(itertools.islice(random.plan(max_attempts=30), 8))
    assert len(planned) == len(drawn) == 8
    truth = view_geometry(best.scene)
    with_plan = np.diag(predicted_mount_covariance(truth, planned))
    with_draws = np.diag(predicted_mount_covariance(truth, drawn))
    determined = with_draws < 1e-4  # rad^2 / m^2: the weak prior is 1
    assert determined.sum() >= 3
    assert np.sum(np.log(with_plan[determined])) < np.sum(np.log(with_draws[determined]))
    with pytest.raises(InvalidInputError, match="the adaptive plan needs its goal"):
        _backend(robot=robot, setup=setup, plan=PlanKind.ADAPTIVE).plan(max_attempts=5)


def test_sim_backend_planar_sessions_recorded_before_the_planned_best_replay_their_views() -> None:
    settings = SimSettings(setup=Setup.EYE_IN_HAND, robot="scara", seed=5, plan=PlanKind.BEST)
    meta = settings.to_meta()
    assert meta["planar_best"] == "nbv"
    old = {k: v for k, v in meta.items() if k != "planar_best"}
    replayed = SimBackend(SimSettings.from_meta(old, where="session.json: meta.sim"))
    assert replayed.sim_settings.planar_best == "views"
    drawn = list(
        itertools.islice(_backend(robot="scara", plan=PlanKind.RANDOM).plan(max_attempts=9), 6)
    )
    again = list(itertools.islice(replayed.plan(max_attempts=9), 6))
    assert all(
        a.is_close(b, rot_tol_rad=1e-12, trans_tol_m=1e-12)
        for a, b in zip(drawn, again, strict=True)
    )
    with pytest.raises(InvalidInputError, match="planar_best: expected 'nbv' or 'views'"):
        SimSettings(setup=Setup.EYE_IN_HAND, robot="scara", seed=5, planar_best="best")
