"""The 1-sigma stopping rule: it judges the solve the result reports, and its advice predicts."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from handeye.calibration import DEFAULT_OPTIONS, CalibrationOptions, Solver, calibrate_dataset
from handeye.choices import Setup
from handeye.data import Dataset, Frame, save_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.planning.advice import SigmaGoal, advise, goal_advice
from handeye.session import SessionStatus, start_capture
from handeye.session.stopping import SigmaStopRule, sigma_check
from handeye.sim.backend import PlanKind, SimBackend, SimSettings
from handeye.sim.cells import determined_truth
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.targets import Detection, target_from_dict


def _dataset(setup: Setup, seed: int = 1, n_frames: int = 8):
    config = SceneConfig(
        setup=setup,
        n_frames=n_frames,
        pixel_noise_px=0.3,
        robot_trans_noise_m=5e-5,
        robot_rot_noise_rad=1e-4,
    )
    scene = make_scene(config, rng=np.random.default_rng(seed))
    frames = tuple(
        Frame(base_T_flange=p, corners=d)
        for p, d in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    dataset = Dataset(
        setup=setup, target=target_from_dict(scene.target_dict), camera=scene.camera, frames=frames
    )
    return scene, dataset


def _observe(scene, base_T_flange: Pose, rng: np.random.Generator) -> Frame:
    """A frame at a flange pose, observed through the scene's true mount and target pose."""
    if scene.setup is Setup.EYE_IN_HAND:
        view = (base_T_flange @ scene.mount).inverse() @ scene.target_pose
    else:
        view = scene.mount.inverse() @ base_T_flange @ scene.target_pose
    pixels = scene.camera.project_target(view, scene.object_points)
    pixels = pixels + rng.normal(0.0, 0.3, pixels.shape)
    ids = np.arange(len(scene.object_points))
    return Frame(base_T_flange=base_T_flange, corners=Detection(ids, pixels, scene.object_points))


def _worst(cal, goal: SigmaGoal) -> float:
    return float(np.nanmax(goal.ratios(cal.std_rotation_rad, cal.std_translation_m)))


def test_stopping_goal_needs_a_number_above_zero():
    with pytest.raises(InvalidInputError, match="expected a translation or rotation goal"):
        SigmaGoal()
    with pytest.raises(InvalidInputError, match=r"translation, m\): expected a number > 0, got -1"):
        SigmaGoal(translation_m=-1.0)
    with pytest.raises(InvalidInputError, match="expected a finite number > 0, got nan"):
        SigmaGoal(rotation_rad=math.nan)
    goal = SigmaGoal(translation_m=1e-4)
    assert SigmaGoal.from_dict(goal.as_dict(), where="x") == goal
    with pytest.raises(InvalidInputError, match="stop_when: expected a 'sigma' stopping rule"):
        SigmaGoal.from_dict({"rule": "count"}, where="stop_when")


@pytest.mark.parametrize("solver", [Solver.OPENCV, Solver.HYBRID, Solver.REPROJECTION])
def test_stopping_rule_refuses_solvers_without_a_one_sigma(solver):
    with pytest.raises(
        InvalidInputError, match=rf"reports a 1-sigma \(bundle\), got {solver.value}"
    ):
        SigmaStopRule(SigmaGoal(translation_m=1e-4), CalibrationOptions(solver=solver))


@pytest.mark.parametrize("setup", [Setup.EYE_IN_HAND, Setup.EYE_TO_HAND])
def test_stopping_check_compares_the_verdicts_one_sigma_with_the_goal(setup):
    _scene, dataset = _dataset(setup, n_frames=12)
    cal = calibrate_dataset(dataset)
    assert cal.level.value == "GOOD"
    # The verdict's number: the root sum of squares over the axes.
    worst_t = float(np.linalg.norm(cal.std_translation_m))
    worst_r = float(np.linalg.norm(cal.std_rotation_rad))
    assert f"mount known to {1000 * worst_t:.2f} mm" in cal.verdict
    met = sigma_check(cal, SigmaGoal(translation_m=worst_t * 1.01, rotation_rad=worst_r * 1.01), 8)
    assert met.reached
    assert met.values["translation_sigma_m"] == pytest.approx(list(cal.std_translation_m))
    # A goal just below the translation 1-sigma is not met, whatever the rotation.
    short = sigma_check(cal, SigmaGoal(translation_m=worst_t * 0.99), 8)
    assert not short.reached
    assert "not yet" in short.summary
    assert goal_advice(cal, SigmaGoal(translation_m=worst_t * 1.01)) == ()


@pytest.mark.parametrize("setup", [Setup.EYE_IN_HAND, Setup.EYE_TO_HAND])
def test_stopping_check_waits_for_a_good_verdict(setup):
    # 8 frames: the solve says CHECK (it doubts its answer), so a goal its 1-sigma meets is
    # not reached yet.
    _scene, dataset = _dataset(setup, n_frames=8)
    cal = calibrate_dataset(dataset)
    assert cal.level.value == "CHECK"
    generous = SigmaGoal(translation_m=1.0, rotation_rad=1.0)
    check = sigma_check(cal, generous, 8)
    assert not check.reached
    assert "the verdict is CHECK, not GOOD" in check.summary


