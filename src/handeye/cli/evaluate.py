"""`handeye evaluate DATASET [--folds K | --leave-one-out] [--solvers LIST] [--json]`.

K-fold cross-validation on a recorded data set: every solver is fitted on the training frames
and predicts the held-out frames' corners through their measured robot poses; the table shows
the held-out reprojection RMS per solver beside the PnP floor.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

EPILOG = """examples:
  handeye evaluate my-set/
  handeye evaluate my-set/ --folds 10 --solvers PARK,hybrid,bundle
  handeye evaluate my-set/ --leave-one-out --json > evaluation.json
"""

DEFAULT_FOLDS = 5


def add_parser(subparsers: Any) -> None:
    """Register the `evaluate` subcommand."""
    from handeye.cli.flags import add_calibration_flags, add_command

    parser = add_command(
        subparsers,
        "evaluate",
        help="cross-validate the solvers on a recorded data set",
        description=(
            "K-fold cross-validation: fit each solver on the training frames, predict the "
            "held-out frames' target corners through their measured robot poses and report "
            "the held-out reprojection RMS (px) per solver beside the per-frame PnP floor."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("dataset", help="data set folder (or its dataset.json)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--folds",
        type=int,
        default=DEFAULT_FOLDS,
        help=f"number of folds (default {DEFAULT_FOLDS})",
    )
    group.add_argument(
        "--leave-one-out", action="store_true", help="one fold per frame (K = number of frames)"
    )
    parser.add_argument(
        "--solvers",
        default="all",
        help="comma-separated: TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS, SHAH, LI, hybrid, bundle, "
        "bundle-intrinsics (default all)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    add_calibration_flags(parser, with_solver=False)
    parser.set_defaults(func=run)


def parse_solvers(text: str) -> tuple[str, ...]:
    """Parse `--solvers` (case-insensitive for the closed-form names).

    Raises:
        InvalidInputError: If a name is unknown.
    """
    from handeye.errors import InvalidInputError
    from handeye.validation.crossval import CANDIDATES, CLASSIC_CANDIDATES

    if text.strip().lower() == "all":
        return CANDIDATES
    out: list[str] = []
    for raw in text.split(","):
        name = raw.strip()
        if not name:
            continue
        key = name.upper() if name.upper() in CLASSIC_CANDIDATES else name.lower()
        if key not in CANDIDATES:
            msg = f"--solvers: expected names from {', '.join(CANDIDATES)}, got {name!r}"
            raise InvalidInputError(msg)
        if key not in out:
            out.append(key)
    if not out:
        msg = "--solvers: expected at least one solver name, got none"
        raise InvalidInputError(msg)
    return tuple(out)


def render_table(document: dict[str, Any]) -> str:
    """Human-readable table of an evaluation document."""
    from handeye.cli.output import format_table

    floor = document["pnp_floor_rmse_px"]
    rows = []
    for name, entry in document["solvers"].items():
        rmse = entry["heldout_rmse_px"]
        ok = rmse is not None and rmse == rmse
        rows.append(
            [
                f"{name} (default)" if name == document.get("default") else name,
                f"{rmse:.3f}" if ok else "failed",
                f"{rmse / floor:.2f}" if ok and floor else "",
                str(entry["failed_folds"]),
            ]
        )
    head = (
        f"{document['setup']}: {document['n_frames']} frames, {document['folds']}-fold "
        f"cross-validation (held-out corners predicted through the measured robot poses)\n"
    )
    table = format_table(["solver", "held-out RMS (px)", "x PnP floor", "failed folds"], rows)
    return (
        head
        + table
        + f"\nPnP floor (each frame's own pose): {floor:.3f} px\n"
        + _standing(document)
    )


def _standing(document: dict[str, Any]) -> str:
    """Which candidate predicted best, and how the default stands against the closed forms."""
    from handeye.validation.crossval import CLASSIC_CANDIDATES

    scores = {
        name: float(entry["heldout_rmse_px"])
        for name, entry in document["solvers"].items()
        if entry["heldout_rmse_px"] is not None
        and entry["heldout_rmse_px"] == entry["heldout_rmse_px"]
    }
    if not scores:
        return ""
    best = min(scores, key=lambda name: scores[name])
    line = f"best: {best} ({scores[best]:.3f} px)"
    default = document.get("default")
    closed = {n: v for n, v in scores.items() if n in CLASSIC_CANDIDATES}
    if default in scores and closed:
        top = min(closed, key=lambda name: closed[name])
        ratio = scores[default] / closed[top] if closed[top] > 0 else float("nan")
        line += f"; the default ({default}) is {ratio:.2f}x the best closed form ({top}, {closed[top]:.3f} px)"
    return line + "\n"


def run(args: argparse.Namespace) -> int:
    """Cross-validate the candidates on a data set and print the table or JSON."""
    from pathlib import Path

    from handeye.calibration.prepare import prepare_dataset
    from handeye.cli.flags import calibration_options
    from handeye.cli.output import print_json
    from handeye.cli.progress import progress_callback
    from handeye.data import load_dataset
    from handeye.files import jsonable
    from handeye.validation.crossval import cross_validate

    candidates = parse_solvers(args.solvers)
    options = calibration_options(args)
    prepared = prepare_dataset(
        load_dataset(args.dataset),
        workers=options.workers,
        progress=progress_callback("detecting", args),
    )
    result = cross_validate(
        prepared,
        folds=None if args.leave_one_out else int(args.folds),
        candidates=candidates,
        options=options,
        progress=progress_callback("fitting", args),
        processes=options.workers,
    )
    document = result.as_dict()
    document["dataset"] = str(Path(args.dataset).resolve())
    if args.json:
        print_json(document)
    else:
        sys.stdout.write(render_table(jsonable(document)))
    return 0
