"""The data set format `handeye.dataset/1`: validation, round trips, atomic writes."""

from __future__ import annotations

import copy
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handeye.camera import CameraModel
from handeye.choices import FrameKind, Setup
from handeye.data import (
    DATASET_FILE,
    FORMAT_TAG,
    Dataset,
    Frame,
    append_frame,
    dataset_from_dict,
    dataset_to_dict,
    load_dataset,
    save_dataset,
    stored_image_path,
)
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.targets import Chessboard
from helpers import assert_pose_close

BOARD = Chessboard(inner_corners=(8, 6), square_size_m=0.025)
CAMERA = CameraModel.from_focal(
    1280, 720, 900.0, 905.0, 640.5, 360.2, dist=[0.1, -0.2, 0.0, 0.001, 0.05]
)


def _pose(rotvec: Any = (0.1, -0.2, 0.3), t: Any = (0.4, -0.1, 0.6)) -> Pose:
    return Pose.from_rotvec(np.asarray(rotvec, dtype=float), np.asarray(t, dtype=float))


def _document() -> dict[str, Any]:
    """A valid document with one frame of each kind (image images/000.png must exist)."""
    return {
        "format": FORMAT_TAG,
        "setup": "eye-in-hand",
        "target": BOARD.as_dict(),
        "camera": CAMERA.as_dict(),
        "meta": {"robot": "ur5e", "note": "unit test"},
        "frames": [
            {"base_T_flange": _pose().as_matrix().tolist(), "image": "images/000.png", "name": "a"},
            {
                "base_T_flange": _pose((0.0, 0.3, 0.0)).as_matrix().tolist(),
                "corners": {"ids": [0, 1, 9], "pixels": [[10.5, 20.0], [30.0, 20.5], [31.0, 40.0]]},
                "time_s": 12.5,
            },
            {
                "base_T_flange": _pose((0.2, 0.0, 0.0)).as_matrix().tolist(),
                "camera_T_target": _pose((0.0, 0.0, 1.0), (0.0, 0.1, 0.8)).as_matrix().tolist(),
                "meta": {"tracker": "optitrack"},
                "joints_rad": [0.1, 0.2],
                "vendor_frame_key": 7,
            },
        ],
    }


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "000.png").write_bytes(b"not really a png")
    return tmp_path


def _png(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"not really a png")
    return path


def _write(folder: Path, document: Any) -> Path:
    path = folder / DATASET_FILE
    path.write_text(json.dumps(document), encoding="utf-8")
    return path


# ---- valid data sets ----------------------------------------------------------------------------


def test_dataset_load_all_frame_kinds(folder: Path) -> None:
    _write(folder, _document())
    dataset = load_dataset(folder)
    assert dataset.setup is Setup.EYE_IN_HAND
    assert [f.kind for f in dataset.frames] == ["image", "corners", "pose"]
    assert dataset.frames[1].kind is FrameKind.CORNERS
    assert dataset.target is not None
    assert dataset.target.as_dict() == BOARD.as_dict()
    assert dataset.camera is not None
    assert np.allclose(dataset.camera.K, CAMERA.K)
    assert dataset.image_path(0) == folder / "images" / "000.png"
    corners = dataset.frames[1].corners
    assert corners is not None
    assert corners.ids.tolist() == [0, 1, 9]
    np.testing.assert_allclose(corners.object_points[2], [0.025, 0.025, 0.0])
    assert dataset.frames[1].time_s == 12.5
    assert dataset.frames[0].name == "a"
    assert dataset.meta["robot"] == "ur5e"


def test_dataset_accepts_json_file_path(folder: Path) -> None:
    path = _write(folder, _document())
    assert len(load_dataset(path).frames) == 3


def test_dataset_round_trip_preserves_meta_and_extra_keys(folder: Path, tmp_path: Path) -> None:
    document = _document()
    document["vendor_block"] = {"x": [1, 2]}
    _write(folder, document)
    dataset = load_dataset(folder)
    assert dataset.extra == {"vendor_block": {"x": [1, 2]}}
    assert dataset.frames[2].extra == {"vendor_frame_key": 7}
    assert dataset.frames[2].joints_rad == (0.1, 0.2)
    assert dataset.frames[2].meta == {"tracker": "optitrack"}
    save_dataset(dataset, folder)
    again = json.loads((folder / DATASET_FILE).read_text())
    assert again["meta"] == document["meta"]
    assert again["vendor_block"] == {"x": [1, 2]}
    assert again["frames"][2]["joints_rad"] == [0.1, 0.2]
    assert again["frames"][2]["vendor_frame_key"] == 7
    assert again["frames"][2]["meta"] == {"tracker": "optitrack"}
    assert again["frames"][1]["time_s"] == 12.5
    assert again["frames"][0]["name"] == "a"


