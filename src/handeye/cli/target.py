"""`handeye target`: write a printable calibration target (PDF, SVG or PNG) at exact size."""

from __future__ import annotations

import argparse
import sys
from typing import Any

EPILOG = """examples:
  handeye target chessboard --cols 9 --rows 6 --square-size-mm 25 --out board.pdf
  handeye target charuco --squares-x 12 --squares-y 9 --square-size-mm 60 \\
      --marker-size-mm 45 --dictionary DICT_5X5_100 --out charuco.svg
  handeye target aprilgrid --tags-x 6 --tags-y 6 --tag-size-mm 40 --spacing-mm 12 --out grid.png
  handeye target --target chessboard:9x6:0.025 --out board.png --dpi 600
  handeye target --target my-set/dataset.json --out board.pdf
"""

DEFAULT_DPI = 300.0

KINDS: dict[str, tuple[str, tuple[tuple[str, type, str], ...]]] = {
    "chessboard": (
        "chessboard (counts are inner corners)",
        (
            ("--cols", int, "inner corners along x"),
            ("--rows", int, "inner corners along y"),
            ("--square-size-mm", float, "square side, mm"),
        ),
    ),
    "charuco": (
        "ChArUco board (counts are squares)",
        (
            ("--squares-x", int, "squares along x"),
            ("--squares-y", int, "squares along y"),
            ("--square-size-mm", float, "square side, mm"),
            ("--marker-size-mm", float, "marker side, mm"),
        ),
    ),
    "aprilgrid": (
        "grid of AprilTags (counts are tags)",
        (
            ("--tags-x", int, "tags along x"),
            ("--tags-y", int, "tags along y"),
            ("--tag-size-mm", float, "tag side, mm"),
            ("--spacing-mm", float, "gap between tags, mm"),
        ),
    ),
}
"""Target kinds: help, and their required counts and sizes (flag, type, help)."""


def _add_output_options(parser: argparse.ArgumentParser) -> None:
    # SUPPRESS: options may be given before or after the target kind without one
    # overwriting the other with its default.
    parser.add_argument(
        "--out",
        "-o",
        metavar="FILE",
        default=argparse.SUPPRESS,
        help="output file: .pdf, .svg (vector, mm) or .png",
    )
    parser.add_argument(
        "--dpi",
        type=float,
        default=argparse.SUPPRESS,
        help=f"resolution of PDF/PNG output (default {DEFAULT_DPI:g})",
    )
    parser.add_argument(
        "--json", action="store_true", default=argparse.SUPPRESS, help="print one JSON document"
    )