@pytest.mark.parametrize("setup", [Setup.EYE_IN_HAND, Setup.EYE_TO_HAND])
def test_stopping_advice_predicts_what_the_advised_view_does(setup):
    # 15 frames: with fewer, the fitted noise levels and the jackknife inflation of the
    # reported 1-sigma move by more than one view changes it.
    scene, dataset = _dataset(setup, n_frames=15)
    cal = calibrate_dataset(dataset)
    goal = SigmaGoal(
        translation_m=0.5 * float(np.linalg.norm(cal.std_translation_m)),
        rotation_rad=0.5 * float(np.linalg.norm(cal.std_rotation_rad)),
    )
    advice = advise(cal, goal)
    assert advice is not None
    assert advice.predicted_ratio < advice.worst_ratio
    # Take the advised view (observed through the true cell) and solve again: the model's
    # 1-sigma moves as predicted. The jackknives' inflation is not predicted (a view unlike
    # the others can switch it on), so it is divided out here (it scales the variances).
    moved = dataclasses.replace(
        dataset,
        frames=(*dataset.frames, _observe(scene, advice.base_T_flange, np.random.default_rng(5))),
    )
    again = calibrate_dataset(moved)
    rot_factor, trans_factor = np.sqrt(again.refinement.covariance_inflation)
    model = goal.ratios(again.std_rotation_rad / rot_factor, again.std_translation_m / trans_factor)
    assert float(np.nanmax(model)) == pytest.approx(advice.predicted_ratio, rel=0.1)
    lines = goal_advice(cal, goal)
    assert lines[0].startswith("goal not reached (1-sigma <= ")
    assert lines[1].startswith(f"most help: {advice.words}")


def test_stopping_rule_answers_on_every_frame_count_and_stops_at_the_first_that_meets(tmp_path):
    # Grow one session folder frame by frame (seed 2323, used by no other test) and ask the
    # rule after each frame. Its answer must be the goal judged on a solve of those frames,
    # on every count (not only on some), so the first "reached" is the first count whose
    # reported 1-sigma meets the goal.
    scene, dataset = _dataset(Setup.EYE_IN_HAND, seed=2323, n_frames=16)
    counts = range(11, 17)
    cals = {
        n: calibrate_dataset(dataclasses.replace(dataset, frames=dataset.frames[:n]))
        for n in counts
    }
    rss = {n: float(np.linalg.norm(cal.std_translation_m)) for n, cal in cals.items()}
    good = {n: cal.level.value == "GOOD" for n, cal in cals.items()}

    # The goal lies between the 1-sigma of the first GOOD count after the first that beats
    # every GOOD count before it, and the best one before it.
    def best_before(m: int) -> float:
        return min((rss[n] for n in counts if n < m and good[n]), default=math.inf)

    beats = [m for m in counts if m > counts[0] + 1 and good[m] and rss[m] < best_before(m)]
    assert beats
    assert math.isfinite(best_before(beats[0]))
    target = beats[0]
    goal = SigmaGoal(translation_m=0.5 * (rss[target] + best_before(target)))
    expected = {n: good[n] and rss[n] <= goal.translation_m for n in counts}
    first = min(n for n in counts if expected[n])
    assert first == target
    rule = SigmaStopRule(goal, min_frames=5)
    answers = {}
    for n in counts:
        folder = tmp_path / f"n{n}"
        save_dataset(dataclasses.replace(dataset, frames=dataset.frames[:n]), folder)
        answers[n] = rule.check(folder).reached
    assert answers == expected
    # The stop's solve is the one the result reports, and it is right within its own 1-sigma.
    cal = rule.calibration_for(tmp_path / "n16", 16)
    assert cal is not None
    err_m = np.linalg.norm(cal.mount.translation - scene.mount.translation)
    assert err_m <= 3.0 * float(np.linalg.norm(cal.std_translation_m))


