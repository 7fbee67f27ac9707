"""Tests of `handeye target`, in-process through the module's add_parser/run."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import cv2
import pytest

from handeye.cli import target as target_cli
from handeye.errors import InvalidInputError
from handeye.targets import AprilGrid, Charuco, Chessboard


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="handeye")
    parser.add_argument("-q", "--quiet", action="store_true")
    subparsers = parser.add_subparsers(dest="command")
    target_cli.add_parser(subparsers)
    return parser


def _run(argv: Sequence[str]) -> int:
    args = _parser().parse_args(list(argv))
    return int(args.func(args))


def test_target_cli_chessboard_writes_a_pdf_and_reports_its_size(tmp_path, capsys):
    out = tmp_path / "board.pdf"

    code = _run(
        [
            "target",
            "chessboard",
            "--cols",
            "9",
            "--rows",
            "6",
            "--square-size-mm",
            "25",
            "--out",
            str(out),
        ]
    )

    assert code == 0
    assert out.read_bytes().startswith(b"%PDF")
    stdout = capsys.readouterr().out
    assert f"wrote {out}" in stdout
    assert "page    262.0 x 203.6 mm (fits A4 landscape)" in stdout
    assert "chessboard 9x6 inner corners, 25 mm squares" in stdout
    assert "spec    chessboard:9x6:0.025" in stdout


def test_target_cli_charuco_json_output(tmp_path, capsys):
    out = tmp_path / "charuco.svg"

    code = _run(
        [
            "target",
            "charuco",
            "--squares-x",
            "5",
            "--squares-y",
            "7",
            "--square-size-mm",
            "36.195",
            "--marker-size-mm",
            "18.256",
            "--dictionary",
            "DICT_6X6_250",
            "--out",
            str(out),
            "--json",
        ]
    )

    assert code == 0
    document = json.loads(capsys.readouterr().out)
    assert document["target"] == Charuco((5, 7), 0.036195, 0.018256, "DICT_6X6_250").as_dict()
    assert document["format"] == "svg"
    assert document["dpi"] is None
    assert document["width_mm"] == pytest.approx(5 * 36.195 + 20, abs=1e-3)
    assert document["scale_bar_mm"] == 100
    assert out.read_text().count("<svg") == 1


def test_target_cli_aprilgrid_png_detects_as_the_grid(tmp_path, capsys):
    out = tmp_path / "grid.png"

    code = _run(
        [
            "target",
            "--dpi",
            "100",
            "aprilgrid",
            "--tags-x",
            "4",
            "--tags-y",
            "3",
            "--tag-size-mm",
            "40",
            "--spacing-mm",
            "10",
            "--out",
            str(out),
        ]
    )

    assert code == 0
    detection = AprilGrid((4, 3), 0.04, 0.01).detect(cv2.imread(str(out), cv2.IMREAD_GRAYSCALE))
    assert len(detection) == 48
    assert "PNG, 100 dpi" in capsys.readouterr().out


def test_target_cli_accepts_a_target_spec(tmp_path, capsys):
    out = tmp_path / "b.png"

    code = _run(["target", "--target", "chessboard:8x6:0.0285", "--out", str(out), "--dpi", "120"])

    assert code == 0
    assert len(Chessboard((8, 6), 0.0285).detect(cv2.imread(str(out), cv2.IMREAD_GRAYSCALE))) == 48


def test_target_cli_requires_an_output_and_one_target_form(tmp_path, capsys):
    with pytest.raises(SystemExit) as missing_out:
        _run(["target", "--target", "chessboard:9x6:0.025"])
    with pytest.raises(SystemExit) as both:
        _run(
            [
                "target",
                "--target",
                "chessboard:9x6:0.025",
                "chessboard",
                "--cols",
                "9",
                "--rows",
                "6",
                "--square-size-mm",
                "25",
                "--out",
                str(tmp_path / "x.pdf"),
            ]
        )
    with pytest.raises(SystemExit) as neither:
        _run(["target", "--out", str(tmp_path / "x.pdf")])

    assert missing_out.value.code == both.value.code == neither.value.code == 2
    err = capsys.readouterr().err
    assert "--out FILE is required" in err
    assert "not both" in err
    assert "expected a target kind" in err


def test_target_cli_reports_user_errors_as_handeye_errors(tmp_path):
    with pytest.raises(InvalidInputError, match=r"out: expected a \.pdf, \.svg or \.png file name"):
        _run(["target", "--target", "chessboard:9x6:0.025", "--out", str(tmp_path / "b.jpg")])
    with pytest.raises(
        InvalidInputError, match=r"chessboard\.square_size_m: expected a finite length > 0"
    ):
        _run(
            [
                "target",
                "chessboard",
                "--cols",
                "9",
                "--rows",
                "6",
                "--square-size-mm",
                "0",
                "--out",
                str(tmp_path / "b.pdf"),
            ]
        )


def test_target_cli_help_ends_with_examples(capsys):
    with pytest.raises(SystemExit):
        _run(["target", "--help"])

    text = capsys.readouterr().out
    assert text.rstrip().splitlines()[-1].strip().startswith("handeye target")
    assert "examples:" in text


def test_paper_fit_names_the_smallest_sheet_in_either_orientation():
    from handeye.cli.target import paper_fit

    assert paper_fit(297.0, 210.0) == "fits A4 landscape"
    assert paper_fit(200.0, 290.0) == "fits A4 portrait"
    assert paper_fit(280.0, 400.0) == "does not fit A4; fits A3 portrait"
    assert paper_fit(500.0, 300.0).startswith("does not fit A4 or A3")