def test_dataset_robot_and_joints_round_trip(folder: Path, tmp_path: Path) -> None:
    from handeye.kinematics import UR5E

    document = _document()
    dh = [
        [a, al, d, th]
        for a, al, d, th in zip(
            UR5E.a_m, UR5E.alpha_rad, UR5E.d_m, UR5E.theta_offset_rad, strict=True
        )
    ]
    document["robot"] = {"dh": dh, "convention": "standard"}
    q = [0.1, -1.2, 1.0, -0.5, -1.4, 0.3]
    document["frames"][2]["joints_rad"] = q
    _write(folder, document)
    dataset = load_dataset(folder)
    assert dataset.frames[2].joints_rad == tuple(q)
    assert dataset.frames[0].joints_rad is None
    arm = dataset.robot.arm()
    assert_pose_close(arm.flange_pose(q), UR5E.flange_pose(q), rot_tol_rad=1e-12, trans_tol_m=1e-12)
    save_dataset(dataset, tmp_path / "copy")
    again = json.loads((tmp_path / "copy" / DATASET_FILE).read_text())
    assert again["robot"] == {"dh": dh, "convention": "standard"}
    assert again["frames"][2]["joints_rad"] == q
    assert "joints_rad" not in again["frames"][0]
    named = dataset_from_dict({**document, "robot": {"model": "ur5e"}}, root=None)
    assert named.robot.arm() is UR5E


def test_dataset_target_may_be_absent_when_all_frames_are_pose_only(folder: Path) -> None:
    document = _document()
    del document["target"]
    document["frames"] = document["frames"][2:]
    _write(folder, document)
    dataset = load_dataset(folder)
    assert dataset.target is None
    assert dataset_to_dict(dataset).get("target") is None


def test_dataset_camera_is_optional(folder: Path) -> None:
    document = _document()
    del document["camera"]
    _write(folder, document)
    assert load_dataset(folder).camera is None


def test_dataset_rounded_rotation_is_accepted_and_projected() -> None:
    m = _pose().as_matrix()
    rounded = np.round(m, 6)
    pose = Pose.from_matrix(rounded)
    assert_pose_close(pose, _pose(), rot_tol_rad=1e-5, trans_tol_m=1e-6)
    skewed = m.copy()
    skewed[0, 0] += 0.01
    with pytest.raises(InvalidInputError, match="orthonormal"):
        Pose.from_matrix(skewed)


# ---- invalid data sets: each fails with a message naming frame, field, expected, got ------------


def _broken(mutate: Any) -> dict[str, Any]:
    document = _document()
    mutate(document)
    return document


def _set_frame(index: int, key: str, value: Any) -> Any:
    return lambda d: d["frames"][index].__setitem__(key, value)


def _matrix_mm() -> list[list[float]]:
    m = _pose(t=(1.2, 0.9, 0.3)).as_matrix()
    m[:3, 3] *= 1000.0
    return m.tolist()


REFLECTION = np.diag([1.0, 1.0, -1.0, 1.0]).tolist()
BAD_LAST_ROW = (np.eye(4) + np.diag([0.0, 0.0, 0.0, 1.0])).tolist()

