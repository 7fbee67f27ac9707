"""Pose plans: the configured sampler one draw at a time, look-at views aimed with a guess."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.planning import (
    LookAtPlanner,
    PoseSamplingConfig,
    ViewGeometry,
    WorkspaceBounds,
    sample_from_config,
    sampled_plan,
)
from handeye.sim import make_sim_scene, target_outline


def test_plans_sampled_plan_draws_as_the_sampler_and_stops_at_max_attempts() -> None:
    config = PoseSamplingConfig(
        bounds=WorkspaceBounds.from_limits((0.2, 0.6), (-0.3, 0.3), (0.2, 0.5)),
        look_at_point_m=np.array([0.4, 0.0, 0.0]),
        n_poses=4,
        max_attempts=9,
        seed=42,
    )
    plan = list(sampled_plan(config))
    assert len(plan) == 9
    expected = sample_from_config(config, rng=config.rng(), n_poses=9)
    assert all(
        a.is_close(b, rot_tol_rad=0.0, trans_tol_m=0.0) for a, b in zip(plan, expected, strict=True)
    )
    # The module's regression value (README bounds, seed 42), in metres.
    assert plan[0].translation == pytest.approx([0.50958, -0.03667, 0.45758], abs=1e-5)


def _planner(setup: Setup) -> tuple[LookAtPlanner, object]:
    scene = make_sim_scene(rng=np.random.default_rng(7), setup=setup)
    target = scene.target
    geometry = ViewGeometry(
        setup=setup,
        camera=scene.camera_model,
        object_points=target.object_points(np.arange(target.n_corners)),
        mount=scene.mount,
        target_pose=scene.target_pose,
        visibility_points=target_outline(target),
    )
    outline = target_outline(target)
    centre = 0.5 * (outline.min(axis=0) + outline.max(axis=0))
    return LookAtPlanner(
        geometry=geometry, target_centre_m=centre, present_at_m=scene.look_at_point
    ), scene


@pytest.mark.parametrize("setup", [Setup.EYE_IN_HAND, Setup.EYE_TO_HAND])
def test_plans_look_at_views_are_predicted_in_view(setup: Setup) -> None:
    planner, scene = _planner(setup)
    rng = np.random.default_rng(1)
    stream = planner.views(rng)
    views = [next(stream) for _ in range(6)]
    assert len(views) == 6
    assert all(planner.geometry.sees_target(v, margin_px=40.0) for v in views)
    best = planner.best_plan(rng, reachable=scene.robot.is_reachable, n_poses=4, n_candidates=12)
    assert len(best) == 4
    assert all(scene.robot.is_reachable(p) for p in best)


def test_plans_eye_to_hand_needs_the_presenting_point() -> None:
    planner, _ = _planner(Setup.EYE_TO_HAND)
    with pytest.raises(InvalidInputError, match="eye-to-hand needs present_at_m"):
        LookAtPlanner(geometry=planner.geometry, target_centre_m=np.zeros(3))
    assert isinstance(planner.draw(np.random.default_rng(0)), Pose)
