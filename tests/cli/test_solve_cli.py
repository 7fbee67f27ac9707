"""End-to-end `handeye import` + `handeye solve` on the real data sets, and bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from handeye.calibration.prepare import prepare_dataset
from handeye.cli.main import main
from handeye.data import load_dataset
from handeye.geometry import Pose
from helpers import shared_data

# Tabb's published hand->camera Z (SOURCE.md); the eye-in-hand answer is inv(Z), mm -> m.
TABB_Z = np.array(
    [
        [0.997365, -0.0725279, 0.00171889, 8.98549],
        [0.072544, 0.997283, -0.0128158, 29.718],
        [-0.000784715, 0.0129068, 0.999916, -2.96242],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def tabb_reference() -> Pose:
    z = TABB_Z.copy()
    z[:3, 3] /= 1000.0
    return Pose.from_matrix(z).inverse()


def run_json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    capsys.readouterr()
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def import_set(kind: str, source: Path, out: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    assert main(["-q", "import", kind, str(source), str(out)]) == 0
    capsys.readouterr()
    return out


def _opencv_mounts(data: Path) -> dict[str, Pose]:
    """Each closed form's flange_T_camera from OpenCV itself, called here with OpenCV's own
    conventions on the frames the solve uses (its robot poses and PnP camera poses)."""
    prepared = prepare_dataset(load_dataset(data))
    flange, camera = list(prepared.base_T_flange), list(prepared.camera_T_target)

    def rt(poses: list[Pose]) -> tuple[list[np.ndarray], list[np.ndarray]]:
        return [p.rotation for p in poses], [p.translation.reshape(3, 1) for p in poses]

    (r_g2b, t_g2b), (r_t2c, t_t2c) = rt(flange), rt(camera)
    mounts = {}
    for name in ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS"):
        r, t = cv2.calibrateHandEye(
            R_gripper2base=r_g2b,
            t_gripper2base=t_g2b,
            R_target2cam=r_t2c,
            t_target2cam=t_t2c,
            method=getattr(cv2, f"CALIB_HAND_EYE_{name}"),
        )
        mounts[name] = Pose(r, t.ravel())  # cam2gripper
    r_b2g, t_b2g = rt([p.inverse() for p in flange])
    for name in ("SHAH", "LI"):
        _, _, r, t = cv2.calibrateRobotWorldHandEye(
            R_world2cam=r_t2c,
            t_world2cam=t_t2c,
            R_base2gripper=r_b2g,
            t_base2gripper=t_b2g,
            method=getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{name}"),
        )
        mounts[name] = Pose(r, t.ravel()).inverse()  # gripper2cam, inverted
    return mounts


@pytest.mark.slow
def test_solve_tabb_all_methods_are_opencvs_on_the_same_frames(tmp_path, capsys):
    data = import_set("tabb", shared_data("tabb_rwhec_ds1"), tmp_path / "tabb", capsys)
    doc = run_json(
        capsys, ["-q", "solve", str(data), "--solver", "opencv", "--method", "all", "--json"]
    )
    assert doc["format"] == "handeye.result/1"
    assert doc["setup"] == "eye-in-hand"
    assert sum(f["used"] for f in doc["frames"]) == 88
    assert set(doc["methods"]) == {"TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS", "SHAH", "LI"}
    # Every method is OpenCV's on these frames (the mapping of frames, inversions and units is
    # handeye's; the answer is determined by its input): equal to rounding.
    reference = tabb_reference()
    for name, expected in _opencv_mounts(data).items():
        entry = doc["methods"][name]
        assert entry["failed"] is False, name
        mount = Pose.from_matrix(entry["flange_T_camera"])
        assert mount.translation_distance_to(expected) <= 1e-9, name
        assert mount.rotation_angle_to(expected) <= 1e-9, name
        # The rotation is determined on this set (0.5-1.2 deg from the published one); the
        # translation is not: the closed forms land 37-62 mm away (the bundle test's bound).
        assert np.degrees(mount.rotation_angle_to(reference)) <= 1.5, name
    top = Pose.from_matrix(doc["flange_T_camera"])
    assert np.degrees(top.rotation_angle_to(reference)) <= 1.5
    assert doc["camera"]["calibrated_from_data"] is True
    assert doc["residuals"]["summary"]["translation_max_mm"] > 0
    assert "feedback" in doc["diversity"]


@pytest.mark.slow
def test_solve_tabb_bundle_lands_near_published_reference(tmp_path, capsys):
    data = import_set("tabb", shared_data("tabb_rwhec_ds1"), tmp_path / "tabb", capsys)
    doc = run_json(capsys, ["-q", "solve", str(data), "--json"])
    assert doc["solver"] == "bundle"
    mount = Pose.from_matrix(doc["flange_T_camera"])
    reference = tabb_reference()
    # Closed forms land 37-62 mm away on this set (weak translation); the bundle ~7 mm.
    assert mount.translation_distance_to(reference) <= 0.010
    assert np.degrees(mount.rotation_angle_to(reference)) <= 1.0
    closed = [Pose.from_matrix(m["flange_T_camera"]) for m in doc["methods"].values()]
    assert mount.translation_distance_to(reference) < min(
        c.translation_distance_to(reference) for c in closed
    )
    # Its error bar is reported per axis and covers that distance within 3 sigma.
    sigma_m = np.linalg.norm(doc["std"]["translation_mm"]) / 1000.0
    assert mount.translation_distance_to(reference) <= 3.0 * sigma_m


@pytest.mark.slow
def test_solve_tabb_refuses_intrinsics_the_robot_pulls_away(tmp_path, capsys):
    # Tabb's stations differ by small rotations: refining the intrinsics through the robot chain
    # moves cx by ~108 px (43 sigma of the image-only calibration) and the mount by ~6 deg while
    # predicting held-out corners better. That is robot error, not the camera: refused.
    data = import_set("tabb", shared_data("tabb_rwhec_ds1"), tmp_path / "tabb", capsys)
    plain = run_json(capsys, ["-q", "solve", str(data), "--json"])
    doc = run_json(capsys, ["-q", "solve", str(data), "--refine-intrinsics", "--json"])
    np.testing.assert_allclose(doc["camera"]["K"], plain["camera"]["K"], atol=1e-9)
    warning = next(w for w in doc["warnings"] if w.startswith("refine_intrinsics:"))
    assert "pull cx" in warning
    assert "robot error, not the camera" in warning
    mount = Pose.from_matrix(doc["flange_T_camera"])
    assert np.degrees(mount.rotation_angle_to(tabb_reference())) <= 1.0


@pytest.mark.slow
def test_solve_industrial_eye_to_hand_methods_agree(tmp_path, capsys):
    source = shared_data("industrial_calibration_charuco_eye_to_hand") / "cal_data.yaml"
    data = import_set("industrial-calibration", source, tmp_path / "ind", capsys)
    doc = run_json(capsys, ["-q", "solve", str(data), "--solver", "opencv", "--json"])
    assert doc["setup"] == "eye-to-hand"
    assert sum(f["used"] for f in doc["frames"]) == 16  # all detected, all used by the closed forms
    assert sum(f["n_corners"] for f in doc["frames"]) == 382
    mounts = [
        Pose.from_matrix(doc["methods"][m]["base_T_camera"])
        for m in ("TSAI", "PARK", "HORAUD", "SHAH")
    ]
    for a in mounts:
        for b in mounts:
            assert np.degrees(a.rotation_angle_to(b)) <= 0.5
            assert a.translation_distance_to(b) <= 0.005
    # SOURCE.md's bundle value for base_T_camera with own intrinsics: t = (-0.0195, 1.2660, 0.2878) m.
    assert np.linalg.norm(mounts[1].translation - [-0.0195, 1.2660, 0.2878]) <= 0.01


def small_tabb_set(tmp_path: Path, capsys: pytest.CaptureFixture[str], n: int = 14) -> Path:
    data = import_set("tabb", shared_data("tabb_rwhec_ds1"), tmp_path / "set", capsys)
    doc = json.loads((data / "dataset.json").read_text())
    doc["frames"] = doc["frames"][:n]
    for frame in doc["frames"]:
        frame["image"] = str((data / frame["image"]).resolve())
    (data / "dataset.json").write_text(json.dumps(doc))
    return data


def test_solve_bad_frames_get_reasons_and_the_rest_solves(tmp_path, capsys):
    data = small_tabb_set(tmp_path, capsys)
    doc = json.loads((data / "dataset.json").read_text())
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(Path(doc["frames"][3]["image"]).read_bytes()[:200])
    blank = tmp_path / "blank.png"
    import cv2

    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    doc["frames"][3]["image"] = str(corrupt)
    doc["frames"][5]["image"] = str(blank)
    (data / "dataset.json").write_text(json.dumps(doc))
    out = run_json(capsys, ["-q", "solve", str(data), "--solver", "opencv", "--json"])
    frames = {f["index"]: f for f in out["frames"]}
    assert frames[3]["used"] is False
    assert "cannot be decoded" in frames[3]["reason"]
    assert frames[5]["used"] is False
    assert "no chessboard 8x6 found" in frames[5]["reason"]
    assert sum(f["used"] for f in out["frames"]) == len(doc["frames"]) - 2
    # The rest solves exactly as the same set without the two bad frames does.
    doc["frames"] = [f for i, f in enumerate(doc["frames"]) if i not in (3, 5)]
    (data / "dataset.json").write_text(json.dumps(doc))
    clean = run_json(capsys, ["-q", "solve", str(data), "--solver", "opencv", "--json"])
    a = Pose.from_matrix(out["flange_T_camera"])
    b = Pose.from_matrix(clean["flange_T_camera"])
    assert a.is_close(b, rot_tol_rad=1e-9, trans_tol_m=1e-9)


def solve_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    capsys.readouterr()
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("handeye: error: ")
    assert "\n" not in err
    return err


def test_solve_truncated_dataset_json_is_one_line_error(tmp_path, capsys):
    data = small_tabb_set(tmp_path, capsys)
    text = (data / "dataset.json").read_text()
    (data / "dataset.json").write_text(text[: len(text) // 2])
    err = solve_error(capsys, ["solve", str(data)])
    assert "JSON" in err
    assert "dataset.json" in err


def test_solve_non_rigid_matrix_names_the_frame(tmp_path, capsys):
    data = small_tabb_set(tmp_path, capsys)
    doc = json.loads((data / "dataset.json").read_text())
    m = np.array(doc["frames"][2]["base_T_flange"])
    m[:3, :3] *= 1.5
    doc["frames"][2]["base_T_flange"] = m.tolist()
    (data / "dataset.json").write_text(json.dumps(doc))
    err = solve_error(capsys, ["solve", str(data)])
    assert "frame 2" in err
    assert "base_T_flange" in err


def test_solve_millimetres_in_metres_field_is_named(tmp_path, capsys):
    data = small_tabb_set(tmp_path, capsys)
    doc = json.loads((data / "dataset.json").read_text())
    m = np.array(doc["frames"][4]["base_T_flange"])
    m[:3, 3] *= 1000.0
    doc["frames"][4]["base_T_flange"] = m.tolist()
    (data / "dataset.json").write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["solve", str(data)]) == 3  # a FAIL: the doctor names the mistake
    err = capsys.readouterr().err
    assert "handeye: FAIL units_mm_as_m: " in err
    assert "frame 4" in err
    assert "millimetres" in err


def test_solve_unknown_method_is_named(tmp_path, capsys):
    data = small_tabb_set(tmp_path, capsys)
    err = solve_error(capsys, ["solve", str(data), "--method", "FOO"])
    assert "FOO" in err
    assert "PARK" in err


def test_solve_table_and_out_file(tmp_path, capsys):
    data = small_tabb_set(tmp_path, capsys)
    out_file = tmp_path / "result.json"
    capsys.readouterr()
    assert main(["-q", "solve", str(data), "--method", "PARK", "--out", str(out_file)]) == 0
    table = capsys.readouterr().out
    assert "PARK" in table
    assert "verdict:" in table
    assert "flange_T_camera" in table
    doc = json.loads(out_file.read_text())
    assert doc["method"] == "PARK"
    assert list(doc["methods"]) == ["PARK"]
    # Export round trip: URDF origin and Viam frame of the same mount.
    capsys.readouterr()
    assert main(["export", str(out_file), "--format", "viam-frame", "--parent", "arm1"]) == 0
    frame = json.loads(capsys.readouterr().out)
    mount = Pose.from_matrix(doc["flange_T_camera"])
    assert frame["parent"] == "arm1"
    np.testing.assert_allclose(
        [frame["translation"][k] for k in "xyz"], mount.translation * 1000.0, atol=1e-9
    )
    shutil.rmtree(data)
