"""The catch-all and the scale hypothesis: a misfit no noise explains FAILs, and the square size is
blamed only when a scale is what makes the data fit.

Robot poses paired with the images at random misfit the rotations as much as the translations:
no scale explains that, so the doctor must not print a square size, and the fit (tens of pixels,
centimetres at the target) is FAIL as `unexplained_fit`. A board printed 4 % off misfits the
translations only, and freeing the scale removes it: `target_scale`, with the size that fits.
Seeds are used by no other test.
"""

from __future__ import annotations

import numpy as np
import pytest

from handeye.calibration import calibrate_prepared
from handeye.calibration.prepare import PreparedFrames, prepare_frames
from handeye.choices import Setup
from handeye.findings import Code, Level
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, SyntheticScene, make_scene
from handeye.targets import Chessboard
from handeye.targets.base import Detection


def _scene(seed: int, setup: Setup) -> SyntheticScene:
    config = SceneConfig(
        setup=setup, n_frames=15, pixel_noise_px=0.3, robot_trans_noise_m=3e-4,
        robot_rot_noise_rad=5e-4,
    )  # fmt: skip
    return make_scene(config, rng=np.random.default_rng(seed))


def _prepared(
    scene: SyntheticScene, flange: list[Pose] | None = None, factor: float = 1.0
) -> PreparedFrames:
    """The frames as a user gives them; `factor`: the square size given, over the printed one."""
    c = scene.config
    corners = [
        Detection(ids=d.ids, pixels=d.pixels, object_points=d.object_points * factor)
        for d in scene.detections
    ]
    return prepare_frames(
        setup=scene.setup,
        target=Chessboard((c.board_cols, c.board_rows), c.square_size_m * factor),
        camera=scene.camera,
        base_T_flange=flange or list(scene.base_T_flange),
        corners=corners,
    )


@pytest.mark.parametrize("seed", range(7401, 7407))
def test_poses_paired_at_random_fail_as_unexplained_not_as_a_square_size(seed: int) -> None:
    setup = Setup.EYE_TO_HAND if seed % 2 else Setup.EYE_IN_HAND
    scene = _scene(seed, setup)
    order = np.random.default_rng(seed).permutation(15)
    clean = calibrate_prepared(_prepared(scene))
    assert clean.level is Level.GOOD
    assert clean.diagnosis == ()
    cal = calibrate_prepared(_prepared(scene, [scene.base_T_flange[i] for i in order]))
    assert cal.level is Level.FAIL
    codes = [f.code for f in cal.diagnosis]
    assert Code.TARGET_SCALE not in codes  # no square size "fixes" this
    assert codes == [Code.UNEXPLAINED_FIT]
    assert cal.verdict.startswith("FAIL: the fit is far worse than any noise explains")


@pytest.mark.parametrize("seed", range(7411, 7415))
def test_a_board_printed_4_percent_off_is_still_named_with_the_size_that_fits(seed: int) -> None:
    setup = Setup.EYE_TO_HAND if seed % 2 else Setup.EYE_IN_HAND
    scene = _scene(seed, setup)
    cal = calibrate_prepared(_prepared(scene, factor=1.04))
    (finding,) = [f for f in cal.diagnosis if f.code is Code.TARGET_SCALE]
    assert finding.level is Level.FAIL
    assert Code.UNEXPLAINED_FIT not in [f.code for f in cal.diagnosis]
    # The fix names the printed size: 30 mm (the scene's), within the scale's precision.
    fixed = float(finding.fix.split("set square_size_m to ")[1].rstrip(")"))
    assert abs(fixed - scene.config.square_size_m) < 3e-4


def test_duplicates_are_dropped_with_their_joints() -> None:
    """Frames taken twice on an arm with joints: the joints stay parallel to the frames."""
    from handeye.calibration.doctor import examine
    from handeye.kinematics.description import RobotDescription

    scene = _scene(7421, Setup.EYE_IN_HAND)
    c = scene.config
    joints = [[0.1 * k, -1.0, 1.2, 0.3, 0.2, 0.1 * k] for k in range(15)]
    prepared = prepare_frames(
        setup=scene.setup,
        target=Chessboard((c.board_cols, c.board_rows), c.square_size_m),
        camera=scene.camera,
        base_T_flange=[*scene.base_T_flange, *scene.base_T_flange[:5]],
        corners=[*scene.detections, *scene.detections[:5]],
        robot=RobotDescription(model="ur5e").arm(),
        joints_rad=[*joints, *joints[:5]],
    )
    exam = examine(prepared)
    assert [f.code for f in exam.findings] == [Code.DUPLICATE_FRAMES]
    kept = exam.prepared
    assert kept.n_used == 15
    assert kept.joints_rad == tuple(tuple(j) for j in joints)


