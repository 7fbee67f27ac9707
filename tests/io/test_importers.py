"""Importers: Tabb, RWHE-Calib/KUKA, arm-demos npz, industrial_calibration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from handeye.choices import Setup
from handeye.data import DATASET_FILE, load_dataset
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.io.importers import (
    import_dataset,
    import_industrial_calibration,
    import_npz,
    import_rwhe,
    import_tabb,
)
from handeye.io.importers.industrial import ARUCO_DICTIONARIES, dictionary_name
from handeye.io.importers.tabb import parse_calibration_object
from handeye.targets import Charuco, Chessboard
from helpers import assert_pose_close, shared_data

BOARD = Chessboard(inner_corners=(9, 6), square_size_m=0.02)


def _random_poses(rng: np.random.Generator, n: int, scale_m: float = 0.8) -> list[Pose]:
    return [
        Pose.from_rotvec(rng.uniform(-1.0, 1.0, 3), rng.uniform(-scale_m, scale_m, 3))
        for _ in range(n)
    ]


def _png(path: Path, value: int = 0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full((12, 16), value, dtype=np.uint8)).save(path)
    return path


# ---- Tabb ---------------------------------------------------------------------------------------


def test_import_tabb_real_dataset_1(tmp_path: Path) -> None:
    source = shared_data("tabb_rwhec_ds1")
    out = tmp_path / "ds1"
    dataset = import_tabb(source, out)
    assert len(dataset.frames) == 88
    assert dataset.setup is Setup.EYE_IN_HAND
    assert dataset.target is not None
    assert (
        dataset.target.as_dict() == Chessboard(inner_corners=(8, 6), square_size_m=0.0285).as_dict()
    )
    assert dataset.camera is None
    # Hand computation from the file's first matrix: B_0 = flange_T_base (mm).
    tokens = (source / "robot_cali.txt").read_text().split()
    b0 = np.array(tokens[1:17], dtype=float).reshape(4, 4)
    expected = np.linalg.inv(b0)
    expected[:3, 3] /= 1000.0
    got = dataset.frames[0].base_T_flange.as_matrix()
    np.testing.assert_allclose(got[:3, :3], expected[:3, :3], atol=2e-6)
    np.testing.assert_allclose(got[:3, 3], expected[:3, 3], atol=5e-6)
    loaded = load_dataset(out)
    assert len(loaded.frames) == 88
    assert loaded.frames[5].image is not None
    # The images are outside the data set folder: named absolutely, so the folder can move.
    assert Path(loaded.frames[5].image).is_absolute()
    assert loaded.image_path(5).resolve() == (source / "image05.png").resolve()
    assert loaded.image_path(87).resolve() == (source / "image87.png").resolve()
    assert_pose_close(
        loaded.frames[0].base_T_flange,
        dataset.frames[0].base_T_flange,
        rot_tol_rad=1e-12,
        trans_tol_m=1e-12,
    )
    assert not (out / "images").exists()


def _tabb_fixture(folder: Path, poses: list[Pose], *, layout: str) -> None:
    blocks = []
    for k, pose in enumerate(poses):
        b = pose.inverse().as_matrix()
        b[:3, 3] *= 1000.0
        blocks.append("\n".join(" ".join(f"{v:.6f}" for v in row) for row in b))
        if layout == "camera0":
            _png(folder / "images" / "camera0" / f"image{k}.png", k)
        else:
            _png(folder / f"image{k}.png", k)
    (folder / "robot_cali.txt").write_text(f"{len(poses)}\n" + "\n\n".join(blocks) + "\n")
    (folder / "calibration_object.txt").write_text(
        "chess_mm_height 30\nchess_mm_width 30\nchess_height 5\nchess_width 7\n"
    )


@pytest.mark.parametrize("layout", ["flat", "camera0"])
def test_import_tabb_layouts_and_copy(
    tmp_path: Path, rng: np.random.Generator, layout: str
) -> None:
    poses = _random_poses(rng, 3)
    source = tmp_path / "src"
    _tabb_fixture(source, poses, layout=layout)
    dataset = import_tabb(source, tmp_path / "out", copy_images=True)
    assert dataset.target is not None
    assert (
        dataset.target.as_dict() == Chessboard(inner_corners=(7, 5), square_size_m=0.03).as_dict()
    )
    for k, (frame, pose) in enumerate(zip(dataset.frames, poses, strict=True)):
        assert_pose_close(frame.base_T_flange, pose, rot_tol_rad=1e-5, trans_tol_m=1e-5)
        assert frame.image == f"images/image{k}.png"
    original = source / ("images/camera0" if layout == "camera0" else ".") / "image2.png"
    assert (tmp_path / "out" / "images" / "image2.png").read_bytes() == original.read_bytes()
    assert len(load_dataset(tmp_path / "out").frames) == 3


def test_parse_calibration_object_forms() -> None:
    board = parse_calibration_object("tile size: 28.5 mm\n8x6 chessboard\n")
    assert board.as_dict() == Chessboard(inner_corners=(8, 6), square_size_m=0.0285).as_dict()
    with pytest.raises(InvalidInputError, match="expected the board size"):
        parse_calibration_object("tile size: 28.5 mm\n")
    with pytest.raises(InvalidInputError, match="expected the square size"):
        parse_calibration_object("8x6 chessboard\n")


def test_import_tabb_errors(tmp_path: Path, rng: np.random.Generator) -> None:
    source = tmp_path / "src"
    _tabb_fixture(source, _random_poses(rng, 2), layout="flat")
    text = (source / "robot_cali.txt").read_text()
    (source / "robot_cali.txt").write_text(text.replace("2\n", "3\n", 1))
    with pytest.raises(
        InvalidInputError,
        match=r"robot_cali\.txt: expected 3 4x4 matrices \(48 numbers\) after the count, got 32",
    ):
        import_tabb(source, tmp_path / "out")
    (source / "robot_cali.txt").write_text(text)
    (source / "image1.png").unlink()
    with pytest.raises(
        InvalidInputError, match=r"tabb: no image for pose 1 .*image01\.png, image1\.png"
    ):
        import_tabb(source, tmp_path / "out")
    _png(source / "image1.png")
    (source / "calibration_object.txt").unlink()
    with pytest.raises(InvalidInputError, match=r"tabb: calibration_object\.txt not found"):
        import_tabb(source, tmp_path / "out")
    dataset = import_tabb(source, tmp_path / "out", target=BOARD)
    assert dataset.target is BOARD
    with pytest.raises(InvalidInputError, match=r"robot_cali\.txt not found"):
        import_tabb(tmp_path / "out", tmp_path / "out2")


def test_import_tabb_rejects_non_rigid_matrix(tmp_path: Path) -> None:
    source = tmp_path / "src"
    _tabb_fixture(source, [Pose.from_rotvec([0.1, 0, 0], [0.5, 0.2, 0.1])], layout="flat")
    lines = (source / "robot_cali.txt").read_text().splitlines()
    lines[1] = "2.0 0.0 0.0 10.0"
    (source / "robot_cali.txt").write_text("\n".join(lines))
    with pytest.raises(
        InvalidInputError, match=r"robot_cali\.txt pose 0: rotation: expected an orthonormal matrix"
    ):
        import_tabb(source, tmp_path / "out")


# ---- RWHE-Calib / KUKA --------------------------------------------------------------------------


def _rwhe_fixture(folder: Path, poses: list[Pose], *, first: int, suffix: str) -> None:
    folder.mkdir(parents=True)
    lines = [" ".join(repr(v) for v in p.as_matrix().reshape(-1).tolist()) for p in poses]
    (folder / "RobotPosesVec.txt").write_text("\n".join(lines) + "\n")
    for k in range(len(poses)):
        path = folder / f"{k + first:02d}{suffix}"
        Image.fromarray(np.full((8, 8), k, dtype=np.uint8)).save(path)


@pytest.mark.parametrize(("first", "suffix"), [(1, ".png"), (0, ".bmp"), (1, ".jpg")])
def test_import_rwhe_numbering(
    tmp_path: Path, rng: np.random.Generator, first: int, suffix: str
) -> None:
    poses = _random_poses(rng, 4)
    source = tmp_path / "kuka"
    _rwhe_fixture(source, poses, first=first, suffix=suffix)
    dataset = import_rwhe(source, tmp_path / "out", target=BOARD, setup="eye-to-hand")
    assert dataset.setup is Setup.EYE_TO_HAND
    assert len(dataset.frames) == 4
    for k, (frame, pose) in enumerate(zip(dataset.frames, poses, strict=True)):
        assert_pose_close(frame.base_T_flange, pose, rot_tol_rad=1e-12, trans_tol_m=1e-12)
        assert frame.name == f"{k + first:02d}"
    assert dataset.meta["image_numbering_starts_at"] == first
    loaded = load_dataset(tmp_path / "out")
    assert loaded.image_path(3).resolve() == (source / f"{3 + first:02d}{suffix}").resolve()


def test_import_rwhe_skips_poses_without_images(tmp_path: Path, rng: np.random.Generator) -> None:
    source = tmp_path / "kuka"
    _rwhe_fixture(source, _random_poses(rng, 5), first=1, suffix=".png")
    (source / "03.png").unlink()
    dataset = import_rwhe(source, tmp_path / "out", target=BOARD)
    assert [f.name for f in dataset.frames] == ["01", "02", "04", "05"]
    assert "1 poses have no image" in dataset.meta["import"]["warnings"][0]


def test_import_rwhe_errors(tmp_path: Path, rng: np.random.Generator) -> None:
    source = tmp_path / "kuka"
    poses = _random_poses(rng, 3)
    _rwhe_fixture(source, poses, first=1, suffix=".png")
    with pytest.raises(InvalidInputError, match="rwhe: target: required"):
        import_dataset("rwhe", source, tmp_path / "out")
    lines = (source / "RobotPosesVec.txt").read_text().splitlines()
    (source / "RobotPosesVec.txt").write_text(
        "\n".join([lines[0], " ".join(lines[1].split()[:12]), lines[2]])
    )
    with pytest.raises(
        InvalidInputError,
        match=r"RobotPosesVec\.txt line 2: expected 16 numbers \(a row-major 4x4\), got 12",
    ):
        import_rwhe(source, tmp_path / "out", target=BOARD)
    m = poses[1].as_matrix()
    m[:3, 3] = [1500.0, 200.0, 900.0]
    (source / "RobotPosesVec.txt").write_text(
        "\n".join([lines[0], " ".join(map(str, m.reshape(-1).tolist())), lines[2]])
    )
    with pytest.raises(
        InvalidInputError,
        match=r"line 2: base_T_flange translation is 1760\.7 m; expected metres — this looks like millimetres",
    ):
        import_rwhe(source, tmp_path / "out", target=BOARD)
    (source / "RobotPosesVec.txt").write_text("\n".join(lines))
    _png(source / "9.png")
    with pytest.raises(
        InvalidInputError, match=r"images numbered from 1 must be 1 \.\. 3 for 3 poses, got \[9\]"
    ):
        import_rwhe(source, tmp_path / "out", target=BOARD)
    (source / "9.png").unlink()
    _png(source / "1.png")
    with pytest.raises(InvalidInputError, match="two images for number 1"):
        import_rwhe(source, tmp_path / "out", target=BOARD)


# ---- arm-demos npz ------------------------------------------------------------------------------


def _npz(path: Path, arm: list[Pose], tag: list[Pose], *, column: bool = True) -> Path:
    def t(poses: list[Pose]) -> np.ndarray:
        a = np.array([p.translation for p in poses])
        return a[:, :, None] if column else a

    np.savez(
        path,
        arm_rotations=np.array([p.rotation for p in arm]),
        arm_translations=t(arm),
        tag_rotations=np.array([p.rotation for p in tag]),
        tag_translations=t(tag),
    )
    return path


@pytest.mark.parametrize("column", [True, False])
def test_import_npz_pose_only(tmp_path: Path, rng: np.random.Generator, column: bool) -> None:
    arm, tag = _random_poses(rng, 6), _random_poses(rng, 6, scale_m=0.5)
    path = _npz(tmp_path / "calib_samples.npz", arm, tag, column=column)
    dataset = import_npz(tmp_path, tmp_path / "out")
    assert dataset.setup is Setup.EYE_IN_HAND
    assert dataset.target is None
    assert [f.kind for f in dataset.frames] == ["pose"] * 6
    loaded = load_dataset(tmp_path / "out")
    for frame, a, b in zip(loaded.frames, arm, tag, strict=True):
        assert_pose_close(frame.base_T_flange, a, rot_tol_rad=1e-12, trans_tol_m=1e-12)
        assert frame.camera_T_target is not None
        assert_pose_close(frame.camera_T_target, b, rot_tol_rad=1e-12, trans_tol_m=1e-12)
    assert import_npz(path, tmp_path / "out2", setup=Setup.EYE_TO_HAND).setup is Setup.EYE_TO_HAND


def test_import_npz_validates_arrays(tmp_path: Path, rng: np.random.Generator) -> None:
    arm, tag = _random_poses(rng, 3), _random_poses(rng, 3)
    path = tmp_path / "s.npz"
    np.savez(path, arm_rotations=np.zeros((3, 3, 3)), arm_translations=np.zeros((3, 3, 1)))
    with pytest.raises(
        InvalidInputError, match=r"s\.npz: missing arrays tag_rotations, tag_translations"
    ):
        import_npz(path, tmp_path / "out")
    np.savez(
        path,
        arm_rotations=np.array([p.rotation for p in arm]),
        arm_translations=np.zeros((3, 4)),
        tag_rotations=np.array([p.rotation for p in tag]),
        tag_translations=np.zeros((3, 3)),
    )
    with pytest.raises(
        InvalidInputError,
        match=r"arm_translations: expected shape \(N, 3, 1\) or \(N, 3\) with N >= 1, got \(3, 4\)",
    ):
        import_npz(path, tmp_path / "out")
    _npz(path, arm, tag[:2])
    with pytest.raises(
        InvalidInputError,
        match="expected the same number of samples in every array, got arm_rotations 3",
    ):
        import_npz(path, tmp_path / "out")
    bad = [Pose.identity(), Pose.identity(), Pose.from_rotvec([0, 0, 0], [0, 0, 2000.0])]
    _npz(path, bad, tag)
    with pytest.raises(
        InvalidInputError, match=r"s\.npz sample 2: base_T_flange translation is 2000\.0 m"
    ):
        import_npz(path, tmp_path / "out")
    (tmp_path / "x.npz").write_bytes(b"garbage")
    with pytest.raises(InvalidInputError, match=r"x\.npz: cannot read as a numpy \.npz archive"):
        import_npz(tmp_path / "x.npz", tmp_path / "out")


# ---- industrial_calibration ---------------------------------------------------------------------


def test_import_industrial_calibration_real_charuco(tmp_path: Path) -> None:
    source = shared_data("industrial_calibration_charuco_eye_to_hand")
    dataset = import_industrial_calibration(source, tmp_path / "ic")
    assert len(dataset.frames) == 16
    assert dataset.setup is Setup.EYE_TO_HAND
    assert dataset.camera is None
    expected = Charuco(
        squares=(5, 7), square_size_m=0.036195, marker_size_m=0.018256, dictionary="DICT_6X6_250"
    )
    assert dataset.target is not None
    assert dataset.target.as_dict() == expected.as_dict()
    # poses/1.yaml starts with "z:"; its values, by key name:
    assert (source / "poses" / "1.yaml").read_text().startswith("z:")
    frame = dataset.frames[1]
    assert frame.name == "1"
    np.testing.assert_allclose(
        frame.base_T_flange.translation,
        [-0.05534076331168009, 0.671557822839395, 0.6493242659074356],
        atol=1e-15,
    )
    quat_xyzw = [-0.5185738279099222, 0.8156548751868672, 0.0932410034123143, 0.2389443970328892]
    np.testing.assert_allclose(
        frame.base_T_flange.rotation, Rotation.from_quat(quat_xyzw).as_matrix(), atol=1e-12
    )
    warnings = dataset.meta["import"]["warnings"]
    assert any("intrinsics are not used" in w for w in warnings)
    repo = dataset.meta["industrial_calibration"]
    assert repo["intrinsics"]["fx"] == pytest.approx(1352.02747)
    assert repo["guesses"]["base_T_camera"]["translation_m"] == pytest.approx(
        [-0.019646, 1.27843, 0.283965]
    )
    assert "flange_T_target" in repo["guesses"]
    loaded = load_dataset(tmp_path / "ic")
    assert loaded.image_path(15).resolve() == (source / "images" / "15.png").resolve()
    assert loaded.camera is None


def test_import_industrial_calibration_given_intrinsics(tmp_path: Path) -> None:
    source = shared_data("industrial_calibration_charuco_eye_to_hand")
    dataset = import_industrial_calibration(
        source / "cal_data.yaml", tmp_path / "ic", use_given_intrinsics=True
    )
    assert dataset.camera is not None
    assert (dataset.camera.width, dataset.camera.height) == (1600, 1200)
    assert dataset.camera.fx == pytest.approx(1352.02747)
    assert dataset.camera.cy == pytest.approx(627.2995)
    assert np.all(dataset.camera.dist == 0.0)
    assert load_dataset(tmp_path / "ic").camera is not None


def _ic_fixture(folder: Path, *, finder: str, pose_text: str = "", cal_extra: str = "") -> Path:
    _png(folder / "images" / "0.png")
    (folder / "poses").mkdir(parents=True)
    (folder / "poses" / "0.yaml").write_text(
        pose_text or "qw: 1.0\nqx: 0\nqy: 0\nqz: 0\nz: 0.5\ny: 0.1\nx: 0.2"
    )
    (folder / "cal_data.yaml").write_text(
        "data:\n  - pose: poses/0.yaml\n    image: images/0.png\n" + finder + cal_extra
    )
    return folder


CHARUCO_FINDER = """target_finder:
  type: CharucoGridTargetFinder
  rows: 6
  cols: 5
  chessboard_dim: 0.04
  aruco_marker_dim: 0.03
  dictionary: 5
