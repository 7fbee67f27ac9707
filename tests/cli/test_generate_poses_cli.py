"""Tests of `handeye generate-poses`, in-process through the module's add_parser/run."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from handeye.cli import generate_poses as generate_poses_cli
from handeye.errors import ConfigError, InvalidInputError
from handeye.geometry import matrix_from_orientation_vector
from handeye.io.viam import generate_poses
from helpers.viam_sim import REFERENCE_POSE_SAMPLING

README_ARGS = ["--bounds", "200,600,-300,300,200,500", "--look-at", "400,0,0"]


def _run(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="handeye")
    parser.add_argument("-q", "--quiet", action="store_true")
    subparsers = parser.add_subparsers(dest="command")
    generate_poses_cli.add_parser(subparsers)
    args = parser.parse_args(["generate-poses", *argv])
    return int(args.func(args))


def test_generate_poses_json_matches_the_reference_command(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert _run([*README_ARGS, "--seed", "42", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    poses = document["poses"]
    assert len(poses) == 12
    assert set(poses[0]) == {"x", "y", "z", "o_x", "o_y", "o_z", "theta"}
    assert [poses[0][k] for k in ("x", "y", "z")] == pytest.approx(
        [509.58, -36.67, 457.58], abs=0.01
    )
    # Every pose looks at the look-at point (orientation vector = flange +z).
    for p in poses:
        direction = np.array([400.0, 0.0, 0.0]) - np.array([p["x"], p["y"], p["z"]])
        assert np.allclose([p["o_x"], p["o_y"], p["o_z"]], direction / np.linalg.norm(direction))
    diversity = document["diversity"]
    assert diversity["n_poses"] == 12
    assert diversity["n_pairs"] == 66
    assert {"translation_condition_number", "axis_density_ratio", "feedback", "warnings"} <= set(
        diversity
    )
    assert document["plan"] == {"method": "random", "seed": 42}
    # The same document as the service-side generate_poses for the same block.
    reference = generate_poses(REFERENCE_POSE_SAMPLING)
    for ours, theirs in zip(poses, reference["poses"], strict=True):
        assert ours == pytest.approx(theirs)
    assert diversity["translation_condition_number"] == pytest.approx(
        reference["diversity"]["translation_condition_number"]
    )


def test_generate_poses_orientation_vectors_round_trip(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        _run(
            [
                *README_ARGS,
                "--seed",
                "3",
                "--n",
                "4",
                "--roll-range-deg=-30,30",
                "--roll-reference",
                "1,0,0",
                "--json",
            ]
        )
        == 0
    )
    for p in json.loads(capsys.readouterr().out)["poses"]:
        rotation = matrix_from_orientation_vector(
            [p["o_x"], p["o_y"], p["o_z"]], np.deg2rad(p["theta"])
        )
        x_ref = np.array([1.0, 0.0, 0.0]) - rotation[0, 2] * rotation[:, 2]
        x_ref /= np.linalg.norm(x_ref)
        assert np.degrees(np.arccos(np.clip(rotation[:, 0] @ x_ref, -1, 1))) <= 30.0 + 1e-6


def test_generate_poses_table_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert _run([*README_ARGS, "--seed", "42", "--n", "5"]) == 0
    out = capsys.readouterr().out
    assert "theta deg" in out.splitlines()[0]
    assert "509.58" in out
    assert "plan: random, seed 42" in out
    assert "translation condition number:" in out


def test_generate_poses_best_plan_picks_n_from_candidates(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    camera = tmp_path / "camera.json"
    camera.write_text(
        json.dumps(
            {
                "width": 1280,
                "height": 720,
                "K": [[900, 0, 640], [0, 900, 360], [0, 0, 1]],
                "dist": [],
            }
        )
    )
    args = ["--bounds", "200,600,-300,300,250,500", "--look-at", "400,0,0", "--seed", "42"]
    assert (
        _run(
            [
                *args,
                "--n",
                "8",
                "--plan",
                "best",
                "--max-attempts",
                "200",
                "--camera",
                str(camera),
                "--json",
            ]
        )
        == 0
    )
    best = json.loads(capsys.readouterr().out)
    assert len(best["poses"]) == 8
    plan = best["plan"]
    assert plan["method"] == "best"
    assert plan["n_candidates"] == 200
    assert len(set(plan["candidate_indices"])) == 8
    assert plan["predicted_mount_translation_sigma_mm"] > 0
    # Next-best-pose spreads the poses out more than the first 8 random draws.
    assert _run([*args, "--n", "8", "--json"]) == 0
    random_plan = json.loads(capsys.readouterr().out)
    assert (
        best["diversity"]["mean_rotation_angle_deg"]
        > random_plan["diversity"]["mean_rotation_angle_deg"]
    )
    with pytest.raises(InvalidInputError, match="--max-attempts: expected >= --n"):
        _run([*args, "--n", "8", "--plan", "best", "--max-attempts", "5"])


def test_generate_poses_reports_invalid_blocks() -> None:
    with pytest.raises(
        ConfigError, match=r"'pose_sampling.workspace_bounds\['x'\]' must have min < max"
    ):
        _run(["--bounds", "600,200,-300,300,200,500", "--look-at", "400,0,0"])
    with pytest.raises(ConfigError, match=r"'pose_sampling\.roll_range_deg' must have min <= max"):
        _run([*README_ARGS, "--roll-range-deg", "90,-90"])
    with pytest.raises(
        ConfigError, match=r"'pose_sampling\.roll_reference' must be a non-zero vector"
    ):
        _run([*README_ARGS, "--roll-reference", "0,0,0"])
    with pytest.raises(InvalidInputError, match="--n: expected >= 1"):
        _run([*README_ARGS, "--n", "0"])


def test_generate_poses_bad_flag_format_is_a_usage_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _run(["--bounds", "1,2,3", "--look-at", "400,0,0"])
    assert exit_info.value.code == 2
    assert "XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX" in capsys.readouterr().err


def test_generate_poses_bounds_in_metres_fail_with_the_code(capsys):
    from handeye.cli.main import main as cli_main

    code = cli_main(
        ["generate-poses", "--bounds", "0.2,0.6,-0.3,0.3,0.2,0.5", "--look-at", "0.4,0,0"]
    )
    assert code == 3
    assert "FAIL units_m_as_mm: pose_sampling.workspace_bounds" in capsys.readouterr().err
