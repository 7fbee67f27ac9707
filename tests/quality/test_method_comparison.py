"""Agreement between closed-form methods."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.choices import Method, Setup
from handeye.errors import SolverError
from handeye.geometry import Pose
from handeye.quality import method_agreement
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers import MethodComparison, MethodOutcome, pnp_candidates, solve_all
from handeye.solvers.results import EyeInHandResult


def test_compare_methods_noise_free_agree_without_warnings() -> None:
    scene = make_scene(SceneConfig(pixel_noise_px=0.0), rng=np.random.default_rng(1))
    comparison = solve_all(scene.base_T_flange, scene.camera_T_target_true, setup=Setup.EYE_IN_HAND)
    agreement = method_agreement(comparison)
    assert len(agreement.deviations) == 7
    assert agreement.max_pairwise_rotation_rad < 1e-9
    assert agreement.max_pairwise_translation_m < 1e-9
    assert agreement.warnings == ()
    assert agreement.median_mount.is_close(scene.mount, rot_tol_rad=1e-9, trans_tol_m=1e-9)


def test_compare_methods_warns_when_methods_spread() -> None:
    scene = make_scene(SceneConfig(pixel_noise_px=1.0), rng=np.random.default_rng(3))
    cams = [pnp_candidates(scene.camera, d).best for d in scene.detections]
    comparison = solve_all(scene.base_T_flange, cams, setup=Setup.EYE_IN_HAND)
    agreement = method_agreement(comparison, trans_warn_m=1e-4)
    assert agreement.max_pairwise_translation_m > 1e-4
    assert len(agreement.warnings) == 1
    assert agreement.warnings[0].startswith("methods disagree by up to")
    worst = max(agreement.deviations, key=lambda d: d.translation_deviation_m)
    pairwise = [
        a.mount.translation_distance_to(b.mount)
        for a in agreement.deviations
        for b in agreement.deviations
    ]
    assert agreement.max_pairwise_translation_m == pytest.approx(max(pairwise))
    assert worst.translation_deviation_m <= agreement.max_pairwise_translation_m


def _result(angle: float) -> EyeInHandResult:
    pose = Pose.from_rotvec([0.0, 0.0, angle], [0.0, 0.0, 0.1])
    return EyeInHandResult(
        flange_T_camera=pose, base_T_target=Pose.identity(), method=Method.TSAI, n_frames=5
    )


def test_compare_methods_skips_failed_and_names_them() -> None:
    comparison = MethodComparison(
        setup=Setup.EYE_IN_HAND,
        n_frames=5,
        outcomes=(
            MethodOutcome(method=Method.TSAI, result=_result(0.0), failed=False),
            MethodOutcome(method=Method.PARK, result=_result(0.001), failed=False),
            MethodOutcome(method=Method.DANIILIDIS, result=_result(1.5), failed=True, reason="x"),
            MethodOutcome(method=Method.LI, result=None, failed=True, reason="y"),
        ),
    )
    agreement = method_agreement(comparison)
    assert [d.method for d in agreement.deviations] == [Method.TSAI, Method.PARK]
    assert agreement.max_pairwise_rotation_rad == pytest.approx(0.001)
    assert agreement.warnings == ("methods marked failed: DANIILIDIS, LI",)


def test_compare_methods_without_success_raises() -> None:
    comparison = MethodComparison(
        setup=Setup.EYE_IN_HAND,
        n_frames=5,
        outcomes=(MethodOutcome(method=Method.LI, result=None, failed=True, reason="boom"),),
    )
    with pytest.raises(SolverError, match=r"expected at least one successful method.*LI: boom"):
        method_agreement(comparison)
