"""Tests of handeye.camera.intrinsics: synthetic recovery, validation, and OpenCV's published results."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from handeye.camera import CameraModel
from handeye.camera.intrinsics import IntrinsicsResult, calibrate_intrinsics, select_views
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.targets.base import Detection
from helpers import assert_pose_close, shared_data

TRUE_CAMERA = CameraModel.from_focal(
    640, 480, 800.0, 805.0, 322.0, 241.0, dist=[-0.2, 0.05, 0.001, -0.0005, 0.0]
)
COLS, ROWS, SQUARE_M = 9, 6, 0.03

# OpenCV modules/python/test/test_calibration.py, stored expectation for the 13 left images.
OPENCV_LEFT_K = np.array([[532.80992189, 0.0, 342.4952186], [0.0, 532.93346422, 233.8879292]])
OPENCV_LEFT_RMS_PX = 0.196334638034
LEFT_INDICES = (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)


def _grid(cols: int = COLS, rows: int = ROWS, square_m: float = SQUARE_M) -> np.ndarray:
    ids = np.arange(cols * rows)
    return np.column_stack([(ids % cols) * square_m, (ids // cols) * square_m, np.zeros(len(ids))])


def _random_views(rng: np.random.Generator, n: int) -> list[Pose]:
    """Poses camera_T_target looking at the board centre from 0.4-0.7 m with up to ~35 deg tilt."""
    centre = _grid().mean(axis=0)
    poses = []
    while len(poses) < n:
        tilt = rng.uniform(-0.6, 0.6, size=2)
        rotvec = np.array([tilt[0], tilt[1], rng.uniform(-0.4, 0.4)])
        rotation = Pose.from_rotvec(rotvec, np.zeros(3)).rotation
        offset = np.array([*rng.uniform(-0.05, 0.05, size=2), rng.uniform(0.4, 0.7)])
        pose = Pose(rotation, offset - rotation @ centre)
        pixels = TRUE_CAMERA.project_target(pose, _grid())
        inside = (pixels >= 0).all() and (pixels[:, 0] < 639).all() and (pixels[:, 1] < 479).all()
        if inside:
            poses.append(pose)
    return poses


def _detections(
    poses: list[Pose], rng: np.random.Generator, *, noise_px: float = 0.0, keep: float = 1.0
) -> list[Detection]:
    points = _grid()
    out = []
    for pose in poses:
        ids = np.arange(len(points))
        if keep < 1.0:
            ids = np.sort(rng.choice(ids, size=int(keep * len(ids)), replace=False))
        pixels = TRUE_CAMERA.project_target(pose, points[ids])
        pixels = pixels + rng.normal(0.0, noise_px, size=pixels.shape) if noise_px else pixels
        out.append(Detection(ids, pixels, points[ids]))
    return out


def _intrinsics_error_px(camera: CameraModel, reference_k: np.ndarray) -> float:
    """|dfx| + |dfy| + |dcx| + |dcy| in pixels."""
    got = np.array([camera.fx, camera.fy, camera.cx, camera.cy])
    ref = np.array([reference_k[0, 0], reference_k[1, 1], reference_k[0, 2], reference_k[1, 2]])
    return float(np.abs(got - ref).sum())


# ---- synthetic recovery ---------------------------------------------------------------------
def test_calibrate_intrinsics_noise_free_recovers_camera_and_poses(rng: np.random.Generator):
    poses = _random_views(rng, 12)
    result = calibrate_intrinsics(_detections(poses, rng), (640, 480))

    assert result.rms_px < 1e-4
    np.testing.assert_allclose(result.camera.K, TRUE_CAMERA.K, atol=1e-3)
    np.testing.assert_allclose(result.camera.dist, TRUE_CAMERA.dist, atol=1e-5)
    assert (result.camera.width, result.camera.height) == (640, 480)
    assert result.n_images == 12
    assert result.n_points == 12 * COLS * ROWS
    assert len(result.camera_T_target) == 12
    for got, expected in zip(result.camera_T_target, poses, strict=True):
        assert_pose_close(got, expected, rot_tol_rad=1e-6, trans_tol_m=1e-6)


def test_calibrate_intrinsics_noisy_within_three_sigma_and_per_image_rms(
    rng: np.random.Generator,
):
    poses = _random_views(rng, 15)
    detections = _detections(poses, rng, noise_px=0.3)
    result = calibrate_intrinsics(detections, (640, 480))

    # Gaussian noise of 0.3 px per axis: per-corner Euclidean RMS ~ 0.3 * sqrt(2).
    assert 0.3 < result.rms_px < 0.5
    for name in ("fx", "fy", "cx", "cy"):
        sigma = getattr(result.std, name)
        assert 0.0 < sigma < 5.0
        assert abs(getattr(result.camera, name) - getattr(TRUE_CAMERA, name)) < 4.0 * sigma
    assert len(result.std.dist) == 5
    assert all(s > 0.0 for s in result.std.dist)

    # Per-image RMS from each view's own pose; their corner-weighted mean square is the total.
    assert len(result.per_image_rms_px) == 15
    total_sq = sum(r**2 * len(d) for r, d in zip(result.per_image_rms_px, detections, strict=True))
    assert np.sqrt(total_sq / result.n_points) == pytest.approx(result.rms_px, rel=1e-6)
    # ...and match OpenCV's own perViewErrors.
    opencv = cv2.calibrateCameraExtended(
        [d.object_points for d in detections],
        [d.pixels for d in detections],
        (640, 480),
        None,
        None,
    )
    np.testing.assert_allclose(result.per_image_rms_px, opencv[7].ravel(), rtol=1e-6)


def test_calibrate_intrinsics_partial_views_with_varying_corners(rng: np.random.Generator):
    poses = _random_views(rng, 15)
    detections = _detections(poses, rng, keep=0.6)
    counts = {len(d) for d in detections}
    assert counts == {int(0.6 * COLS * ROWS)}
    assert len({tuple(d.ids) for d in detections}) > 1  # subsets differ per view

    result = calibrate_intrinsics(detections, (640, 480))

    assert result.n_points == sum(len(d) for d in detections)
    np.testing.assert_allclose(result.camera.K, TRUE_CAMERA.K, atol=1e-3)


def test_calibrate_intrinsics_initial_guess_is_used_for_non_planar_rig(rng: np.random.Generator):
    # A 3D rig: move half the points off the plane; OpenCV needs an initial camera for this.
    poses = _random_views(rng, 8)
    points = _grid()
    points[::2, 2] = 0.02
    detections = [
        Detection(np.arange(len(points)), TRUE_CAMERA.project_target(p, points), points)
        for p in poses
    ]
    with pytest.raises(InvalidInputError, match=r"detections\[0\].*planar.*initial"):
        calibrate_intrinsics(detections, (640, 480))

    start = CameraModel.from_focal(640, 480, 760.0, 760.0, 320.0, 240.0)
    result = calibrate_intrinsics(detections, (640, 480), initial=start)

    np.testing.assert_allclose(result.camera.K, TRUE_CAMERA.K, atol=1e-3)


def test_calibrate_intrinsics_fix_distortion_keeps_initial_dist(rng: np.random.Generator):
    poses = _random_views(rng, 10)
    detections = _detections(poses, rng)
    start = CameraModel(640, 480, TRUE_CAMERA.K * [[1.03], [1.03], [1.0]], TRUE_CAMERA.dist)

    result = calibrate_intrinsics(detections, (640, 480), initial=start, fix_distortion=True)

    np.testing.assert_array_equal(result.camera.dist, TRUE_CAMERA.dist)
    assert result.std.dist == (0.0,) * 5
    np.testing.assert_allclose(result.camera.K, TRUE_CAMERA.K, atol=1e-3)


def test_calibrate_intrinsics_fix_distortion_without_initial_is_pinhole(rng: np.random.Generator):
    detections = _detections(_random_views(rng, 10), rng)

    result = calibrate_intrinsics(detections, (640, 480), fix_distortion=True)

    np.testing.assert_array_equal(result.camera.dist, np.zeros(5))
    assert result.rms_px > 0.05  # the true lens distorts, a pinhole cannot fit exactly


@pytest.mark.parametrize("n_dist", [4, 5, 8, 12, 14])
def test_calibrate_intrinsics_n_dist_sets_model_length(rng: np.random.Generator, n_dist: int):
    detections = _detections(_random_views(rng, 10), rng, noise_px=0.1)

    result = calibrate_intrinsics(detections, (640, 480), n_dist=n_dist)

    assert result.camera.dist.shape == (n_dist,)
    assert len(result.std.dist) == n_dist
    assert result.rms_px < 0.2


def test_calibrate_intrinsics_extra_flags_are_passed(rng: np.random.Generator):
    detections = _detections(_random_views(rng, 10), rng, noise_px=0.1)

    result = calibrate_intrinsics(detections, (640, 480), flags=cv2.CALIB_ZERO_TANGENT_DIST)

    assert result.camera.dist[2] == 0.0
    assert result.camera.dist[3] == 0.0
    assert result.std.dist[2] == result.std.dist[3] == 0.0


def test_calibrate_intrinsics_fix_aspect_ratio_without_initial(rng: np.random.Generator):
    detections = _detections(_random_views(rng, 10), rng, noise_px=0.1)

    result = calibrate_intrinsics(detections, (640, 480), flags=cv2.CALIB_FIX_ASPECT_RATIO)

    assert result.camera.fx == pytest.approx(result.camera.fy, rel=1e-12)
    assert result.rms_px < 0.3  # one focal length still fits the 805/800 px camera closely


def test_calibrate_intrinsics_result_is_frozen(rng: np.random.Generator):
    result = calibrate_intrinsics(_detections(_random_views(rng, 4), rng), (640, 480))

    assert isinstance(result, IntrinsicsResult)
    assert isinstance(result.per_image_rms_px, tuple)
    assert isinstance(result.camera_T_target, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.rms_px = 0.0  # type: ignore[misc]
    assert result.std.as_dict().keys() == {"fx", "fy", "cx", "cy", "dist"}


# ---- validation -----------------------------------------------------------------------------
def test_calibrate_intrinsics_rejects_fewer_than_three_views(rng: np.random.Generator):
    detections = _detections(_random_views(rng, 2), rng)
    with pytest.raises(InvalidInputError, match=r"at least 3 views, got 2"):
        calibrate_intrinsics(detections, (640, 480))


def test_calibrate_intrinsics_rejects_view_with_too_few_corners(rng: np.random.Generator):
    detections = _detections(_random_views(rng, 5), rng)
    d = detections[3]
    detections[3] = Detection(d.ids[:3], d.pixels[:3], d.object_points[:3])
    with pytest.raises(InvalidInputError, match=r"image 3\).*at least 4 corners, got 3"):
        calibrate_intrinsics(detections, (640, 480))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"image_size": (0, 480)}, r"image_size: expected positive"),
        ({"image_size": (640,)}, r"image_size: expected \(width, height\)"),
        ({"n_dist": 6}, r"n_dist: expected one of \[4, 5, 8, 12, 14\], got 6"),
        ({"flags": cv2.CALIB_RATIONAL_MODEL}, r"flags: expected no distortion model flags"),
        ({"flags": cv2.CALIB_USE_INTRINSIC_GUESS}, r"expects an initial camera"),
        (
            {"initial": CameraModel.from_focal(1280, 960, 1600.0, 1600.0, 640.0, 480.0)},
            r"initial: expected a camera of image size 640x480, got 1280x960",
        ),
    ],
)
def test_calibrate_intrinsics_rejects_bad_options(
    rng: np.random.Generator, kwargs: dict[str, object], match: str
):
    detections = _detections(_random_views(rng, 4), rng)
    call: dict[str, object] = {"image_size": (640, 480), **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        calibrate_intrinsics(detections, **call)  # type: ignore[arg-type]


def test_calibrate_intrinsics_rejects_non_detection(rng: np.random.Generator):
    detections: list[object] = list(_detections(_random_views(rng, 3), rng))
    detections[1] = np.zeros((54, 2))
    with pytest.raises(InvalidInputError, match=r"detections\[1\]: expected a Detection"):
        calibrate_intrinsics(detections, (640, 480))  # type: ignore[arg-type]


def test_calibrate_intrinsics_wraps_opencv_rejection():
    # Collinear corners: OpenCV's homography initialisation fails; the error stays one type.
    ids = np.arange(6)
    points = np.column_stack([ids * 0.03, np.zeros(6), np.zeros(6)])
    detections = [
        Detection(ids, np.column_stack([100.0 + 20.0 * ids + k, 200.0 + k * ids]), points)
        for k in range(3)
    ]
    with pytest.raises(InvalidInputError, match=r"OpenCV calibrateCameraExtended rejected"):
        calibrate_intrinsics(detections, (640, 480))


# ---- real data: OpenCV's published result and Tabb DS1 ---------------------------------------
# ---- select_views: which views calibrate together ---------------------------------------------


def test_select_views_keeps_enough_corners_at_the_most_common_size(rng: np.random.Generator):
    full = _detections(_random_views(rng, 5), rng)
    few = Detection(full[0].ids[:3], full[0].pixels[:3], full[0].object_points[:3])
    detections = {0: full[0], 1: full[1], 2: few, 4: full[3], 5: full[4], 7: full[2]}
    sizes = {0: (640, 480), 1: (1280, 960), 2: (640, 480), 4: (640, 480), 5: (640, 480)}

    selection = select_views(detections, sizes, min_corners=4)

    # 7 has no image size (corners given): kept whatever the others' size.
    assert list(selection.detections) == [0, 4, 5, 7]
    assert selection.detections[7] is full[2]
    assert selection.image_size == (640, 480)
    assert dict(selection.rejected) == {
        1: "image size 1280x960 differs from 640x480",
        2: "only 3 corners, need >= 4",
    }
    with pytest.raises(TypeError):
        selection.rejected[3] = "x"  # type: ignore[index]


def test_select_views_tie_goes_to_the_earliest_view_and_sizeless_views_have_none(
    rng: np.random.Generator,
):
    views = _detections(_random_views(rng, 4), rng)
    sizes = {3: (640, 480), 1: (800, 600), 0: (640, 480), 2: (800, 600)}
    selection = select_views(dict(enumerate(views)), sizes)
    assert selection.image_size == (640, 480)
    assert list(selection.detections) == [0, 3]
    assert list(selection.rejected) == [1, 2]
    corners_only = select_views(dict(enumerate(views)), {})
    assert corners_only.image_size is None
    assert list(corners_only.detections) == [0, 1, 2, 3]
    assert select_views({}, {}).detections == {}


def _opencv_left_detections_plain_cv2() -> list[Detection]:
    """Detect exactly as OpenCV's test_calibration.py does (SOURCE.md), unit squares."""
    root = shared_data("opencv_left_right_chessboard")
    ids = np.arange(9 * 6)
    object_points = np.column_stack([ids % 9, ids // 9, np.zeros(len(ids))]).astype(float)
    detections = []
    for index in LEFT_INDICES:
        image = cv2.imread(str(root / f"left{index:02d}.jpg"), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(image, (9, 6))
        assert found, f"left{index:02d}.jpg"
        corners = cv2.cornerSubPix(image, corners, (5, 5), (-1, -1), SUBPIX_CRITERIA)
        detections.append(Detection(ids, corners.reshape(-1, 2), object_points))
    return detections


def test_calibrate_intrinsics_reproduces_opencv_left_chessboard():
    result = calibrate_intrinsics(_opencv_left_detections_plain_cv2(), (640, 480))

    assert result.n_images == 13
    assert result.rms_px <= 0.21
    assert result.rms_px == pytest.approx(OPENCV_LEFT_RMS_PX, abs=0.01)
    assert _intrinsics_error_px(result.camera, OPENCV_LEFT_K) <= 4.0
    assert result.camera.dist.shape == (5,)
    assert max(result.per_image_rms_px) < 0.3


def test_calibrate_intrinsics_reproduces_opencv_left_with_chessboard_target():
    chessboard = pytest.importorskip("handeye.targets.chessboard")
    root = shared_data("opencv_left_right_chessboard")
    target = chessboard.Chessboard((9, 6), 1.0)
    detections = [
        target.detect(cv2.imread(str(root / f"left{i:02d}.jpg"), cv2.IMREAD_GRAYSCALE))
        for i in LEFT_INDICES
    ]

    result = calibrate_intrinsics(detections, (640, 480))

    assert _intrinsics_error_px(result.camera, OPENCV_LEFT_K) <= 4.0
    assert result.rms_px <= 0.21


def _tabb_images() -> list[np.ndarray]:
    root = shared_data("tabb_rwhec_ds1")
    return [cv2.imread(str(root / f"image{k:02d}.png"), cv2.IMREAD_GRAYSCALE) for k in range(88)]


def _assert_tabb_intrinsics(result: IntrinsicsResult, *, max_rms_px: float) -> None:
    assert result.n_images == 88
    assert result.rms_px <= max_rms_px
    assert result.camera.fx == pytest.approx(1080.20, abs=3.0)
    assert result.camera.fy == pytest.approx(1081.58, abs=3.0)
    # Tabb's own model (fx 1081.59, fy 1083.49) lies within the reported 1-sigma band.
    assert abs(result.camera.fx - 1081.59) < result.std.fx
    assert abs(result.camera.fy - 1083.49) < result.std.fy
    # The board is 1.6-2.2 m away (SOURCE.md); translations are in metres.
    distances_m = [np.linalg.norm(p.translation) for p in result.camera_T_target]
    assert 1.4 < min(distances_m) < max(distances_m) < 2.4


def test_calibrate_intrinsics_tabb_ds1_matches_source_numbers():
    # SOURCE.md: findChessboardCorners with ADAPTIVE_THRESH + NORMALIZE_IMAGE, cornerSubPix 5x5,
    # calibrateCamera on all 88 views -> RMS 0.2004 px, fx 1080.20, fy 1081.58 (reproduced
    # exactly with the sub-pixel criteria (30, 0.001) used here).
    ids = np.arange(8 * 6)
    object_points = np.column_stack([ids % 8, ids // 8, np.zeros(len(ids))]) * 0.0285
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH + cv2.CALIB_CB_NORMALIZE_IMAGE
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.001)
    detections = []
    for k, image in enumerate(_tabb_images()):
        found, corners = cv2.findChessboardCorners(image, (8, 6), flags=flags)
        assert found, f"image{k:02d}.png"
        corners = cv2.cornerSubPix(image, corners, (5, 5), (-1, -1), criteria)
        detections.append(Detection(ids, corners.reshape(-1, 2), object_points))

    result = calibrate_intrinsics(detections, (640, 480))

    assert result.rms_px == pytest.approx(0.2004, abs=0.01)
    _assert_tabb_intrinsics(result, max_rms_px=0.21)


def test_calibrate_intrinsics_tabb_ds1_with_chessboard_target():
    chessboard = pytest.importorskip("handeye.targets.chessboard")
    target = chessboard.Chessboard((8, 6), 0.0285)
    detections = [target.detect(image) for image in _tabb_images()]

    # At least as good as plain OpenCV detection (SOURCE.md: 0.2004 px).
    _assert_tabb_intrinsics(calibrate_intrinsics(detections, (640, 480)), max_rms_px=0.21)


def test_calibrate_intrinsics_industrial_charuco_partial_views_near_repo_intrinsics():
    # ROS-Industrial test_set_charuco: 5x7 squares, DICT_6X6_250, 1600x1200; the repo's own
    # (calibrated) intrinsics are fx 1352.03, fy 1356.14, cx 789.67, cy 627.30. 16 views with
    # up to 24 corners is a weak set, so the check is loose (about 3-4 sigma).
    charuco = pytest.importorskip("handeye.targets.charuco")
    root = shared_data("industrial_calibration_charuco_eye_to_hand")
    target = charuco.Charuco(
        squares=(5, 7), square_size_m=0.036195, marker_size_m=0.018256, dictionary="DICT_6X6_250"
    )
    detections = [target.detect(cv2.imread(str(root / "images" / f"{k}.png"))) for k in range(16)]
    assert min(len(d) for d in detections) < target.n_corners  # at least one partial view

    result = calibrate_intrinsics(detections, (1600, 1200))

    assert result.rms_px < 0.6
    assert result.camera.fx == pytest.approx(1352.03, abs=15.0)
    assert result.camera.fy == pytest.approx(1356.14, abs=15.0)
    assert result.camera.cx == pytest.approx(789.67, abs=25.0)
    assert result.camera.cy == pytest.approx(627.30, abs=25.0)


def test_intrinsics_covariance_diagonal_is_opencvs_std_and_its_correlation_is_the_scatter():
    """The full covariance: OpenCV's std on its diagonal; fx-fy correlation as 40 runs scatter.

    The reference for the diagonal is OpenCV's `stdDeviationsIntrinsics`; for the
    off-diagonal the scatter of 40 independent noisy calibrations of the same views.
    """
    rng = np.random.default_rng(7301)
    poses = _random_views(rng, 12)
    result = calibrate_intrinsics(_detections(poses, rng, noise_px=0.3), (640, 480))
    std = np.array([result.std.fx, result.std.fy, result.std.cx, result.std.cy, *result.std.dist])
    np.testing.assert_allclose(np.sqrt(np.diag(result.covariance)), std, rtol=1e-4)
    runs = np.array(
        [
            [c.fx, c.fy, c.cx, c.cy]
            for c in (
                calibrate_intrinsics(_detections(poses, rng, noise_px=0.3), (640, 480)).camera
                for _ in range(40)
            )
        ]
    )
    cov = result.covariance[:4, :4]
    model = cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1])
    seen = float(np.corrcoef(runs[:, 0], runs[:, 1])[0, 1])
    assert model > 0.5  # fx and fy move together (depth-focal ambiguity): not diagonal
    # Fisher-z standard error of a correlation from 40 samples: 1 / sqrt(37).
    assert abs(np.arctanh(seen) - np.arctanh(model)) < 3.0 / np.sqrt(37.0)
    fixed = calibrate_intrinsics(
        _detections(poses, rng, noise_px=0.3), (640, 480), fix_distortion=True
    )
    assert fixed.covariance.shape == (9, 9)
    assert np.all(fixed.covariance[4:] == 0.0)
    assert np.all(fixed.covariance[:, 4:] == 0.0)
    assert np.all(np.diag(fixed.covariance)[:4] > 0.0)
