"""Tests of `handeye evaluate`, in-process through the module's add_parser/run."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from handeye.choices import Setup
from handeye.cli import evaluate as evaluate_cli
from handeye.data import Dataset, Frame, save_dataset
from handeye.errors import InvalidInputError
from handeye.sim.synthetic import SceneConfig, make_scene
from handeye.targets.chessboard import Chessboard


def _run(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="handeye")
    parser.add_argument("-q", "--quiet", action="store_true")
    subparsers = parser.add_subparsers(dest="command")
    evaluate_cli.add_parser(subparsers)
    args = parser.parse_args(list(argv))
    return int(args.func(args))


@pytest.fixture
def corner_dataset(tmp_path: Path) -> Path:
    """A data set of pre-detected corners (no images) with robot noise."""
    scene = make_scene(
        SceneConfig(
            setup=Setup.EYE_IN_HAND,
            n_frames=12,
            pixel_noise_px=0.3,
            robot_trans_noise_m=2e-4,
            robot_rot_noise_rad=3e-4,
        ),
        rng=np.random.default_rng(7),
    )
    frames = tuple(
        Frame(base_T_flange=p, corners=d)
        for p, d in zip(scene.base_T_flange, scene.detections, strict=True)
    )
    dataset = Dataset(
        setup=Setup.EYE_IN_HAND,
        target=Chessboard(inner_corners=(9, 6), square_size_m=0.03),
        camera=scene.camera,
        frames=frames,
    )
    folder = tmp_path / "set"
    save_dataset(dataset, folder)
    return folder


def test_evaluate_cli_json_document(
    corner_dataset: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = _run(
        [
            "-q",
            "evaluate",
            str(corner_dataset),
            "--folds",
            "3",
            "--solvers",
            "park,hybrid,bundle",
            "--json",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    doc = json.loads(out)
    assert doc["format"] == "handeye.evaluation/1"
    assert doc["folds"] == 3
    assert set(doc["solvers"]) == {"PARK", "hybrid", "bundle"}
    assert doc["solvers"]["bundle"]["heldout_rmse_px"] > doc["pnp_floor_rmse_px"] > 0.2
    assert (
        doc["solvers"]["bundle"]["heldout_rmse_px"]
        < doc["solvers"]["PARK"]["heldout_rmse_px"] * 1.05
    )
    assert doc["frame_indices"] == list(range(12))


def test_evaluate_cli_table_and_leave_one_out(
    corner_dataset: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = _run(
        ["-q", "evaluate", str(corner_dataset), "--leave-one-out", "--solvers", "TSAI,hybrid"]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "12-fold cross-validation" in out
    assert "held-out RMS (mm)" in out
    assert "corners (px)" in out
    assert "TSAI" in out
    assert "hybrid" in out
    assert "PnP floor" in out


def test_evaluate_cli_rejects_unknown_solver(corner_dataset: Path) -> None:
    with pytest.raises(InvalidInputError, match="--solvers"):
        _run(["evaluate", str(corner_dataset), "--solvers", "magic"])


def test_evaluate_cli_rejects_too_many_folds(corner_dataset: Path) -> None:
    with pytest.raises(InvalidInputError, match="folds"):
        _run(["-q", "evaluate", str(corner_dataset), "--folds", "40", "--solvers", "PARK"])


def test_evaluate_parse_solvers_is_case_insensitive_and_deduplicates() -> None:
    assert evaluate_cli.parse_solvers("park, PARK ,Bundle") == ("PARK", "bundle")
    assert evaluate_cli.parse_solvers("all") == ()  # every candidate that applies
    with pytest.raises(InvalidInputError, match="at least one"):
        evaluate_cli.parse_solvers(" , ")
