"""The doctor: each input mistake is named with its code, clean data are never FAILed."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from handeye.calibration import calibrate_prepared
from handeye.calibration.doctor import Code, Level, examine, find_duplicates
from handeye.calibration.prepare import PreparedFrames, prepare_frames
from handeye.camera import CameraModel
from handeye.choices import Setup
from handeye.cli.main import main as cli_main
from handeye.data import Dataset, Frame, save_dataset
from handeye.errors import InputMistakeError, SolverError
from handeye.geometry import Pose
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.targets import Chessboard, Detection

BOARD = Chessboard((9, 6), 0.03)


def _scene(setup: Setup = Setup.EYE_IN_HAND, seed: int = 1, n: int = 15):  # type: ignore[no-untyped-def]
    return make_scene(
        SceneConfig(
            setup=setup,
            n_frames=n,
            pixel_noise_px=0.3,
            robot_trans_noise_m=2e-4,
            robot_rot_noise_rad=3e-4,
        ),
        rng=np.random.default_rng(seed),
    )


def _prepared(scene, setup: Setup | None = None, target=BOARD) -> PreparedFrames:  # type: ignore[no-untyped-def]
    return prepare_frames(
        setup=setup or scene.setup,
        target=target,
        camera=scene.camera,
        base_T_flange=scene.base_T_flange,
        corners=scene.detections,
    )


def _robot(prepared: PreparedFrames, change: Callable[[Pose], Pose]) -> PreparedFrames:
    return dataclasses.replace(
        prepared, base_T_flange=tuple(change(p) for p in prepared.base_T_flange)
    )


def _camera(prepared: PreparedFrames, order: list[int]) -> PreparedFrames:
    return dataclasses.replace(
        prepared, camera_T_target=tuple(prepared.camera_T_target[k] for k in order)
    )


MISTAKES: dict[str, tuple[Callable[[PreparedFrames], PreparedFrames], Code, Level]] = {
    "poses_inverted": (lambda p: _robot(p, Pose.inverse), Code.POSES_INVERTED, Level.FAIL),
    "setup_swapped": (
        lambda p: dataclasses.replace(
            p, setup=Setup.EYE_TO_HAND if p.setup is Setup.EYE_IN_HAND else Setup.EYE_IN_HAND
        ),
        Code.SETUP_SWAPPED,
        Level.FAIL,
    ),
    "rotation_transposed": (
        lambda p: _robot(p, lambda g: Pose(g.rotation.T, g.translation)),
        Code.ROTATION_TRANSPOSED,
        Level.FAIL,
    ),
    "quaternion_order": (
        lambda p: _robot(p, lambda g: Pose.from_quat_wxyz(g.quat_xyzw, g.translation)),
        Code.QUATERNION_ORDER,
        Level.FAIL,
    ),
    "units_m_as_mm": (
        lambda p: _robot(p, lambda g: Pose(g.rotation, g.translation / 1000.0)),
        Code.UNITS_METRES_AS_MILLIMETRES,
        Level.FAIL,
    ),
    "units_mm_as_m": (
        lambda p: _robot(p, lambda g: Pose(g.rotation, g.translation * 1000.0)),
        Code.UNITS_MILLIMETRES_AS_METRES,
        Level.FAIL,
    ),
    "pairing_shifted": (
        lambda p: _camera(p, [*range(1, p.n_used), 0]),
        Code.PAIRING_SHIFTED,
        Level.FAIL,
    ),
    "frame_dropped": (
        lambda p: _camera(p, [*range(7), *range(8, p.n_used), 7]),
        Code.PAIRING_SHIFTED,
        Level.FAIL,
    ),
    "pairing_swapped": (
        lambda p: _camera(p, [0, 1, 6, 3, 4, 5, 2, *range(7, p.n_used)]),
        Code.PAIRING_SWAPPED,
        Level.CHECK,
    ),
}


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("mistake", sorted(MISTAKES))
def test_doctor_names_each_mistake(setup: Setup, mistake: str) -> None:
    make, code, level = MISTAKES[mistake]
    exam = examine(make(_prepared(_scene(setup))))
    assert [(f.code, f.level) for f in exam.findings] == [(code, level)], exam.findings
    assert all(f.message and f.fix for f in exam.findings)


def _small_motion_cell(rng: np.random.Generator) -> SimpleNamespace:
    """An eye-in-hand cell written here, not by the simulator the doctor was developed on.

    The flange tilts by at most 2 degrees about a downward pose and travels +-1 cm, so an
    input mistake costs the chain only a little: measured for seed 2371, 12-13 mm of chain
    residual as given (between the 2 mm FAIL floor and 10x it), about 9x the 1.4 mm of the
    right interpretation (between `FAR_BETTER` = 4 and 10x it). Corners carry 0.3 px of noise,
    the reported poses 0.2 mm / 0.3 mrad.
    """
    camera = CameraModel.from_focal(1280, 1024, 1000.0, 1000.0, 640.0, 512.0)
    points = BOARD.object_points(np.arange(54))
    down = Pose.from_rotvec([np.pi, 0.0, 0.0], [0.5, 0.1, 0.6])
    mount = Pose.from_rotvec([0.02, -0.03, 0.01], [0.04, -0.05, 0.09])
    base_T_target = down @ mount @ Pose.from_rotvec([0.0, 0.0, 0.0], [-0.12, -0.075, 0.5])
    reported, detections = [], []
    for _ in range(12):
        tilt = rng.normal(size=3)
        tilt *= np.deg2rad(2.0) * rng.uniform(0.3, 1.0) / np.linalg.norm(tilt)
        flange = down @ Pose.from_rotvec(tilt, np.zeros(3))
        flange = Pose(flange.rotation, flange.translation + rng.uniform(-0.01, 0.01, 3))
        view = (flange @ mount).inverse() @ base_T_target
        pixels = camera.project_target(view, points) + rng.normal(0.0, 0.3, (54, 2))
        detections.append(Detection(np.arange(54), pixels, points))
        noise = Pose.from_rotvec(rng.normal(0.0, 3e-4, 3), rng.normal(0.0, 2e-4, 3))
        reported.append(flange @ noise)
    return SimpleNamespace(
        setup=Setup.EYE_IN_HAND,
        camera=camera,
        base_T_flange=tuple(reported),
        detections=tuple(detections),
    )


@pytest.mark.parametrize(
    "mistake", [None, "poses_inverted", "rotation_transposed", "quaternion_order"]
)
def test_doctor_names_a_mistake_that_costs_the_chain_little(mistake: str | None) -> None:
    # Near the thresholds: a FAIL floor or a "fits better" factor 10x too strict misses these,
    # and clean data whose chain residual sits just under the floor are not failed.
    prepared = _prepared(_small_motion_cell(np.random.default_rng(2371)))
    if mistake is None:
        exam = examine(prepared)
        assert exam.findings == ()
        return
    make, code, level = MISTAKES[mistake]
    exam = examine(make(prepared))
    assert [(f.code, f.level) for f in exam.findings] == [(code, level)], exam.findings


def test_doctor_measures_a_wrong_square_size_from_little_motion() -> None:
    # +-1 cm of travel: the translations misfit by a few mm at scale 1, less than the rotations
    # misfit at the lever (PnP noise); the rotations still fit as clean data do, so the scale
    # that removes the translation misfit is the finding.
    cell = _small_motion_cell(np.random.default_rng(2371))
    prepared = _prepared(cell, target=Chessboard((9, 6), 0.025))
    scaled = dataclasses.replace(
        prepared,
        camera_T_target=tuple(
            Pose(c.rotation, c.translation * 25.0 / 30.0) for c in prepared.camera_T_target
        ),
    )
    exam = examine(scaled)
    assert [(f.code, f.level) for f in exam.findings] == [(Code.TARGET_SCALE, Level.FAIL)]
    assert exam.scale is not None
    assert exam.scale_std is not None
    assert abs(exam.scale - 1.2) < 3.0 * exam.scale_std


def test_doctor_measures_the_target_size() -> None:
    scene = _scene()
    wrong = Chessboard((9, 6), 0.025)  # the board has 30 mm squares
    prepared = _prepared(scene, target=wrong)
    scaled = dataclasses.replace(
        prepared,
        camera_T_target=tuple(
            Pose(c.rotation, c.translation * 25.0 / 30.0) for c in prepared.camera_T_target
        ),
    )
    exam = examine(scaled)
    (finding,) = exam.findings
    assert (finding.code, finding.level) == (Code.TARGET_SCALE, Level.FAIL)
    assert finding.message.startswith("the squares measure 30.0")
    assert "not the 25.00 mm given" in finding.message
    assert "square_size_m" in finding.fix
    assert exam.scale == pytest.approx(1.2, abs=0.005)
    clean = examine(dataclasses.replace(prepared, target=BOARD))
    assert clean.scale == pytest.approx(1.0, abs=3.0 * clean.scale_std + 1e-3)


def test_doctor_counts_a_duplicate_once() -> None:
    prepared = _prepared(_scene(n=12))
    doubled = dataclasses.replace(
        prepared,
        indices=tuple(range(24)),
        base_T_flange=prepared.base_T_flange * 2,
        camera_T_target=prepared.camera_T_target * 2,
        detections=prepared.detections * 2,
        pnp_rms_px=prepared.pnp_rms_px * 2,
        status=tuple(
            dataclasses.replace(s, index=s.index + k) for k in (0, 12) for s in prepared.status
        ),
    )
    assert find_duplicates(doubled) == {k + 12: k for k in range(12)}
    once = calibrate_prepared(prepared)
    twice = calibrate_prepared(doubled)
    assert [f.code for f in twice.diagnosis] == [Code.DUPLICATE_FRAMES]
    assert twice.level is Level.CHECK
    assert twice.prepared.n_used == 12
    assert [s.reason for s in twice.frames[12:]] == [f"duplicate of frame {k}" for k in range(12)]
    # A duplicate adds no information: the error bar does not shrink.
    np.testing.assert_allclose(twice.std_translation_m, once.std_translation_m, rtol=1e-6)


@pytest.mark.parametrize("seed", range(20))
def test_doctor_never_fails_clean_simulated_sets(seed: int) -> None:
    setup = Setup.EYE_IN_HAND if seed % 2 == 0 else Setup.EYE_TO_HAND
    exam = examine(_prepared(_scene(setup, seed=100 + seed, n=8 + seed % 13)))
    assert exam.findings == ()
    assert exam.level is Level.GOOD


def test_calibration_fails_with_the_diagnosis_first(tmp_path: Path) -> None:
    scene = _scene()
    frames = tuple(
        Frame(base_T_flange=g.inverse(), corners=d)
        for g, d in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    save_dataset(
        Dataset(setup="eye-in-hand", target=BOARD, camera=scene.camera, frames=frames),
        tmp_path / "set",
    )
    code = cli_main(["solve", str(tmp_path / "set"), "--json", "--out", str(tmp_path / "r.json")])
    assert code == 3
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["verdict"]["level"] == "FAIL"
    assert doc["verdict"]["text"].startswith("FAIL: the robot poses fit only inverted")
    assert [d["code"] for d in doc["diagnosis"]] == ["poses_inverted"]
    assert set(doc["diagnosis"][0]) >= {"code", "message", "fix"}


def test_cli_table_prints_the_diagnosis_first(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = _scene()
    order = [*range(1, 15), 0]
    frames = tuple(
        Frame(base_T_flange=scene.base_T_flange[k], corners=scene.detections[order[k]])
        for k in range(15)
    )
    save_dataset(
        Dataset(setup="eye-in-hand", target=BOARD, camera=scene.camera, frames=frames),
        tmp_path / "set",
    )
    assert cli_main(["solve", str(tmp_path / "set")]) == 3
    out = capsys.readouterr().out
    assert out.startswith(
        "diagnosis:\n  FAIL pairing_shifted: the images are paired with the wrong"
    )
    assert "verdict: FAIL: the images are paired" in out


def test_a_failing_solve_on_failed_data_raises_the_mistake(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import handeye.calibration.run as run

    def broken(*_: object, **__: object) -> None:
        msg = "the solver gave up"
        raise SolverError(msg)

    monkeypatch.setattr(run, "fit_prepared", broken)
    prepared = _camera(_prepared(_scene()), [*range(1, 15), 0])
    with pytest.raises(InputMistakeError, match=r"paired with the wrong .*gave up") as info:
        calibrate_prepared(prepared)
    assert [f.code for f in info.value.findings] == [Code.PAIRING_SHIFTED]
    # Data no test flagged: the numerical failure is a finding (exit 3 on the CLI), not a crash.
    with pytest.raises(
        InputMistakeError, match=r"the solve failed on these data \(the solver gave up\)"
    ) as clean:
        calibrate_prepared(_prepared(_scene()))
    assert [f.code for f in clean.value.findings] == [Code.UNEXPLAINED_FIT]


@pytest.mark.parametrize(
    ("setup", "levers", "code", "both"),
    [
        (Setup.EYE_IN_HAND, (0.10, 0.80), Code.POSES_INVERTED, False),
        (Setup.EYE_IN_HAND, (0.80, 0.10), Code.SETUP_SWAPPED, False),
        (Setup.EYE_TO_HAND, (1.20, 0.15), Code.POSES_INVERTED, False),
        (Setup.EYE_TO_HAND, (0.15, 1.20), Code.SETUP_SWAPPED, False),
        (Setup.EYE_IN_HAND, (0.40, 0.55), Code.POSES_INVERTED, True),
        (Setup.EYE_TO_HAND, (0.40, 0.55), Code.SETUP_SWAPPED, True),
    ],
)
def test_inverted_poses_and_a_swapped_setup_are_told_apart_by_the_levers_or_both_named(
    setup: Setup, levers: tuple[float, float], code: Code, both: bool
) -> None:
    from handeye.calibration.doctor import _inverted_or_swapped

    fit = SimpleNamespace(t_x_m=np.array([levers[0], 0, 0]), t_y_m=np.array([0, levers[1], 0]))
    got, message, fix = _inverted_or_swapped(setup, fit)  # type: ignore[arg-type]
    assert got is code
    assert ("cannot tell" in message) is both
    other = "eye-to-hand" if setup is Setup.EYE_IN_HAND else "eye-in-hand"
    assert ("invert every base_T_flange" in fix) is (both or code is Code.POSES_INVERTED)
    assert (f"'{other}'" in fix) is (both or code is Code.SETUP_SWAPPED)


@pytest.fixture(scope="module")
def tabb_prepared(tmp_path_factory: pytest.TempPathFactory) -> PreparedFrames:
    """20 of Tabb DS1's real frames (every 4th), detected once."""
    from handeye.calibration.prepare import prepare_dataset
    from handeye.io.importers import import_dataset
    from helpers import shared_data

    folder = tmp_path_factory.mktemp("doctor-tabb")
    full = import_dataset("tabb", shared_data("tabb_rwhec_ds1"), folder / "tabb")
    return prepare_dataset(dataclasses.replace(full, frames=full.frames[::4][:20]))


@pytest.mark.parametrize(
    "mistake", [None, "poses_inverted", "setup_swapped", "rotation_transposed", "quaternion_order"]
)
def test_doctor_names_each_mistake_on_real_frames(
    tabb_prepared: PreparedFrames, mistake: str | None
) -> None:
    # Real robot and detector error (the clean chain misfits by about 1 mm), small rotations
    # between Tabb's stations: the exact code, and nothing on the data as given.
    if mistake is None:
        assert examine(tabb_prepared).findings == ()
        return
    make, code, level = MISTAKES[mistake]
    exam = examine(make(tabb_prepared))
    assert [(f.code, f.level) for f in exam.findings] == [(code, level)], exam.findings
