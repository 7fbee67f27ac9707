"""Tests of the shared robot chain, pose means and frame checks (`handeye.solvers.chain`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.errors import DegenerateMotionError, InvalidInputError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.solvers import (
    MIN_FRAMES,
    pnp_candidates,
    refine_reprojection,
    resolve_pnp,
    solve_bundle,
    solve_classic,
    solve_robot_world,
)
from handeye.solvers.chain import (
    camera_T_target_from_chain,
    chain_poses,
    consensus_pose,
    mean_pose,
    median_pose,
    require_equal_lengths,
    require_frames,
    target_poses,
)
from helpers import assert_pose_close


def _scene(setup: Setup, n_frames: int = 4) -> SyntheticScene:
    return make_scene(
        SceneConfig(setup=setup, n_frames=n_frames, pixel_noise_px=0.0),
        rng=np.random.default_rng(5),
    )


def test_chain_require_frames_raises_with_message_and_attributes() -> None:
    require_frames(MIN_FRAMES, what="frames")
    with pytest.raises(
        DegenerateMotionError, match=r"^refinement: expected >= 3 frames with corners, got 2$"
    ) as info:
        require_frames(2, what="frames with corners", context="refinement")
    assert info.value.n_pairs == 1
    assert info.value.rotation_spread_rad == 0.0
    with pytest.raises(
        DegenerateMotionError, match=r"^expected >= 1 poses, got 0; add some$"
    ) as info:
        require_frames(0, what="poses", hint="add some", minimum=1)
    assert info.value.n_pairs == 0


def test_chain_require_equal_lengths_names_both_sequences() -> None:
    require_equal_lengths([1, 2], "ab", other_name="detections")
    with pytest.raises(
        InvalidInputError, match="base_T_flange and detections: expected equal lengths, got 2 and 3"
    ):
        require_equal_lengths([1, 2], "abc", other_name="detections")


SOLVERS_WITH_TWO_FRAMES: dict[str, Callable[[SyntheticScene], object]] = {
    "classic": lambda s: solve_classic(
        s.base_T_flange[:2], s.camera_T_target_true[:2], setup=s.setup, method="PARK"
    ),
    "robot-world": lambda s: solve_robot_world(
        s.base_T_flange[:2], s.camera_T_target_true[:2], setup=s.setup
    ),
    "pnp-branches": lambda s: resolve_pnp(
        s.setup, s.base_T_flange[:2], [pnp_candidates(s.camera, d) for d in s.detections[:2]]
    ),
    "hybrid": lambda s: refine_reprojection(
        setup=s.setup,
        base_T_flange=s.base_T_flange[:2],
        detections=s.detections[:2],
        camera=s.camera,
        init_mount=s.mount,
    ),
    "bundle": lambda s: solve_bundle(
        setup=s.setup,
        base_T_flange=s.base_T_flange[:2],
        observations=s.detections[:2],
        camera=s.camera,
        init_mount=s.mount,
    ),
}


@pytest.mark.parametrize("solver", sorted(SOLVERS_WITH_TWO_FRAMES))
def test_chain_every_solver_needs_min_frames(solver: str) -> None:
    scene = _scene(Setup.EYE_IN_HAND)
    with pytest.raises(DegenerateMotionError, match=f"expected >= {MIN_FRAMES} ") as info:
        SOLVERS_WITH_TWO_FRAMES[solver](scene)
    assert info.value.n_pairs == 1
    assert info.value.rotation_spread_rad == 0.0


@pytest.mark.parametrize("setup", list(Setup))
def test_chain_prediction_inverts_the_per_frame_target_poses(setup: Setup) -> None:
    scene = _scene(setup)
    for flange, truth in zip(scene.base_T_flange, scene.camera_T_target_true, strict=True):
        c = camera_T_target_from_chain(setup, scene.mount, scene.target_pose, flange)
        assert_pose_close(c, truth, rot_tol_rad=1e-10, trans_tol_m=1e-10)
    ys = target_poses(setup, scene.base_T_flange, scene.camera_T_target_true, scene.mount)
    for y in ys:
        assert_pose_close(y, scene.target_pose, rot_tol_rad=1e-10, trans_tol_m=1e-10)
    chain = chain_poses(setup, scene.base_T_flange)
    expected = (
        scene.base_T_flange[0] if setup is Setup.EYE_IN_HAND else scene.base_T_flange[0].inverse()
    )
    assert_pose_close(chain[0], expected, rot_tol_rad=0.0, trans_tol_m=0.0)


def test_chain_pose_means_differ_in_their_translation_centre() -> None:
    rotations = [Pose.from_rotvec([0.0, 0.0, a], np.zeros(3)).rotation for a in (0.0, 0.1, 0.5)]
    poses = [
        Pose(r, np.array([x, 0.0, 0.0])) for r, x in zip(rotations, (0.0, 1.0, 5.0), strict=True)
    ]
    np.testing.assert_allclose(mean_pose(poses).translation, [2.0, 0.0, 0.0])
    np.testing.assert_allclose(consensus_pose(poses).translation, [1.0, 0.0, 0.0])
    median = median_pose(poses)
    np.testing.assert_allclose(median.translation, [1.0, 0.0, 0.0])
    # The medoid is an input rotation (the middle one); the chordal mean lies between them.
    assert median.rotation_angle_to(poses[1]) < 1e-12
    assert mean_pose(poses).rotation_angle_to(poses[1]) > 0.05
