"""Closed-form solvers: OpenCV's five hand-eye methods and SHAH/LI through `solve_classic`."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.choices import Method, MethodFamily, Setup
from handeye.errors import DegenerateMotionError, InvalidInputError, SolverError
from handeye.geometry import Pose, project_to_rotation
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.solvers import (
    EyeInHandResult,
    EyeToHandResult,
    classic,
    pnp_candidates,
    solve_all,
    solve_classic,
)
from handeye.targets.base import Detection
from helpers import assert_pose_close, shared_data

EXACT_TOL = 1e-8
"""Noise-free recovery tolerance, radians and metres (STYLE §9)."""

N_TRIALS = 50

# Per-method thresholds for 15 frames, 0.5 px corner noise, PnP from the corners (measured over
# the same seeds: rotation mean 0.12-0.13°, max 0.26°; translation means 1.0-1.4 mm for
# TSAI/PARK/HORAUD/DANIILIDIS/SHAH, 2.6 mm ANDREFF, 3.5-6.0 mm LI; maxima 3.5, 6.5, 16 mm).
ROT_MEAN_TOL_RAD = np.deg2rad(0.2)
ROT_MAX_TOL_RAD = np.deg2rad(0.45)
TRANS_MEAN_TOL_M = {
    Method.TSAI: 0.0025,
    Method.PARK: 0.0025,
    Method.HORAUD: 0.0025,
    Method.ANDREFF: 0.0045,
    Method.DANIILIDIS: 0.003,
    Method.SHAH: 0.002,
    Method.LI: 0.009,
}
TRANS_MAX_TOL_M = {
    Method.TSAI: 0.0055,
    Method.PARK: 0.0055,
    Method.HORAUD: 0.0055,
    Method.ANDREFF: 0.011,
    Method.DANIILIDIS: 0.006,
    Method.SHAH: 0.0045,
    Method.LI: 0.025,
}

W_BASE = Pose.from_rotvec([0.3, -0.5, 1.1], [0.4, -1.2, 0.3])
T_TARGET = Pose.from_rotvec([-0.7, 0.2, 0.4], [0.05, 0.1, -0.2])
F_FLANGE = Pose.from_rotvec([0.1, 0.9, -0.3], [0.02, -0.05, 0.1])


def _scene(setup: Setup, seed: int = 1, **kwargs: float):
    return make_scene(SceneConfig(setup=setup, **kwargs), rng=np.random.default_rng(seed))


# ---- method names -------------------------------------------------------------------------


def test_method_parse_accepts_case_and_opencv_names() -> None:
    assert Method.parse("park") is Method.PARK
    assert Method.parse("Tsai") is Method.TSAI
    assert Method.parse("CALIB_HAND_EYE_DANIILIDIS") is Method.DANIILIDIS
    assert Method.parse("calib_robot_world_hand_eye_shah") is Method.SHAH
    assert Method.parse(Method.LI) is Method.LI


def test_method_parse_unknown_lists_valid_names() -> None:
    with pytest.raises(InvalidInputError, match=r"method: expected one of TSAI, PARK.*LI.*'foo'"):
        Method.parse("foo")


def test_method_family_and_opencv_flag() -> None:
    assert {m for m in Method if m.family is MethodFamily.ROBOT_WORLD} == {Method.SHAH, Method.LI}
    assert Method.TSAI.family is MethodFamily.HAND_EYE
    assert Method.TSAI.opencv_flag == cv2.CALIB_HAND_EYE_TSAI
    assert Method.LI.opencv_flag == cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI
    assert Method.SHAH.opencv_name == "CALIB_ROBOT_WORLD_HAND_EYE_SHAH"


# ---- noise-free recovery ------------------------------------------------------------------


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("method", list(Method))
def test_solve_classic_noise_free_recovers_truth(setup: Setup, method: Method) -> None:
    scene = _scene(setup, pixel_noise_px=0.0)
    result = solve_classic(
        scene.base_T_flange, scene.camera_T_target_true, setup=setup, method=method
    )
    assert_pose_close(result.mount, scene.mount, rot_tol_rad=EXACT_TOL, trans_tol_m=EXACT_TOL)
    assert_pose_close(
        result.target_pose, scene.target_pose, rot_tol_rad=EXACT_TOL, trans_tol_m=EXACT_TOL
    )
    assert result.method is method
    assert result.n_frames == scene.config.n_frames
    assert result.warnings == ()


def test_solve_classic_result_types_name_the_frames() -> None:
    ih = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    r1 = solve_classic(
        ih.base_T_flange, ih.camera_T_target_true, setup=Setup.EYE_IN_HAND, method="park"
    )
    assert isinstance(r1, EyeInHandResult)
    assert r1.setup is Setup.EYE_IN_HAND
    assert r1.mount is r1.flange_T_camera
    assert r1.target_pose is r1.base_T_target
    eh = _scene(Setup.EYE_TO_HAND, pixel_noise_px=0.0)
    r2 = solve_classic(
        eh.base_T_flange, eh.camera_T_target_true, setup=Setup.EYE_TO_HAND, method="park"
    )
    assert isinstance(r2, EyeToHandResult)
    assert r2.setup is Setup.EYE_TO_HAND
    assert r2.mount is r2.base_T_camera
    assert r2.target_pose is r2.flange_T_target


# ---- frame-cancellation invariance ---------------------------------------------------------


@pytest.mark.parametrize("method", list(Method))
def test_solve_classic_eye_in_hand_invariant_to_base_and_target_frames(method: Method) -> None:
    scene = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    setup = Setup.EYE_IN_HAND
    ref = solve_classic(scene.base_T_flange, scene.camera_T_target_true, setup=setup, method=method)
    moved_base = solve_classic(
        [W_BASE @ p for p in scene.base_T_flange],
        scene.camera_T_target_true,
        setup=setup,
        method=method,
    )
    moved_target = solve_classic(
        scene.base_T_flange,
        [c @ T_TARGET for c in scene.camera_T_target_true],
        setup=setup,
        method=method,
    )
    tol = {"rot_tol_rad": EXACT_TOL, "trans_tol_m": EXACT_TOL}
    assert_pose_close(moved_base.mount, ref.mount, **tol)
    assert_pose_close(moved_target.mount, ref.mount, **tol)
    assert_pose_close(moved_base.target_pose, W_BASE @ ref.target_pose, **tol)
    assert_pose_close(moved_target.target_pose, ref.target_pose @ T_TARGET, **tol)


@pytest.mark.parametrize("method", list(Method))
def test_solve_classic_eye_to_hand_invariant_to_flange_and_target_frames(method: Method) -> None:
    scene = _scene(Setup.EYE_TO_HAND, pixel_noise_px=0.0)
    setup = Setup.EYE_TO_HAND
    ref = solve_classic(scene.base_T_flange, scene.camera_T_target_true, setup=setup, method=method)
    moved_flange = solve_classic(
        [p @ F_FLANGE for p in scene.base_T_flange],
        scene.camera_T_target_true,
        setup=setup,
        method=method,
    )
    moved_target = solve_classic(
        scene.base_T_flange,
        [c @ T_TARGET for c in scene.camera_T_target_true],
        setup=setup,
        method=method,
    )
    moved_base = solve_classic(
        [W_BASE @ p for p in scene.base_T_flange],
        scene.camera_T_target_true,
        setup=setup,
        method=method,
    )
    tol = {"rot_tol_rad": EXACT_TOL, "trans_tol_m": EXACT_TOL}
    assert_pose_close(moved_flange.mount, ref.mount, **tol)
    assert_pose_close(moved_target.mount, ref.mount, **tol)
    assert_pose_close(moved_base.mount, W_BASE @ ref.mount, **tol)
    assert_pose_close(moved_flange.target_pose, F_FLANGE.inverse() @ ref.target_pose, **tol)


@pytest.mark.parametrize("method", [m for m in Method if m.family is MethodFamily.HAND_EYE])
def test_solve_classic_hand_eye_methods_invariant_under_noise(method: Method) -> None:
    # AX = XB methods see only relative motions, so the invariance holds for noisy data too.
    # (SHAH/LI use absolute poses; their least squares are not invariant to a base change.)
    scene = _scene(Setup.EYE_IN_HAND, seed=5, robot_rot_noise_rad=1e-3, robot_trans_noise_m=1e-3)
    cams = [pnp_candidates(scene.camera, d).best for d in scene.detections]
    setup = Setup.EYE_IN_HAND
    ref = solve_classic(scene.base_T_flange, cams, setup=setup, method=method)
    moved = solve_classic(
        [W_BASE @ p for p in scene.base_T_flange],
        [c @ T_TARGET for c in cams],
        setup=setup,
        method=method,
    )
    assert_pose_close(moved.mount, ref.mount, rot_tol_rad=EXACT_TOL, trans_tol_m=EXACT_TOL)


# ---- accuracy under noise ------------------------------------------------------------------


@pytest.mark.parametrize("setup", list(Setup))
def test_solve_all_noisy_accuracy_within_per_method_thresholds(setup: Setup) -> None:
    rot: dict[Method, list[float]] = {m: [] for m in Method}
    trans: dict[Method, list[float]] = {m: [] for m in Method}
    for trial in range(N_TRIALS):
        scene = _scene(setup, seed=1000 + trial, pixel_noise_px=0.5)
        cams = [pnp_candidates(scene.camera, d).best for d in scene.detections]
        comparison = solve_all(scene.base_T_flange, cams, setup=setup)
        assert comparison.failed == ()
        for outcome in comparison.outcomes:
            assert outcome.result is not None
            rot[outcome.method].append(outcome.result.mount.rotation_angle_to(scene.mount))
            trans[outcome.method].append(outcome.result.mount.translation_distance_to(scene.mount))
    for method in Method:
        r, t = np.array(rot[method]), np.array(trans[method])
        assert r.mean() < ROT_MEAN_TOL_RAD, (method, r.mean())
        assert r.max() < ROT_MAX_TOL_RAD, (method, r.max())
        assert t.mean() < TRANS_MEAN_TOL_M[method], (method, t.mean())
        assert t.max() < TRANS_MAX_TOL_M[method], (method, t.max())


# ---- degenerate motion ---------------------------------------------------------------------


def _degenerate_inputs(kind: str, setup: Setup) -> tuple[list[Pose], list[Pose]]:
    scene = _scene(setup, pixel_noise_px=0.0)
    flange0 = scene.base_T_flange_true[0]
    rng = np.random.default_rng(3)
    if kind == "translations":
        flanges = [flange0 @ Pose(np.eye(3), rng.uniform(-0.1, 0.1, 3)) for _ in range(8)]
    else:  # one rotation axis (flange z), with translations
        flanges = [
            flange0 @ Pose.from_rotvec([0.0, 0.0, a], rng.uniform(-0.1, 0.1, 3))
            for a in np.linspace(-1.0, 1.0, 8)
        ]
    if setup is Setup.EYE_IN_HAND:
        cams = [(f @ scene.mount).inverse() @ scene.target_pose for f in flanges]
    else:
        cams = [scene.mount.inverse() @ f @ scene.target_pose for f in flanges]
    return flanges, cams


@pytest.mark.parametrize("setup", list(Setup))
def test_solve_classic_pure_translations_raise_degenerate(setup: Setup) -> None:
    flanges, cams = _degenerate_inputs("translations", setup)
    with pytest.raises(DegenerateMotionError, match="near-pure translations") as info:
        solve_classic(flanges, cams, setup=setup, method=Method.PARK)
    assert info.value.n_pairs == 28
    assert info.value.rotation_spread_rad < 1e-9
    assert "add poses rotated about two non-parallel axes" in str(info.value)


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("method", [Method.TSAI, Method.SHAH])
def test_solve_classic_one_rotation_axis_raises_degenerate(setup: Setup, method: Method) -> None:
    flanges, cams = _degenerate_inputs("one-axis", setup)
    with pytest.raises(DegenerateMotionError, match="all rotations about one axis") as info:
        solve_classic(flanges, cams, setup=setup, method=method)
    assert info.value.n_pairs == 28
    assert info.value.rotation_spread_rad < 1e-6
    assert "perpendicular to" in str(info.value)
    if setup is Setup.EYE_IN_HAND:  # the flange z axis, in the flange frame
        assert "[+0.00, +0.00, +1.00] in the flange frame" in str(info.value)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_solve_classic_fewer_than_three_frames_raise_degenerate(n: int) -> None:
    scene = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    with pytest.raises(DegenerateMotionError, match=f"expected >= 3 frames.*got {n}") as info:
        solve_classic(
            scene.base_T_flange[:n],
            scene.camera_T_target_true[:n],
            setup=Setup.EYE_IN_HAND,
            method=Method.TSAI,
        )
    assert info.value.n_pairs == n * (n - 1) // 2
    assert info.value.rotation_spread_rad == 0.0


def test_solve_classic_rejects_mismatched_and_non_pose_inputs() -> None:
    scene = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    with pytest.raises(InvalidInputError, match="expected equal lengths, got 15 and 14"):
        solve_classic(
            scene.base_T_flange,
            scene.camera_T_target_true[:-1],
            setup=Setup.EYE_IN_HAND,
            method=Method.TSAI,
        )
    bad = [*scene.camera_T_target_true[:-1], np.eye(4)]
    with pytest.raises(
        InvalidInputError, match=r"camera_T_target\[14\]: expected a Pose, got ndarray"
    ):
        solve_classic(scene.base_T_flange, bad, setup=Setup.EYE_IN_HAND, method=Method.TSAI)


# ---- solve_all: failures are flagged ------------------------------------------------------


def test_solve_all_flags_method_returning_garbage(monkeypatch: pytest.MonkeyPatch) -> None:
    real = classic.hand_eye_chain

    def fake(chain, camera_T_target, method):  # type: ignore[no-untyped-def]
        mount = real(chain, camera_T_target, method)
        if method is Method.DANIILIDIS:  # what OpenCV's Daniilidis does on Tabb in millimetres
            return Pose.from_rotvec([1.5, 0.0, 0.0], [0.0, -4.9, 4.4]) @ mount
        return mount

    monkeypatch.setattr(classic, "hand_eye_chain", fake)
    scene = _scene(Setup.EYE_IN_HAND)
    cams = [pnp_candidates(scene.camera, d).best for d in scene.detections]
    comparison = solve_all(scene.base_T_flange, cams, setup=Setup.EYE_IN_HAND)
    failed = comparison.failed
    assert [o.method for o in failed] == [Method.DANIILIDIS]
    assert failed[0].result is not None  # kept for inspection
    assert failed[0].reason is not None
    assert "disagrees with the other methods" in failed[0].reason
    assert len(comparison.successful) == 6


def test_solve_all_flags_non_finite_output(monkeypatch: pytest.MonkeyPatch) -> None:
    real = cv2.calibrateHandEye

    def fake(**kwargs):  # type: ignore[no-untyped-def]
        rotation, translation = real(**kwargs)
        if kwargs["method"] == cv2.CALIB_HAND_EYE_ANDREFF:
            return rotation * np.nan, translation
        return rotation, translation

    monkeypatch.setattr(cv2, "calibrateHandEye", fake)
    scene = _scene(Setup.EYE_TO_HAND, pixel_noise_px=0.0)
    comparison = solve_all(scene.base_T_flange, scene.camera_T_target_true, setup=Setup.EYE_TO_HAND)
    outcome = comparison.outcome("andreff")
    assert outcome.failed
    assert outcome.result is None
    assert outcome.reason is not None
    assert "ANDREFF cam2gripper: expected a finite" in outcome.reason
    assert [o.method for o in comparison.failed] == [Method.ANDREFF]


def test_solve_classic_raises_solver_error_on_non_finite(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        cv2, "calibrateHandEye", lambda **kw: (np.full((3, 3), np.nan), np.zeros((3, 1)))
    )
    scene = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    with pytest.raises(SolverError, match="TSAI cam2gripper: expected a finite rotation"):
        solve_classic(
            scene.base_T_flange,
            scene.camera_T_target_true,
            setup=Setup.EYE_IN_HAND,
            method=Method.TSAI,
        )


def test_solve_all_subset_and_validation() -> None:
    scene = _scene(Setup.EYE_IN_HAND, pixel_noise_px=0.0)
    comparison = solve_all(
        scene.base_T_flange,
        scene.camera_T_target_true,
        setup=Setup.EYE_IN_HAND,
        methods=["tsai", Method.SHAH],
    )
    assert [o.method for o in comparison.outcomes] == [Method.TSAI, Method.SHAH]
    with pytest.raises(InvalidInputError, match="method: expected one of the methods run"):
        comparison.outcome(Method.LI)
    with pytest.raises(InvalidInputError, match="expected distinct method names"):
        solve_all(
            scene.base_T_flange,
            scene.camera_T_target_true,
            setup=Setup.EYE_IN_HAND,
            methods=["tsai", "TSAI"],
        )


def test_solve_all_degenerate_motion_raises_once() -> None:
    flanges, cams = _degenerate_inputs("translations", Setup.EYE_IN_HAND)
    with pytest.raises(DegenerateMotionError):
        solve_all(flanges, cams, setup=Setup.EYE_IN_HAND)


# ---- real data -----------------------------------------------------------------------------

TABB_SQUARE_M = 0.0285
TABB_Z_REF = np.array(  # Tabb's published Z (hand -> camera, mm), SOURCE.md
    [
        [0.997365, -0.0725279, 0.00171889, 8.98549],
        [0.072544, 0.997283, -0.0128158, 29.718],
        [-0.000784715, 0.0129068, 0.999916, -2.96242],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


TABB_X_REF = np.array(  # Tabb's published X (base -> world = target_T_base, mm), SOURCE.md
    [
        [0.00471733, 0.00619057, 0.99997, -382.141],
        [-0.038563, 0.999238, -0.00600412, 44.7342],
        [-0.999245, -0.0385335, 0.00495246, -2201.57],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def _pose_mm(matrix: np.ndarray) -> Pose:
    return Pose(project_to_rotation(matrix[:3, :3]), matrix[:3, 3] / 1000.0)


@pytest.fixture(scope="module")
def tabb() -> tuple[list[Pose], list[Pose], Pose]:
    root: Path = shared_data("tabb_rwhec_ds1")
    values = (root / "robot_cali.txt").read_text().split()
    n = int(values[0])
    matrices = np.array(values[1:], dtype=np.float64).reshape(n, 4, 4)
    base_T_flange = [_pose_mm(m).inverse() for m in matrices]  # robot_cali holds flange_T_base
    objp = np.zeros((48, 3))
    objp[:, :2] = np.mgrid[0:8, 0:6].T.reshape(-1, 2) * TABB_SQUARE_M
    pixels = []
    for k in range(n):
        gray = cv2.imread(str(root / f"image{k:02d}.png"), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(
            gray, (8, 6), flags=cv2.CALIB_CB_ADAPTIVE_THRESH + cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        assert found, k
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
        pixels.append(corners.reshape(-1, 2).astype(np.float64))
    _, k_mat, dist, _, _ = cv2.calibrateCamera(
        [objp.astype(np.float32)] * n,
        [p.astype(np.float32) for p in pixels],
        (640, 480),
        None,
        None,
    )
    camera = CameraModel(640, 480, k_mat, dist.ravel())
    cams = [pnp_candidates(camera, Detection(np.arange(48), p, objp)).best for p in pixels]
    return base_T_flange, cams, _pose_mm(TABB_Z_REF).inverse()


@pytest.mark.slow
def test_solve_all_tabb_matches_published_reference(tabb) -> None:  # type: ignore[no-untyped-def]
    base_T_flange, cams, flange_T_camera_ref = tabb
    comparison = solve_all(base_T_flange, cams, setup=Setup.EYE_IN_HAND)
    # In metres every method works, DANIILIDIS included (0.56° / 26 mm from the reference).
    assert comparison.failed == ()
    for method in Method:
        result = comparison.outcome(method).result
        assert result is not None
        assert_pose_close(
            result.mount, flange_T_camera_ref, rot_tol_rad=np.deg2rad(1.5), trans_tol_m=0.1
        )
    # SHAH solves the board pose too: within OpenCV's own regression limits (1°, 50 mm).
    shah = comparison.outcome(Method.SHAH).result
    assert shah is not None
    assert_pose_close(
        shah.target_pose,
        _pose_mm(TABB_X_REF).inverse(),
        rot_tol_rad=np.deg2rad(1.0),
        trans_tol_m=0.05,
    )


@pytest.mark.slow
def test_solve_all_tabb_flags_daniilidis_on_millimetre_input(tabb) -> None:  # type: ignore[no-untyped-def]
    # OpenCV's Daniilidis mixes rotation and translation scales: fed the same data in
    # millimetres it lands 86° / 6.6 m off (opencv#17986). solve_all must flag exactly it.
    base_T_flange, cams, flange_T_camera_ref = tabb
    to_mm = [Pose(p.rotation, 1000.0 * p.translation) for p in base_T_flange]
    cams_mm = [Pose(c.rotation, 1000.0 * c.translation) for c in cams]
    comparison = solve_all(to_mm, cams_mm, setup=Setup.EYE_IN_HAND)
    assert [o.method for o in comparison.failed] == [Method.DANIILIDIS]
    bad = comparison.outcome(Method.DANIILIDIS).result
    assert bad is not None
    assert bad.mount.rotation_angle_to(flange_T_camera_ref) > np.deg2rad(80)
    for method in (Method.TSAI, Method.PARK, Method.HORAUD):
        result = comparison.outcome(method).result
        assert result is not None
        mm_ref = Pose(flange_T_camera_ref.rotation, 1000.0 * flange_T_camera_ref.translation)
        assert_pose_close(result.mount, mm_ref, rot_tol_rad=np.deg2rad(1.5), trans_tol_m=100.0)


@pytest.mark.slow
def test_solve_all_industrial_eye_to_hand_methods_agree() -> None:
    import yaml

    root = shared_data("industrial_calibration_charuco_eye_to_hand")
    board = cv2.aruco.CharucoBoard(
        (5, 7), 0.036195, 0.018256, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    )
    params = cv2.aruco.CharucoParameters()
    params.tryRefineMarkers = True
    detector = cv2.aruco.CharucoDetector(board, params)
    board_points = np.asarray(board.getChessboardCorners(), dtype=np.float64)
    detections, base_T_flange = [], []
    size = (0, 0)
    for k in range(16):
        gray = cv2.imread(str(root / "images" / f"{k}.png"), cv2.IMREAD_GRAYSCALE)
        size = (gray.shape[1], gray.shape[0])
        corners, ids, _, _ = detector.detectBoard(gray)
        ids = ids.ravel()
        detections.append(Detection(ids, corners.reshape(-1, 2), board_points[ids]))
        pose = yaml.safe_load((root / "poses" / f"{k}.yaml").read_text())
        base_T_flange.append(
            Pose.from_quat_xyzw(
                [pose["qx"], pose["qy"], pose["qz"], pose["qw"]], [pose["x"], pose["y"], pose["z"]]
            )
        )
    assert sum(len(d) for d in detections) == 382
    _, k_mat, dist, _, _ = cv2.calibrateCamera(
        [d.object_points.astype(np.float32) for d in detections],
        [d.pixels.astype(np.float32) for d in detections],
        size,
        None,
        None,
    )
    camera = CameraModel(size[0], size[1], k_mat, dist.ravel())
    cams = [pnp_candidates(camera, d).best for d in detections]
    comparison = solve_all(base_T_flange, cams, setup=Setup.EYE_TO_HAND)
    assert comparison.failed == ()
    mounts = [comparison.outcome(m).result.mount for m in ("TSAI", "PARK", "HORAUD", "SHAH")]  # type: ignore[union-attr]
    for a in mounts:
        for b in mounts:
            assert_pose_close(a, b, rot_tol_rad=np.deg2rad(0.5), trans_tol_m=0.005)
    # The reprojection bundle of SOURCE.md (own intrinsics): within ~0.3° and ~5 mm.
    ba = Pose.from_quat_xyzw([-0.04363, -0.55677, 0.82906, -0.02753], [-0.0195, 1.2660, 0.2878])
    for mount in mounts:
        assert_pose_close(mount, ba, rot_tol_rad=np.deg2rad(0.5), trans_tol_m=0.005)