def add_parser(subparsers: Any) -> None:
    """Register the `target` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "target",
        help="write a printable calibration target (PDF, SVG or PNG)",
        description=(
            "Write a chessboard, ChArUco board or AprilGrid at exact physical size, with a "
            "scale bar to check the print. Give the target as a kind with its flags, or as "
            "--target SPEC (short form, inline JSON, or a JSON file / data set)."
        ),
        epilog=EPILOG,
    )
    parser.add_argument(
        "--target",
        metavar="SPEC",
        default=None,
        help="target spec, e.g. chessboard:9x6:0.025 (metres) or a dataset.json",
    )
    _add_output_options(parser)
    kinds = parser.add_subparsers(dest="kind", metavar="KIND")

    for kind, (help_text, sizes) in KINDS.items():
        sub = add_command(kinds, kind, help=help_text, epilog=EPILOG)
        for flag, kind_type, flag_help in sizes:
            sub.add_argument(flag, type=kind_type, required=True, help=flag_help)
        if kind == "charuco":
            sub.add_argument(
                "--dictionary",
                default="DICT_5X5_100",
                help="ArUco dictionary (default DICT_5X5_100)",
            )
            sub.add_argument(
                "--legacy-pattern",
                action="store_true",
                help="OpenCV < 4.6 square colours (boards with an even number of rows)",
            )
        elif kind == "aprilgrid":
            sub.add_argument(
                "--family", default="tag36h11", help="AprilTag family (default tag36h11)"
            )
        _add_output_options(sub)

    parser.set_defaults(func=run, _target_parser=parser)


def _target_from_args(args: argparse.Namespace) -> Any:
    from handeye.errors import InvalidInputError
    from handeye.targets import AprilGrid, Charuco, Chessboard, parse_target
    from handeye.units import m_from_mm

    kind = getattr(args, "kind", None)
    spec = getattr(args, "target", None)
    parser: argparse.ArgumentParser | None = getattr(args, "_target_parser", None)
    if kind is not None and spec is not None:
        msg = (
            "give either --target SPEC or a target kind (chessboard, charuco, aprilgrid), not both"
        )
        if parser is not None:
            parser.error(msg)
        raise InvalidInputError(msg)
    if kind is None and spec is None:
        msg = "expected a target kind (chessboard, charuco, aprilgrid) or --target SPEC"
        if parser is not None:
            parser.error(msg)
        raise InvalidInputError(msg)
    if spec is not None:
        return parse_target(spec)
    if kind == "chessboard":
        return Chessboard(
            (args.cols, args.rows), _printed_m(args.square_size_mm, "--square-size-mm")
        )
    if kind == "charuco":
        return Charuco(
            (args.squares_x, args.squares_y),
            _printed_m(args.square_size_mm, "--square-size-mm"),
            _printed_m(args.marker_size_mm, "--marker-size-mm"),
            args.dictionary,
            bool(args.legacy_pattern),
        )
    return AprilGrid(
        (args.tags_x, args.tags_y),
        _printed_m(args.tag_size_mm, "--tag-size-mm"),
        m_from_mm(args.spacing_mm),
        args.family,
    )


MIN_PRINTED_MM = 1.0
"""The smallest square, marker or tag side a printed page is made with (a smaller one is metres)."""


PAPERS_MM = (("A4", 210.0, 297.0), ("US Letter", 215.9, 279.4), ("A3", 297.0, 420.0))
"""Sheets a page is checked against, smallest first (width, height in mm, portrait)."""


def paper_fit(width_mm: float, height_mm: float) -> str:
    """The smallest common sheet the page fits on at 100 %, and how to hold it."""
    short, long_ = sorted((width_mm, height_mm))
    first = PAPERS_MM[0][0]
    for k, (name, w, h) in enumerate(PAPERS_MM):
        if short <= w and long_ <= h:
            way = "portrait" if width_mm <= height_mm else "landscape"
            return f"fits {name} {way}" if k == 0 else f"does not fit {first}; fits {name} {way}"
    return f"does not fit {first} or A3: print on a plotter, or choose smaller squares"


def _printed_m(value_mm: float, flag: str) -> float:
    """A printed size in metres from its flag in millimetres; refuses a size in metres.

    Raises:
        InvalidInputError: Below `MIN_PRINTED_MM`, naming the flag and the reading in mm.
    """
    from handeye.errors import InvalidInputError
    from handeye.units import m_from_mm

    if 0.0 < value_mm < MIN_PRINTED_MM:
        msg = (
            f"{flag}: expected millimetres (at least {MIN_PRINTED_MM:g} mm for a printed "
            f"target), got {value_mm:g}; if that is metres, it is {1000.0 * value_mm:g} mm"
        )
        raise InvalidInputError(msg, field=flag)
    return m_from_mm(value_mm)


def run(args: argparse.Namespace) -> int:
    """Run `handeye target`; return the exit code."""
    from handeye.cli.output import print_json
    from handeye.files import check_output_file
    from handeye.targets import format_target, write_printable
    from handeye.units import mm_from_m

    out = getattr(args, "out", None)
    parser: argparse.ArgumentParser | None = getattr(args, "_target_parser", None)
    if out is None:
        if parser is not None:
            parser.error("--out FILE is required (.pdf, .svg or .png)")
        from handeye.errors import InvalidInputError

        msg = "out: expected an output file (.pdf, .svg or .png), got none"
        raise InvalidInputError(msg)
    target = _target_from_args(args)
    dpi = float(getattr(args, "dpi", DEFAULT_DPI))
    check_output_file(out, name="--out")
    written = write_printable(target, out, dpi=dpi)
    width_mm, height_mm = mm_from_m(written.width_m), mm_from_m(written.height_m)
    if getattr(args, "json", False):
        print_json(
            {
                "path": str(written.path),
                "format": written.format,
                "width_mm": round(width_mm, 3),
                "height_mm": round(height_mm, 3),
                "dpi": written.dpi,
                "scale_bar_mm": round(mm_from_m(written.scale_bar_m), 3),
                "target": target.as_dict(),
                "spec": format_target(target),
            }
        )
        return 0
    resolution = "vector" if written.dpi is None else f"{written.dpi:g} dpi"
    rows = [
        ("format", f"{written.format.upper()}, {resolution}"),
        ("page", f"{width_mm:.1f} x {height_mm:.1f} mm ({paper_fit(width_mm, height_mm)})"),
        ("target", target.describe()),
        ("spec", format_target(target)),
        (
            "check",
            f"print at 100% / actual size; the scale bar must measure "
            f"{mm_from_m(written.scale_bar_m):g} mm",
        ),
    ]
    lines = [f"wrote {written.path}"] + [f"  {key:<7} {value}" for key, value in rows]
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


__all__ = ["add_parser", "run"]
