"""Entry point of the `handeye` console script."""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from handeye import __version__
from handeye.errors import HandEyeError, InputMistakeError

# Subcommand modules, in the order `--help` lists them. Each has add_parser() and run().
COMMANDS: tuple[str, ...] = (
    "demo",
    "solve",
    "calibrate",
    "evaluate",
    "verify",
    "intrinsics",
    "diagnose",
    "export",
    "import_",
    "target",
    "generate_poses",
    "report",
    "touch_test",
    "capture_intrinsics",
)

EPILOG = """examples:
  handeye demo
  handeye import tabb DS1/ my-set/
  handeye solve my-set/ --method all
  handeye export result.json --format urdf
"""


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="handeye",
        description="Hand-eye calibration for robot arms with cameras.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"handeye {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress or log output")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"handeye.cli.{name}")
        module.add_parser(subparsers)
    return parser


RESULT_COMMANDS = ("handeye.cli.solve", "handeye.cli.calibrate")
"""Commands whose `--json` prints a result document (also when the doctor refuses the solve)."""


def _print_refused(args: argparse.Namespace, err: InputMistakeError) -> None:
    """`--json`: the refused solve's result document (FAIL verdict, diagnosis, no mount)."""
    from pathlib import Path

    from handeye.cli.output import print_json
    from handeye.findings import Finding
    from handeye.io.results import refused_document

    folder = getattr(args, "dataset", None) or getattr(args, "out", None)
    dataset = str(Path(folder).resolve()) if isinstance(folder, str) else None
    findings = tuple(f for f in err.findings if isinstance(f, Finding))
    print_json(refused_document(findings, message=str(err), dataset=dataset))


def _resume_hint(args: argparse.Namespace) -> str:
    """How to go on after an interrupted capture (its frames so far are in the session folder)."""
    if args.func.__module__ != "handeye.cli.calibrate":
        return ""
    folder = getattr(args, "resume", None) or getattr(args, "out", None)
    if folder is None:
        return ""
    return (
        f"; the frames taken so far are kept in {folder}: continue with "
        f"`handeye calibrate --resume {folder}`"
    )


def quiet_opencv(verbose: int) -> None:
    """Keep OpenCV's own log lines off a run's output unless -v or OPENCV_LOG_LEVEL asks.

    OpenCV prints what its codecs meet ("[ERROR:0@0.457] ... IHDR chunk shall be first") to
    stderr, also on runs that succeed. handeye reports every image it cannot use itself, in
    its frame table. OpenCV reads the variable when it loads; an OpenCV already loaded in this
    process (a caller's) is left as it is.
    """
    if "cv2" not in sys.modules:
        os.environ.setdefault("OPENCV_LOG_LEVEL", "WARNING" if verbose else "SILENT")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code.

    0 ok, 1 handeye error, 2 usage, 3 FAIL (the doctor found a mistake in the input: the
    diagnosis is printed first).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    # Warnings that matter are part of each command's output; -v shows the log as well.
    levels = (logging.ERROR, logging.WARNING, logging.INFO, logging.DEBUG)
    level = logging.ERROR if args.quiet else levels[min(args.verbose, 3)]
    quiet_opencv(0 if args.quiet else args.verbose)
    logging.basicConfig(
        level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr
    )
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except InputMistakeError as err:
        from handeye.cli.output import FAIL_EXIT, diagnosis_lines

        if getattr(args, "json", False) and args.func.__module__ in RESULT_COMMANDS:
            _print_refused(args, err)  # a program reads the verdict and the diagnosis
        for line in diagnosis_lines(err.findings):
            sys.stderr.write(f"handeye: {line}\n")
        if err.__cause__ is not None:
            sys.stderr.write(f"handeye: no result: {' '.join(str(err.__cause__).split())}\n")
        return FAIL_EXIT
    except HandEyeError as err:
        message = " ".join(str(err).split())
        sys.stderr.write(f"handeye: error: {message}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write(f"handeye: interrupted{_resume_hint(args)}\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