INVALID_CASES = [
    ("wrong_shape", _set_frame(0, "base_T_flange", np.eye(4)[:3].tolist()),
     r"frame 0: base_T_flange: expected a 4x4 matrix, got shape \(3, 4\)"),
    ("not_numbers", _set_frame(0, "base_T_flange", [[1, 0], [0, 1, 2]]),
     r"frame 0: base_T_flange: expected a 4x4 matrix of numbers"),
    ("reflection", _set_frame(1, "base_T_flange", REFLECTION),
     r"frame 1: base_T_flange: rotation: expected det = \+1 .*got det = -1"),
    ("last_row", _set_frame(0, "base_T_flange", BAD_LAST_ROW),
     r"frame 0: base_T_flange: expected last row \[0, 0, 0, 1\].*not a rigid transform"),
    ("not_orthonormal", _set_frame(2, "camera_T_target", (np.eye(4) * 1.1 + np.diag([0, 0, 0, -0.1])).tolist()),
     r"frame 2: camera_T_target: rotation: expected an orthonormal matrix"),
    ("millimetres", _set_frame(0, "base_T_flange", _matrix_mm()),
     r"frame 0: base_T_flange translation is 1529\.7 m; expected metres — this looks like "
     r"millimetres \(divide by 1000\)"),
    ("camera_T_target_mm", _set_frame(2, "camera_T_target", _matrix_mm()),
     r"frame 2: camera_T_target translation is 1529\.7 m; expected metres"),
    ("missing_image", _set_frame(0, "image", "images/404.png"),
     r"frame 0: image 'images/404\.png' not found at .*404\.png"),
    ("unknown_target", lambda d: d["target"].__setitem__("type", "circlegrid"),
     r"target\.type: expected one of 'chessboard', 'charuco', 'aprilgrid', got 'circlegrid'"),
    ("duplicate_ids", lambda d: d["frames"][1]["corners"].__setitem__("ids", [0, 1, 1]),
     r"frame 1: corners\.ids: expected unique ids, got duplicates \[1\]"),
    ("ids_outside", lambda d: d["frames"][1]["corners"].__setitem__("ids", [0, 48, 60]),
     r"frame 1: corners\.ids: expected ids in 0 \.\. 47 for this chessboard target, got \[48, 60\]"),
    ("negative_id", lambda d: d["frames"][1]["corners"].__setitem__("ids", [-1, 1, 2]),
     r"frame 1: corners\.ids: expected ids in 0 \.\. 47.*got \[-1\]"),
    ("float_ids", lambda d: d["frames"][1]["corners"].__setitem__("ids", [0, 1.5, 2]),
     r"frame 1: corners\.ids: expected a list of integers"),
    ("count_mismatch", lambda d: d["frames"][1]["corners"]["pixels"].pop(),
     r"frame 1: corners: expected as many pixels as ids, got 3 ids and 2 pixels"),
    ("pixel_shape", lambda d: d["frames"][1]["corners"].__setitem__("pixels", [[1, 2, 3]] * 3),
     r"frame 1: corners\.pixels: expected finite \[\[u, v\], \.\.\.\] of shape \(N, 2\), got shape \(3, 3\)"),
    ("no_kind", lambda d: d["frames"][2].pop("camera_T_target"),
     r"frame 2: expected exactly one of image, corners, camera_T_target, got none"),
    ("two_kinds", _set_frame(0, "camera_T_target", np.eye(4).tolist()),
     r"frame 0: expected exactly one of image, corners, camera_T_target, got image and camera_T_target"),
    ("missing_pose", lambda d: d["frames"][1].pop("base_T_flange"),
     r"frame 1: missing base_T_flange \(expected a 4x4 matrix in metres\)"),
    ("unknown_setup", lambda d: d.__setitem__("setup", "eye-on-hand"),
     r"setup: expected 'eye-in-hand' or 'eye-to-hand', got 'eye-on-hand'"),
    ("missing_setup", lambda d: d.pop("setup"), r"setup: missing"),
    ("wrong_format", lambda d: d.__setitem__("format", "handeye.dataset/2"),
     r"format: expected 'handeye\.dataset/1', got 'handeye\.dataset/2'"),
    ("missing_format", lambda d: d.pop("format"), r"format: missing; expected"),
    ("empty_frames", lambda d: d.__setitem__("frames", []),
     r"frames: expected a non-empty list of frames, got an empty list"),
    ("no_frames", lambda d: d.pop("frames"), r"frames: expected a non-empty list of frames"),
    ("target_missing_for_images", lambda d: d.pop("target"),
     r"target: missing; expected a target because frame 0 has image"),
    ("bad_camera", lambda d: d["camera"].pop("K"), r"camera\.K: missing"),
    ("bad_time", _set_frame(1, "time_s", "noon"),
     r"frame 1: time_s: expected a finite number of seconds, got 'noon'"),
    ("bad_meta", lambda d: d.__setitem__("meta", [1, 2]), r"meta: expected an object, got list"),
    ("bad_joints", _set_frame(2, "joints_rad", [0.1, "x"]),
     r"frame 2: joints_rad: expected a list of finite joint positions in radians"),
    ("joint_count", lambda d: d.__setitem__("robot", {"model": "ur5e"}),
     r"frame 2: joints_rad: expected 6 values \(one per joint of the data set's robot\), got 2"),
    ("unknown_robot", lambda d: d.__setitem__("robot", {"model": "kuka"}),
     r"robot: expected one of 'ur3e', 'ur5e', 'ur10e', 'ur16e', 'panda', got 'kuka'"),
    ("bad_dh", lambda d: d.__setitem__("robot", {"dh": [[0.1, 0.2, 0.3]]}),
     r"robot\.dh: expected rows of 4 finite numbers"),
    ("bad_convention", lambda d: d.__setitem__("robot", {"dh": [[0, 0, 0, 0]] * 2, "convention": "craig"}),
     r"robot\.convention: expected 'standard' or 'modified', got 'craig'"),
    ("robot_both", lambda d: d.__setitem__("robot", {"model": "ur5e", "dh": [[0, 0, 0, 0]]}),
     r"robot: expected exactly one of 'model' or 'dh'"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("mutate", "pattern"), [c[1:] for c in INVALID_CASES], ids=[c[0] for c in INVALID_CASES]
)
def test_dataset_load_rejects_invalid(folder: Path, mutate: Any, pattern: str) -> None:
    path = _write(folder, _broken(mutate))
    with pytest.raises(InvalidInputError, match=pattern) as info:
        load_dataset(folder)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")


def test_dataset_load_rejects_truncated_json(folder: Path) -> None:
    text = json.dumps(_document(), indent=1)
    (folder / DATASET_FILE).write_text(text[: len(text) // 2])
    with pytest.raises(
        InvalidInputError, match=r"dataset\.json: invalid JSON at line \d+, column \d+: "
    ):
        load_dataset(folder)


def test_dataset_load_rejects_invalid_json_with_position(folder: Path) -> None:
    (folder / DATASET_FILE).write_text(
        '{\n  "format": "handeye.dataset/1",\n  "setup" "eye-in-hand"\n}'
    )
    with pytest.raises(
        InvalidInputError, match=r"invalid JSON at line 3, column 11: Expecting ':'"
    ):
        load_dataset(folder)


def test_dataset_load_rejects_nan(folder: Path) -> None:
    text = json.dumps(_document()).replace("12.5", "NaN")
    (folder / DATASET_FILE).write_text(text)
    with pytest.raises(InvalidInputError, match="NaN is not valid JSON"):
        load_dataset(folder)


def test_dataset_load_rejects_missing_file(tmp_path: Path) -> None:
    with pytest.raises(
        InvalidInputError, match=r"no dataset\.json at .*expected a data set folder"
    ):
        load_dataset(tmp_path)


def test_dataset_from_dict_without_root_skips_file_checks() -> None:
    document = _document()
    document["frames"][0]["image"] = "nowhere/x.png"
    dataset = dataset_from_dict(document, root=None)
    with pytest.raises(InvalidInputError, match="relative, but the data set has no root"):
        dataset.image_path(0)
    with pytest.raises(
        InvalidInputError, match="frame 1: expected an image frame, got a corners frame"
    ):
        dataset.image_path(1)
    with pytest.raises(InvalidInputError, match=r"frame index: expected 0 \.\. 2, got 7"):
        dataset.image_path(7)


# ---- the Python API -----------------------------------------------------------------------------


def test_frame_requires_exactly_one_payload() -> None:
    with pytest.raises(InvalidInputError, match="got none"):
        Frame(base_T_flange=_pose())
    with pytest.raises(InvalidInputError, match="got image and camera_T_target"):
        Frame(base_T_flange=_pose(), image="a.png", camera_T_target=_pose())
    with pytest.raises(InvalidInputError, match="base_T_flange: expected a Pose, got array"):
        Frame(base_T_flange=np.eye(4), image="a.png")  # type: ignore[arg-type]
    assert Frame(base_T_flange=_pose(), camera_T_target=_pose()).kind == "pose"


def test_dataset_rejects_corner_ids_outside_target() -> None:
    big = Chessboard(inner_corners=(10, 10), square_size_m=0.02)
    detection = big.detection_from_corners([99], [[1.0, 2.0]])
    frame = Frame(base_T_flange=_pose(), corners=detection)
    with pytest.raises(
        InvalidInputError, match=r"frame 0: corners\.ids: expected ids in 0 \.\. 47"
    ):
        Dataset(setup=Setup.EYE_IN_HAND, target=BOARD, frames=(frame,))


def test_dataset_is_immutable(folder: Path) -> None:
    _write(folder, _document())
    dataset = load_dataset(folder)
    with pytest.raises(AttributeError):
        dataset.frames = ()  # type: ignore[misc]
    with pytest.raises(TypeError):
        dataset.meta["robot"] = "other"  # type: ignore[index]


# ---- saving -------------------------------------------------------------------------------------


def test_save_dataset_stores_images_outside_another_folder_by_absolute_path(
    folder: Path, tmp_path: Path
) -> None:
    _write(folder, _document())
    dataset = load_dataset(folder)
    other = tmp_path / "elsewhere" / "copy"
    path = save_dataset(dataset, other)
    assert path == other / DATASET_FILE
    moved = load_dataset(other)
    image = folder / "images" / "000.png"
    assert moved.frames[0].image == str(image)
    assert moved.image_path(0) == image
    # The saved folder survives a move: its images are named absolutely.
    shutil.move(other, tmp_path / "moved")
    assert load_dataset(tmp_path / "moved").image_path(0) == image


def test_save_dataset_stores_images_inside_the_folder_relative_to_it(tmp_path: Path) -> None:
    inside = tmp_path / "set"
    _png(inside / "shots" / "a.png")
    elsewhere = tmp_path / "work"
    elsewhere.mkdir()
    frames = (
        Frame(base_T_flange=_pose(), image="../set/shots/a.png"),
        Frame(base_T_flange=_pose(), image=str(inside / "shots" / "a.png")),
    )
    dataset = Dataset(setup=Setup.EYE_IN_HAND, target=BOARD, frames=frames, root=elsewhere)
    save_dataset(dataset, inside)
    saved = json.loads((inside / DATASET_FILE).read_text())
    assert [f["image"] for f in saved["frames"]] == ["shots/a.png", "shots/a.png"]
    shutil.copytree(inside, tmp_path / "copy")
    shutil.rmtree(inside)
    copy = load_dataset(tmp_path / "copy")
    assert copy.image_path(0) == tmp_path / "copy" / "shots" / "a.png"


def test_stored_image_path_rule(tmp_path: Path) -> None:
    _png(tmp_path / "set" / "images" / "0.png")
    _png(tmp_path / "other" / "1.png")
    assert stored_image_path(tmp_path / "set" / "images" / "0.png", tmp_path / "set") == (
        "images/0.png"
    )
    assert stored_image_path(tmp_path / "other" / "1.png", tmp_path / "set") == str(
        tmp_path / "other" / "1.png"
    )
    assert stored_image_path(tmp_path / "set" / ".." / "other" / "1.png", tmp_path / "set") == (
        str(tmp_path / "set" / ".." / "other" / "1.png")
    )


def test_load_dataset_missing_image_names_copy_images(folder: Path) -> None:
    _write(folder, _document())
    (folder / "images" / "000.png").unlink()
    with pytest.raises(
        InvalidInputError, match=r"image 'images/000\.png' not found.*--copy-images"
    ):
        load_dataset(folder)


def test_save_dataset_refuses_missing_images_and_empty(tmp_path: Path) -> None:
    frame = Frame(base_T_flange=_pose(), image="missing.png")
    dataset = Dataset(setup=Setup.EYE_IN_HAND, target=BOARD, frames=(frame,), root=tmp_path)
    with pytest.raises(InvalidInputError, match=r"frame 0: image 'missing\.png' not found"):
        save_dataset(dataset, tmp_path)
    empty = Dataset(setup=Setup.EYE_IN_HAND, target=BOARD)
    with pytest.raises(InvalidInputError, match="expected at least one frame"):
        save_dataset(empty, tmp_path)
    assert not (tmp_path / DATASET_FILE).exists()


def test_save_dataset_is_atomic_on_failure(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _write(folder, _document())
    before = (folder / DATASET_FILE).read_text()
    dataset = load_dataset(folder)

    def failing_replace(src: Any, dst: Any) -> None:
        msg = "disk full"
        raise OSError(msg)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        save_dataset(dataset, folder)
    assert (folder / DATASET_FILE).read_text() == before
    assert sorted(p.name for p in folder.iterdir()) == [DATASET_FILE, "images"]


def test_save_dataset_writes_one_matrix_row_per_line(folder: Path) -> None:
    _write(folder, _document())
    save_dataset(load_dataset(folder), folder)
    text = (folder / DATASET_FILE).read_text()
    row = json.dumps(_pose().as_matrix().tolist()[3])
    assert f"      {row}" in text or row in text
    assert json.loads(text)["format"] == FORMAT_TAG


def test_append_frame_grows_the_data_set(folder: Path) -> None:
    _write(folder, _document())
    new = Frame(base_T_flange=_pose((0.0, 0.0, 0.5)), image="images/000.png", name="again")
    grown = append_frame(folder, new)
    assert len(grown.frames) == 4
    loaded = load_dataset(folder)
    assert len(loaded.frames) == 4
    assert loaded.frames[3].name == "again"
    assert_pose_close(
        loaded.frames[3].base_T_flange, new.base_T_flange, rot_tol_rad=1e-12, trans_tol_m=1e-12
    )
    assert sorted(p.name for p in folder.iterdir()) == [DATASET_FILE, "images"]


def test_append_frame_rejects_a_frame_that_does_not_fit(folder: Path) -> None:
    _write(folder, _document())
    before = (folder / DATASET_FILE).read_text()
    with pytest.raises(InvalidInputError, match=r"frame 3: image 'images/999\.png' not found"):
        append_frame(folder, Frame(base_T_flange=_pose(), image="images/999.png"))
    big = Chessboard(inner_corners=(10, 10), square_size_m=0.02)
    outside = Frame(base_T_flange=_pose(), corners=big.detection_from_corners([70], [[1.0, 1.0]]))
    with pytest.raises(
        InvalidInputError, match=r"frame 3: corners\.ids: expected ids in 0 \.\. 47"
    ):
        append_frame(folder, outside)
    assert (folder / DATASET_FILE).read_text() == before


# ---- property: save -> load round trip ----------------------------------------------------------

rotvecs = st.tuples(*[st.floats(-1.8, 1.8)] * 3).filter(lambda v: float(np.linalg.norm(v)) < 3.1)
translations = st.tuples(*[st.floats(-5.0, 5.0)] * 3)
poses = st.builds(lambda r, t: _pose(r, t), rotvecs, translations)
corner_sets = st.lists(st.integers(0, BOARD.n_corners - 1), min_size=1, max_size=12, unique=True)
pixels = st.floats(-100.0, 2000.0)
cameras = st.one_of(
    st.none(),
    st.builds(
        lambda f, c, d: CameraModel.from_focal(640, 480, f, f * 1.01, c[0], c[1], dist=d),
        st.floats(100.0, 3000.0),
        st.tuples(st.floats(0.0, 640.0), st.floats(0.0, 480.0)),
        st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
    ),
)


@st.composite
def frames(draw: Any) -> Frame:
    kind = draw(st.sampled_from(["image", "corners", "pose"]))
    base_T_flange = draw(poses)
    if kind == "image":
        return Frame(
            base_T_flange=base_T_flange,
            image="img.png",
            name=draw(st.none() | st.text(min_size=1, max_size=5)),
        )
    if kind == "pose":
        return Frame(base_T_flange=base_T_flange, camera_T_target=draw(poses))
    ids = draw(corner_sets)
    px = [[draw(pixels), draw(pixels)] for _ in ids]
    return Frame(base_T_flange=base_T_flange, corners=BOARD.detection_from_corners(ids, px))


@settings(max_examples=60, deadline=None)
@given(
    frame_list=st.lists(frames(), min_size=1, max_size=5),
    camera=cameras,
    setup=st.sampled_from(Setup),
)
def test_dataset_save_load_round_trip_property(
    frame_list: list[Frame], camera: CameraModel | None, setup: Setup
) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "img.png").write_bytes(b"x")
        dataset = Dataset(
            setup=setup, target=BOARD, camera=camera, frames=tuple(frame_list), root=root
        )
        save_dataset(dataset, root)
        loaded = load_dataset(root)
    assert loaded.setup is setup
    assert len(loaded.frames) == len(frame_list)
    for got, want in zip(loaded.frames, frame_list, strict=True):
        assert got.kind == want.kind
        assert_pose_close(
            got.base_T_flange, want.base_T_flange, rot_tol_rad=1e-12, trans_tol_m=1e-12
        )
        if want.camera_T_target is not None:
            assert got.camera_T_target is not None
            assert_pose_close(
                got.camera_T_target, want.camera_T_target, rot_tol_rad=1e-12, trans_tol_m=1e-12
            )
        if want.corners is not None:
            assert got.corners is not None
            assert got.corners.ids.tolist() == want.corners.ids.tolist()
            np.testing.assert_array_equal(got.corners.pixels, want.corners.pixels)
            np.testing.assert_array_equal(got.corners.object_points, want.corners.object_points)
        assert got.image == want.image
        assert got.name == want.name
    if camera is None:
        assert loaded.camera is None
    else:
        assert loaded.camera is not None
        np.testing.assert_array_equal(loaded.camera.K, camera.K)
        np.testing.assert_array_equal(loaded.camera.dist, camera.dist)
        assert (loaded.camera.width, loaded.camera.height) == (camera.width, camera.height)


def test_dataset_to_dict_is_json_and_reparses(folder: Path) -> None:
    _write(folder, _document())
    dataset = load_dataset(folder)
    document = json.loads(json.dumps(dataset_to_dict(dataset)))
    again = dataset_to_dict(dataset_from_dict(copy.deepcopy(document), root=folder))
    for got, want in zip(again.pop("frames"), document.pop("frames"), strict=True):
        for key in ("base_T_flange", "camera_T_target"):
            if key in want:
                np.testing.assert_allclose(got.pop(key), want.pop(key), rtol=0, atol=1e-15)
        assert got == want
    assert again == document


def test_save_dataset_rejects_non_json_meta(tmp_path: Path) -> None:
    frame = Frame(base_T_flange=_pose(), camera_T_target=_pose())
    for meta, pattern in [
        ({"x": float("nan")}, "JSON: expected finite numbers, got nan"),
        ({"x": {1, 2}}, "JSON: expected numbers, strings, lists or objects, got a set"),
    ]:
        dataset = Dataset(setup=Setup.EYE_TO_HAND, target=None, frames=(frame,), meta=meta)
        with pytest.raises(InvalidInputError, match=pattern):
            save_dataset(dataset, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_dataset_robot_stream_key_round_trip_and_moves(tmp_path: Path) -> None:
    from handeye.data import RobotStreamRef, dataset_from_dict, dataset_to_dict, save_dataset

    pose = Pose.from_rotvec([0.1, 0.2, 0.3], [0.1, 0.0, 0.2])
    doc = {
        "format": "handeye.dataset/1",
        "setup": "eye-in-hand",
        "robot_stream": {"file": "robot_stream.csv", "estimate_time_offset": True},
        "frames": [
            {
                "time_s": 1.5,
                "base_T_flange": pose.as_matrix().tolist(),
                "camera_T_target": pose.as_matrix().tolist(),
            }
        ],
    }
    dataset = dataset_from_dict(doc, root=tmp_path / "a")
    assert dataset.robot_stream == RobotStreamRef(
        file="robot_stream.csv", estimate_time_offset=True
    )
    assert dataset.robot_stream_path() == tmp_path / "a" / "robot_stream.csv"
    assert dataset_to_dict(dataset)["robot_stream"]["max_gap_s"] == 0.1
    # Saved elsewhere, the data set still names the same stream file.
    save_dataset(dataset, tmp_path / "b")
    moved = load_dataset(tmp_path / "b")
    assert moved.robot_stream_path() == (tmp_path / "a" / "robot_stream.csv").resolve()
    bad = {**doc, "robot_stream": {"file": "s.csv", "max_gap_s": -1}}
    with pytest.raises(InvalidInputError, match=r"robot_stream.max_gap_s: expected a positive"):
        dataset_from_dict(bad, root=None)