"""


def test_import_industrial_calibration_fixture_defaults(tmp_path: Path) -> None:
    source = _ic_fixture(tmp_path / "src", finder=CHARUCO_FINDER)
    dataset = import_industrial_calibration(source, tmp_path / "out")
    assert dataset.setup is Setup.EYE_IN_HAND  # no static_camera key
    assert dataset.target is not None
    expected = Charuco(
        squares=(5, 6),
        square_size_m=0.04,
        marker_size_m=0.03,
        dictionary="DICT_5X5_100",
        legacy_pattern=True,
    )
    assert dataset.target.as_dict() == expected.as_dict()
    assert_pose_close(
        dataset.frames[0].base_T_flange,
        Pose.from_rotvec([0, 0, 0], [0.2, 0.1, 0.5]),
        rot_tol_rad=1e-12,
        trans_tol_m=1e-12,
    )


def test_import_industrial_calibration_errors(tmp_path: Path) -> None:
    circle = "target_finder:\n  type: ModifiedCircleGridTargetFinder\n  rows: 10\n  cols: 10\n"
    source = _ic_fixture(tmp_path / "a", finder=circle)
    with pytest.raises(
        InvalidInputError,
        match=r"target_finder\.type: ModifiedCircleGridTargetFinder \(modified circle grid\) is not supported",
    ):
        import_industrial_calibration(source, tmp_path / "out")
    source = _ic_fixture(
        tmp_path / "b", finder=CHARUCO_FINDER, pose_text="x: 0\ny: 0\nz: 0\nqx: 0\nqy: 0\nqz: 0"
    )
    with pytest.raises(
        InvalidInputError,
        match=r"poses/0\.yaml: missing qw \(expected keys x, y, z, qx, qy, qz, qw\)",
    ):
        import_industrial_calibration(source, tmp_path / "out")
    source = _ic_fixture(tmp_path / "c", finder=CHARUCO_FINDER, cal_extra="intrinsics: [1, 2\n")
    with pytest.raises(
        InvalidInputError, match=r"cal_data\.yaml: invalid YAML at line \d+, column \d+"
    ):
        import_industrial_calibration(source, tmp_path / "out")
    source = _ic_fixture(
        tmp_path / "d", finder=CHARUCO_FINDER.replace("dictionary: 5", "dictionary: 99")
    )
    with pytest.raises(
        InvalidInputError,
        match=r"target_finder\.dictionary: expected an OpenCV predefined dictionary .* got 99",
    ):
        import_industrial_calibration(source, tmp_path / "out")
    source = _ic_fixture(tmp_path / "e", finder=CHARUCO_FINDER)
    with pytest.raises(InvalidInputError, match="needs an 'intrinsics' block"):
        import_industrial_calibration(source, tmp_path / "out", use_given_intrinsics=True)
    (source / "images" / "0.png").unlink()
    with pytest.raises(
        InvalidInputError, match=r"cal_data\.yaml data\[0\]: image 'images/0\.png' not found"
    ):
        import_industrial_calibration(source, tmp_path / "out")


def test_dictionary_names_match_opencv_enum() -> None:
    aruco = pytest.importorskip("cv2").aruco
    for value, name in enumerate(ARUCO_DICTIONARIES):
        assert getattr(aruco, name) == value
    assert dictionary_name(10) == "DICT_6X6_250"


def test_import_dataset_rejects_unknown_kind_and_options(tmp_path: Path) -> None:
    with pytest.raises(
        InvalidInputError,
        match=r"import format: expected one of tabb, rwhe, npz, industrial-calibration.*, got 'bag'",
    ):
        import_dataset("bag", tmp_path, tmp_path / "out")
    with pytest.raises(
        InvalidInputError, match="use_given_intrinsics applies to industrial-calibration only"
    ):
        import_dataset("tabb", tmp_path, tmp_path / "out", use_given_intrinsics=True)
    assert not (tmp_path / "out" / DATASET_FILE).exists()