@pytest.mark.parametrize(
    ("trans_mm", "rot_deg", "estimated", "fails"),
    [
        (12.8, 3.59, True, True),  # random pairing on 5 cm of travel, absorbed as robot noise
        (25.0, 0.0, True, True),
        (0.3, 0.05, True, False),  # a cobot's repeatability
        (8.0, 1.0, True, False),  # 19 mm at the target (3-D): a bad arm, not a mistake
        (12.8, 3.59, False, False),  # noise given by the user: not the fit's finding
    ],
)
def test_a_robot_noise_the_fit_needs_beyond_any_arm_is_unexplained(
    trans_mm: float, rot_deg: float, estimated: bool, fails: bool
) -> None:
    from types import SimpleNamespace

    from handeye.calibration.assess import _implied_robot_error

    noise = SimpleNamespace(
        robot_trans_noise_m=trans_mm / 1000.0, robot_rot_noise_rad=np.radians(rot_deg)
    )
    names = ("pixel_noise_px", "robot_rot_noise_rad", "robot_trans_noise_m")
    bundle = SimpleNamespace(
        noise=noise, noise_estimated=names if estimated else (), model_selection=None
    )
    prepared = SimpleNamespace(camera_T_target=[Pose.from_rotvec([0, 0, 0], [0, 0, 0.43])] * 5)
    found = _implied_robot_error(prepared, SimpleNamespace(bundle=bundle))  # type: ignore[arg-type]
    assert (found is not None) is fails
    if found is not None:
        expected = np.sqrt(3.0) * np.hypot(trans_mm / 1000.0, np.radians(rot_deg) * 0.43)
        assert found[0] == pytest.approx(expected, rel=1e-12)
        assert f"{1000.0 * expected:.0f} mm at the target 0.43 m away" in found[1]


@pytest.mark.parametrize(
    ("trans_mm", "rot_deg", "fails"),
    [
        (5.0, 12.0, True),  # Euler angles misread: the rotations fit no chain
        (25.0, 0.0, True),
        (2.0, 1.5, False),  # a small board's PnP tilt noise moves its corners ~3 mm
        (0.5, 0.05, False),
    ],
)
def test_target_poses_that_disagree_beyond_any_arm_are_unexplained(
    trans_mm: float, rot_deg: float, fails: bool
) -> None:
    from types import SimpleNamespace

    from handeye.calibration.assess import _target_pose_error

    board = Chessboard((9, 6), 0.025)
    detection = SimpleNamespace(object_points=board.object_points(np.arange(54)))
    n = 12
    prepared = SimpleNamespace(detections=[detection] * n)
    fit = SimpleNamespace(in_fit=[True] * n)
    residuals = SimpleNamespace(
        translation_m=np.full(n, trans_mm / 1000.0), rotation_rad=np.full(n, np.radians(rot_deg))
    )
    found = _target_pose_error(prepared, fit, residuals)  # type: ignore[arg-type]
    assert (found is not None) is fails
    if found is not None:
        extent = np.sqrt(np.mean(np.sum(board.object_points(np.arange(54)) ** 2, axis=1)))
        expected = np.hypot(trans_mm / 1000.0, np.radians(rot_deg) * extent)
        assert found[0] == pytest.approx(expected, rel=1e-12)
        assert f"{1000.0 * expected:.0f} mm at the board's corners" in found[1]


@pytest.mark.parametrize(
    ("pixel_px", "vce_mm", "vce_deg", "fails"),
    [
        # Euler angles misread on 5.6 cm of travel: the robot-exact model needs 8.5 px, the
        # variance components 6.5 mm / 2.2 deg per axis (28 mm at the target)
        (8.5, 6.5, 2.2, True),
        # Tabb: the robot-exact model needs 0.86 px, the variance components 2.5 mm / 0.045 deg
        (0.86, 2.5, 0.045, False),
        # the same robot noise with pixels the detector explains: nothing to hold it to
        (0.7, 6.5, 2.2, False),
    ],
)
def test_a_misfit_neither_the_pixels_nor_any_arm_explains_is_unexplained(
    pixel_px: float, vce_mm: float, vce_deg: float, fails: bool
) -> None:
    """The noise model trusts the robot and puts the misfit into pixel noise the corners do not
    show about their own frame's pose (0.37 px RMS over 54 corners: 0.27 px per coordinate);
    the robot noise it would need instead is held to the bound at the target."""
    from types import SimpleNamespace

    from handeye.calibration.assess import _implied_robot_error
    from handeye.solvers.bundle import RobotModel

    n, corners, distance = 12, 54, 0.39
    exact = SimpleNamespace(
        pixel_noise_px=pixel_px, robot_trans_noise_m=0.0, robot_rot_noise_rad=0.0
    )
    vce = SimpleNamespace(
        model=RobotModel.ESTIMATED,
        robot_trans_noise_m=vce_mm / 1000.0,
        robot_rot_noise_rad=np.radians(vce_deg),
    )
    names = ("pixel_noise_px", "robot_rot_noise_rad", "robot_trans_noise_m")
    selection = SimpleNamespace(candidates=(vce,))
    bundle = SimpleNamespace(noise=exact, noise_estimated=names, model_selection=selection)
    prepared = SimpleNamespace(
        camera_T_target=[Pose.from_rotvec([0, 0, 0], [0, 0, distance])] * n,
        pnp_rms_px=[0.37] * n,
        detections=[np.zeros((corners, 2))] * n,
    )
    fit = SimpleNamespace(bundle=bundle, in_fit=[True] * n)
    found = _implied_robot_error(prepared, fit)  # type: ignore[arg-type]
    assert (found is not None) is fails
    if found is not None:
        detector = 0.37 * np.sqrt(corners / (2 * corners - 6))
        expected = np.sqrt(3.0) * np.hypot(vce_mm / 1000.0, np.radians(vce_deg) * distance)
        assert found[0] == pytest.approx(expected, rel=1e-12)
        assert f"the detector places them to {detector:.2f} px" in found[1]
        assert f"{1000.0 * expected:.0f} mm at the target {distance:.2f} m away" in found[1]
