"""`handeye report RESULT.json|DATASET [--out report.html] [--max-images N]`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

EPILOG = """examples:
  handeye solve my-set/ --out result.json
  handeye report result.json --out report.html
  handeye report my-set/ --out report.html --max-images 6
"""

DEFAULT_OUT = "report.html"


def add_parser(subparsers: Any) -> None:
    """Register the `report` subcommand."""
    from handeye.cli.flags import add_calibration_flags, add_command

    parser = add_command(
        subparsers,
        "report",
        help="write a self-contained HTML calibration report",
        description=(
            "Write one HTML file (works offline, images embedded) with the mount, the verdict, "
            "per-frame residuals, the worst and best frames with detected and predicted "
            "corners, a 3D view, pose-diversity feedback and the method comparison. Give a "
            "result JSON (its data set, when still readable, supplies the images) or a data "
            "set folder (solved first with the default solver)."
        ),
        epilog=EPILOG,
    )
    parser.add_argument(
        "source", help="result JSON (from `handeye solve --out`) or data set folder"
    )
    parser.add_argument(
        "--out", default=DEFAULT_OUT, help=f"HTML file to write (default {DEFAULT_OUT})"
    )
    parser.add_argument(
        "--max-images", type=int, default=4, help="frames shown with corner overlays (default 4)"
    )
    parser.add_argument(
        "--verification",
        metavar="VERIFY.json",
        help="include this `handeye verify --json` document (a data set source is verified "
        "held out by itself)",
    )
    add_calibration_flags(parser, solver_default_help="default bundle; for a data set source")
    parser.set_defaults(func=run)


def _load_verification(path: Path) -> dict[str, Any]:
    import json

    from handeye.errors import InvalidInputError
    from handeye.io.results import VERIFICATION_FORMAT

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        msg = f"--verification {path}: cannot read a JSON document ({err})"
        raise InvalidInputError(msg) from None
    if not isinstance(doc, dict) or doc.get("format") != VERIFICATION_FORMAT:
        msg = f"--verification {path}: expected a {VERIFICATION_FORMAT} document (handeye verify --json)"
        raise InvalidInputError(msg)
    return doc


def _is_result_file(path: Path) -> bool:
    """True when `path` is a JSON file that is not a data set (dataset.json)."""
    import json

    if not path.is_file():
        return False
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return path.suffix.lower() == ".json" and path.name != "dataset.json"
    return isinstance(data, dict) and data.get("format") != "handeye.dataset/1"


def run(args: argparse.Namespace) -> int:
    """Build the report and print where it was written."""
    from handeye.calibration import calibrate_dataset
    from handeye.calibration.prepare import PreparedFrames, prepare_dataset
    from handeye.cli.flags import calibration_options
    from handeye.cli.output import FAIL_EXIT
    from handeye.cli.progress import progress_callback
    from handeye.data import Dataset, load_dataset
    from handeye.errors import HandEyeError, InvalidInputError
    from handeye.files import check_output_file
    from handeye.io.results import (
        calibration_document,
        load_result,
        verdict_of,
        verification_document,
    )
    from handeye.report import write_report
    from handeye.validation.verify import verify_heldout

    if args.max_images < 0:
        msg = f"--max-images: expected an integer >= 0, got {args.max_images}"
        raise InvalidInputError(msg)
    options = calibration_options(args)
    check_output_file(args.out, name="--out")
    source = Path(args.source)
    if not source.exists():
        msg = f"source '{source}': not found (expected a result JSON or a data set folder)"
        raise InvalidInputError(msg)
    dataset: Dataset | None = None
    prepared: PreparedFrames | None = None
    if _is_result_file(source):
        document = dict(load_result(source).raw)
        named = document.get("dataset")
        if named:
            try:
                dataset = load_dataset(named)
            except (HandEyeError, OSError) as err:
                sys.stderr.write(f"handeye report: images left out: {' '.join(str(err).split())}\n")
        if dataset is not None and args.max_images > 0:
            try:
                prepared = prepare_dataset(
                    dataset, workers=options.workers, progress=progress_callback("detecting", args)
                )
            except HandEyeError as err:
                sys.stderr.write(f"handeye report: images left out: {' '.join(str(err).split())}\n")
    else:
        dataset = load_dataset(source)
        cal = calibrate_dataset(dataset, options, progress=progress_callback("detecting", args))
        prepared = cal.prepared
        document = calibration_document(cal, dataset=str(source.resolve()))
        verification = verify_heldout(
            prepared,
            options,
            progress=progress_callback("verifying", args),
            processes=options.workers,
        )
        document["verification"] = verification_document(verification)
    if args.verification:
        document["verification"] = _load_verification(Path(args.verification))
    out = write_report(
        document, args.out, dataset=dataset, prepared=prepared, max_images=args.max_images
    )
    size_kb = out.stat().st_size / 1024.0
    sys.stdout.write(f"report written to {out} ({size_kb:.0f} kB)\n")
    level, text = verdict_of(document)
    if level == "FAIL":
        sys.stderr.write(f"handeye: {text}\n")
        return FAIL_EXIT
    return 0
