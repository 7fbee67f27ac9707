"""`handeye report` in-process: from a result JSON (images from its data set) and from a data set."""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
from pathlib import Path

import pytest

from handeye.calibration import calibrate_prepared
from handeye.calibration.prepare import prepare_dataset
from handeye.cli import report
from handeye.data import load_dataset, save_dataset
from handeye.errors import InvalidInputError
from handeye.files import jsonable
from handeye.io.importers import import_dataset
from handeye.io.results import calibration_document
from helpers import shared_data


def run_report(argv: list[str]) -> int:
    """Parse like the `handeye` entry point (global -q, then the subcommand) and run."""
    parser = argparse.ArgumentParser(prog="handeye")
    parser.add_argument("-q", "--quiet", action="store_true")
    report.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return int(args.func(args))


@pytest.fixture(scope="module")
def small_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Ten well-spread Tabb frames saved as a data set folder."""
    folder = tmp_path_factory.mktemp("report-cli")
    full = import_dataset("tabb", shared_data("tabb_rwhec_ds1"), folder / "full")
    save_dataset(dataclasses.replace(full, frames=full.frames[::8][:10]), folder / "small")
    return folder / "small"


@pytest.fixture(scope="module")
def result_file(small_set: Path) -> Path:
    cal = calibrate_prepared(prepare_dataset(load_dataset(small_set)))
    path = small_set.parent / "result.json"
    doc = jsonable(calibration_document(cal, dataset=str(small_set.resolve())))
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def mount_x_text(result: Path) -> str:
    doc = json.loads(result.read_text(encoding="utf-8"))
    return f"{1000.0 * doc['flange_T_camera'][0][3]:.2f}"


def test_report_cli_from_result_json_embeds_dataset_images(result_file, tmp_path, capsys):
    out = tmp_path / "report.html"
    assert (
        run_report(["-q", "report", str(result_file), "--out", str(out), "--max-images", "3"]) == 0
    )
    stdout = capsys.readouterr().out
    assert stdout.startswith(f"report written to {out} (")
    text = out.read_text(encoding="utf-8")
    assert f'id="mount-tx">{mount_x_text(result_file)}' in text
    assert text.count("data:image/jpeg;base64,") == 3
    assert text.count('<rect class="bar') == 10


def test_report_cli_from_dataset_solves_first(small_set, result_file, tmp_path, capsys):
    out = tmp_path / "from-set.html"
    assert run_report(["-q", "report", str(small_set), "--out", str(out)]) == 0
    capsys.readouterr()
    text = out.read_text(encoding="utf-8")
    # Same data, default solver: the same mount as `handeye solve` wrote into result.json.
    assert f'id="mount-tx">{mount_x_text(result_file)}' in text
    assert text.count("data:image/jpeg;base64,") == 4
    assert re.search(r"data set <code>[^<]*small</code>", text)
    # A data set source is verified held out: the prediction section and its symptom table.
    assert 'id="verification"' in text
    assert "held out: 5 folds" in text
    assert text.index('id="verdict"') < text.index('id="verification"')


def test_report_cli_embeds_a_verification_document(result_file, small_set, tmp_path, capsys):
    from handeye.cli.main import main as cli_main

    assert cli_main(["verify", str(result_file), str(small_set), "--json"]) == 0
    verification = tmp_path / "verify.json"
    verification.write_text(capsys.readouterr().out, encoding="utf-8")
    out = tmp_path / "with-verify.html"
    argv = [
        "-q",
        "report",
        str(result_file),
        "--out",
        str(out),
        "--verification",
        str(verification),
    ]
    assert run_report(argv) == 0
    assert 'id="verification"' in out.read_text(encoding="utf-8")
    verification.write_text("{}", encoding="utf-8")
    with pytest.raises(InvalidInputError, match=r"expected a handeye.verification/1 document"):
        run_report(argv)


def test_report_cli_result_with_unreadable_dataset_reports_without_images(
    result_file, tmp_path, capsys
):
    doc = json.loads(result_file.read_text(encoding="utf-8"))
    doc["dataset"] = str(tmp_path / "gone")
    moved = tmp_path / "moved.json"
    moved.write_text(json.dumps(doc), encoding="utf-8")
    out = tmp_path / "r.html"
    assert run_report(["-q", "report", str(moved), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "images left out" in captured.err
    text = out.read_text(encoding="utf-8")
    assert "data:image" not in text
    assert "No data set available" in text


def test_report_cli_rejects_missing_source_and_bad_options(tmp_path, result_file):
    with pytest.raises(InvalidInputError, match=r"source '.*nope': not found"):
        run_report(["report", str(tmp_path / "nope"), "--out", str(tmp_path / "r.html")])
    with pytest.raises(InvalidInputError, match=r"--max-images: expected an integer >= 0, got -2"):
        run_report(["report", str(result_file), "--max-images", "-2"])
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something/1"}', encoding="utf-8")
    with pytest.raises(InvalidInputError, match=r"format: expected 'handeye.result/1'"):
        run_report(["report", str(bad), "--out", str(tmp_path / "r.html")])


def test_report_cli_help_ends_with_examples(capsys):
    with pytest.raises(SystemExit):
        run_report(["report", "--help"])
    help_text = capsys.readouterr().out
    assert help_text.rstrip().endswith("handeye report my-set/ --out report.html --max-images 6")
