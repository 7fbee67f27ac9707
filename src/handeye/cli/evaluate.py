"""`handeye evaluate DATASET [--folds K | --leave-one-out] [--solvers LIST] [--json]`.

K-fold cross-validation on a recorded data set: every solver is fitted on the training frames
(as `handeye solve` fits: the data set's priors, a robot stream's offset estimated on them) and
predicts the held-out frames' target through their robot poses; the table shows the held-out
target error per solver (mm, deg) and, for frames with corners, the reprojection RMS beside the
PnP floor.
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
            "held-out frames' target through their robot poses and report the held-out "
            "target error (mm, deg) per solver and, for frames with corners, the held-out "
            "reprojection RMS (px) beside the per-frame PnP floor."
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
        "bundle-intrinsics (default all that apply: no hybrid or bundle-intrinsics on pose-only "
        "data)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    add_calibration_flags(parser, with_solver=False)
    parser.set_defaults(func=run)


def parse_solvers(text: str) -> tuple[str, ...]:
    """Parse `--solvers` (case-insensitive for the closed-form names); `all` is () (all that apply).

    Raises:
        InvalidInputError: If a name is unknown.
    """
    from handeye.errors import InvalidInputError
    from handeye.validation.crossval import CANDIDATES, CLASSIC_CANDIDATES

    if text.strip().lower() == "all":
        return ()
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


def _finite(value: Any) -> bool:
    return value is not None and value == value


def render_table(document: dict[str, Any]) -> str:
    """Human-readable table of an evaluation document."""
    from handeye.cli.output import format_table

    floor = document["pnp_floor_rmse_px"]
    corners = floor is not None
    rows = []
    for name, entry in document["solvers"].items():
        mm, deg, px = entry["heldout_rmse_mm"], entry["heldout_rmse_deg"], entry["heldout_rmse_px"]
        ok = _finite(mm)
        row = [
            f"{name} (default)" if name == document.get("default") else name,
            f"{mm:.3f}" if ok else "failed",
            f"{deg:.4f}" if ok else "",
        ]
        if corners:
            row += [
                f"{px:.3f}" if _finite(px) else "",
                f"{px / floor:.2f}" if _finite(px) and floor else "",
            ]
        rows.append([*row, str(entry["failed_folds"])])
    head = (
        f"{document['setup']}: {document['n_frames']} frames, {document['folds']}-fold "
        "cross-validation (held-out targets predicted through the robot poses)\n"
    )
    columns = ["solver", "held-out RMS (mm)", "(deg)"]
    if corners:
        columns += ["corners (px)", "x PnP floor"]
    table = format_table([*columns, "failed folds"], rows)
    tail = f"\nPnP floor (each frame's own pose): {floor:.3f} px\n" if corners else "\n"
    return head + table + tail + _standing(document)


def _standing(document: dict[str, Any]) -> str:
    """Which candidate predicted best, and how the default stands against the closed forms."""
    from handeye.validation.crossval import CLASSIC_CANDIDATES

    key, unit = ("heldout_rmse_px", "px")
    if document["pnp_floor_rmse_px"] is None:
        key, unit = ("heldout_rmse_mm", "mm")
    scores = {
        name: float(entry[key])
        for name, entry in document["solvers"].items()
        if _finite(entry[key])
    }
    if not scores:
        return ""
    best = min(scores, key=lambda name: scores[name])
    line = f"best: {best} ({scores[best]:.3f} {unit})"
    default = document.get("default")
    closed = {n: v for n, v in scores.items() if n in CLASSIC_CANDIDATES}
    if default in scores and closed:
        top = min(closed, key=lambda name: closed[name])
        ratio = scores[default] / closed[top] if closed[top] > 0 else float("nan")
        line += (
            f"; the default ({default}) is {ratio:.2f}x the best closed form "
            f"({top}, {closed[top]:.3f} {unit})"
        )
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
        candidates=candidates or None,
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