@pytest.mark.slow
def test_stopping_sim_session_stops_at_the_goal_and_reports_that_solve(tmp_path):
    backend = SimBackend(
        SimSettings(setup=Setup.EYE_IN_HAND, robot="ur5e", seed=0, plan=PlanKind.BEST)
    )
    goal = SigmaGoal(translation_m=1e-4, rotation_rad=math.radians(0.01))
    # From 10 frames on: with fewer the verdict is CHECK here (docs/cli.md), so no earlier
    # frame count could stop the session; asking there only costs solves.
    rule = SigmaStopRule(goal, min_frames=10)
    result = start_capture(backend, tmp_path / "s", n_poses=30, max_attempts=60, stop_rule=rule)
    assert result.status is SessionStatus.GOAL_REACHED
    n = len(result.frames)
    assert 10 <= n < 30
    cal = rule.calibration_for(result.folder, n)
    assert cal is not None
    # Never above the goal: the reported solve meets it (the verdict's root sum of squares) ...
    assert float(np.linalg.norm(cal.std_translation_m)) <= 1e-4
    assert float(np.linalg.norm(cal.std_rotation_rad)) <= math.radians(0.01)
    # ... and solving the folder again gives that same answer.
    from handeye.data import load_dataset

    dataset = load_dataset(result.folder)
    # The stop is the first count that meets the goal: one frame fewer did not.
    fewer = calibrate_dataset(dataclasses.replace(dataset, frames=dataset.frames[: n - 1]))
    assert not sigma_check(fewer, goal, n - 1).reached
    again = calibrate_dataset(dataset)
    np.testing.assert_allclose(again.std_translation_m, cal.std_translation_m, rtol=1e-6)
    np.testing.assert_allclose(again.mount.translation, cal.mount.translation, rtol=0, atol=1e-9)
    # The goal is met in fact, not only in the reported 1-sigma: against the mount the
    # simulated data determine (the arm's DH error folded in), each axis is within 2x the goal
    # and the error within 3 of its RSS 1-sigma.
    scene = backend.scene
    truth, _ = determined_truth(
        scene.setup, scene.robot.model, scene.robot.true_model, scene.mount, scene.target_pose
    )
    err_m = cal.mount.translation - truth.translation
    err_rad = Pose(cal.mount.rotation @ truth.rotation.T, np.zeros(3)).rotvec
    assert np.all(np.abs(err_m) <= 2.0 * goal.translation_m), err_m
    assert np.all(np.abs(err_rad) <= 2.0 * goal.rotation_rad), err_rad
    assert np.linalg.norm(err_m) <= 3.0 * float(np.linalg.norm(cal.std_translation_m))
    assert np.linalg.norm(err_rad) <= 3.0 * float(np.linalg.norm(cal.std_rotation_rad))


def test_stopping_goal_is_not_reached_while_a_mount_parameter_is_open():
    # A SCARA (rotations about one axis only) leaves flange_T_camera.translation_z open: its
    # 1-sigma is not finite, so no goal on the translation can be met, however generous.
    from handeye.kinematics.scara import EPSON_GX4_C351S
    from handeye.sim.cells import motion_cell
    from handeye.sim.planar import planar_board

    cell = motion_cell(rng=np.random.default_rng(0), setup=Setup.EYE_IN_HAND, robot=EPSON_GX4_C351S)
    frames = tuple(
        Frame(base_T_flange=p, corners=d)
        for p, d in zip(cell.base_T_flange, cell.detections, strict=True)
    )
    dataset = Dataset(setup=cell.setup, target=planar_board(), camera=cell.camera, frames=frames)
    cal = calibrate_dataset(dataset)
    generous = SigmaGoal(translation_m=1.0)
    check = sigma_check(cal, generous, len(frames))
    assert not check.reached
    assert "leave a mount parameter open" in check.summary
    lines = goal_advice(cal, generous)
    assert "flange_T_camera.translation_z" in lines[0]
    assert lines[1].startswith("fix: ")
    assert "--prior base_T_target.translation_z=" in lines[1]
    # A rotation-only goal does not depend on the open translation.
    assert (
        sigma_check(cal, SigmaGoal(rotation_rad=1.0), len(frames)).values["level"]
        == cal.level.value
    )


def test_a_goal_below_what_the_targets_tolerance_allows_is_named_unreachable() -> None:
    # A target known to 0.01 %: the robot's motion measures its size far less well than that,
    # so the size's share of the 1-sigma stays whatever frames come in.
    _, dataset = _dataset(Setup.EYE_IN_HAND, seed=2325, n_frames=12)
    tight = dataclasses.replace(
        DEFAULT_OPTIONS, bundle=dataclasses.replace(DEFAULT_OPTIONS.bundle, target_scale_std=1e-4)
    )
    cal = calibrate_dataset(dataset, tight)
    assert cal.bundle is not None
    assert cal.bundle.target_scale is not None
    assert cal.bundle.target_scale.used_std > 0.9e-4
    shared = np.sqrt(np.diag(np.asarray(cal.bundle.shared_covariance)))
    goal = SigmaGoal(translation_m=0.5 * float(np.linalg.norm(shared[3:])))
    check = sigma_check(cal, goal, 12)
    assert not check.reached
    assert "not reachable while the target's size is known only to its tolerance" in check.summary
    # A printed target's 0.2 %: the robot's motion measures the size better than that, and
    # more frames shrink its share: the same goal is only "not yet".
    other = calibrate_dataset(dataset)
    assert other.bundle is not None
    assert other.bundle.target_scale is not None
    assert other.bundle.target_scale.used_std < 0.9 * 0.002
    assert "not reachable" not in sigma_check(other, goal, 12).summary
