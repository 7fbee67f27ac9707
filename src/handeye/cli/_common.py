"""Helpers shared by the subcommands: parsers, progress bars, JSON output, argument types."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TextIO


def add_command(
    subparsers: Any,
    name: str,
    *,
    help: str,
    epilog: str,
    description: str | None = None,
) -> argparse.ArgumentParser:
    """Add a subcommand (or a kind under one) whose `--help` ends with its examples (STYLE §10).

    The epilog keeps its line breaks (the examples are laid out by hand).
    """
    parser: argparse.ArgumentParser = subparsers.add_parser(
        name,
        help=help,
        description=description,
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    return parser


def is_terminal(stream: TextIO) -> bool:
    """Return True when the stream is an interactive terminal."""
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


PROGRESS_INTERVAL_S = 5.0
"""Off a terminal (piped, logged, CI), a progress line at most this often (env
`HANDEYE_PROGRESS_INTERVAL_S` overrides it)."""

PROGRESS_FIRST_S = 2.0
"""Off a terminal, steps shorter than this print no progress at all."""


class ProgressBar:
    """Progress of one long step on stderr: a bar on a terminal, timed lines off it.

    On a terminal the bar redraws in place. Off a terminal (a pipe, a log file, CI) a line
    `handeye: LABEL DONE/TOTAL (N s, about M s left)` is written once the step has run for
    `PROGRESS_FIRST_S`, then at most every `PROGRESS_INTERVAL_S`, and a last line when a step
    that printed one ends. `enabled=False` (`--quiet`) silences both.
    """

    def __init__(
        self,
        label: str,
        *,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = True if enabled is None else enabled
        self.terminal = is_terminal(self.stream)
        self.clock = clock
        self._start: float | None = None
        self._next_line = 0.0
        self._printed = False
        self._last = -1
        interval = os.environ.get("HANDEYE_PROGRESS_INTERVAL_S")
        self.interval_s = float(interval) if interval else PROGRESS_INTERVAL_S
        self.first_s = min(PROGRESS_FIRST_S, self.interval_s)

    def __call__(self, done: int, total: int) -> None:
        """Render `done` of `total` (the core's progress callback signature)."""
        if not self.enabled or total <= 0:
            return
        now = self.clock()
        if self._start is None:
            self._start = now
            self._next_line = now + self.first_s
        if self.terminal:
            self._bar(done, total)
        else:
            self._line(done, total, now)

    def _bar(self, done: int, total: int) -> None:
        width = 30
        filled = int(width * done / total)
        if filled == self._last and done != total:
            return
        self._last = filled
        bar = "#" * filled + "-" * (width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{total}")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()

    def _line(self, done: int, total: int, now: float) -> None:
        finished = done >= total
        if not (now >= self._next_line or (finished and self._printed)):
            return
        elapsed = now - (self._start or now)
        if finished:
            text = f"{done}/{total} done in {elapsed:.0f} s"
        else:
            left = elapsed * (total - done) / done if done > 0 else None
            estimate = f", about {left:.0f} s left" if left is not None else ""
            text = f"{done}/{total} ({elapsed:.0f} s{estimate})"
        self.stream.write(f"handeye: {self.label} {text}\n")
        self.stream.flush()
        self._printed = True
        self._next_line = now + self.interval_s


def progress_callback(label: str, args: argparse.Namespace) -> Callable[[int, int], None]:
    """Progress callback for a command, honouring `--quiet`."""
    quiet = bool(getattr(args, "quiet", False))
    return ProgressBar(label, enabled=not quiet)


def add_optical_to_body_flag(
    parser: argparse.ArgumentParser, *, before: str = "", after: str = ""
) -> None:
    """`--optical-to-body`: report the camera body frame instead of the optical frame."""
    parser.add_argument(
        "--optical-to-body",
        action="store_true",
        help=f"{before}report the camera body frame instead of the optical frame{after}",
    )


def add_calibration_flags(
    parser: argparse.ArgumentParser,
    *,
    solver_default_help: str | None = None,
    with_solver: bool = True,
) -> None:
    """Add the calibration option flags (`handeye.io.options`) shared by every solving command.

    Defaults are None (the option's own default, or a configuration file's value), so that a
    command can tell a given flag from a missing one.

    Args:
        parser: The subcommand's parser.
        solver_default_help: What `--solver` defaults to, in its help.
        with_solver: Add `--solver` and `--method` (not for `evaluate`, which runs every
            candidate).
    """
    from handeye.choices import Solver

    group = parser.add_argument_group("calibration options")
    if with_solver:
        group.add_argument(
            "--solver",
            default=None,
            help=f"one of {', '.join(Solver.names())} ({solver_default_help or 'default bundle'})",
        )
        group.add_argument(
            "--method",
            default=None,
            help="closed-form method (TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS, SHAH, LI) or "
            "'all' (default): the result of opencv / robot-world, the start of the refining "
            "solvers",
        )
    group.add_argument(
        "--robot-noise-mm",
        type=float,
        help="bundle: robot translation noise sigma per axis (default: estimated from the data)",
    )
    group.add_argument(
        "--robot-noise-deg",
        type=float,
        help="bundle: robot rotation noise sigma per axis (default: estimated from the data)",
    )
    group.add_argument(
        "--pixel-noise-px",
        type=float,
        help="bundle: corner noise sigma (default: estimated from the data)",
    )
    group.add_argument(
        "--refine-intrinsics",
        action="store_true",
        default=None,
        help="bundle: also refine fx, fy, cx, cy and distortion when the views allow it",
    )
    group.add_argument(
        "--keep-outliers",
        action="store_true",
        default=None,
        help="bundle: do not reject inconsistent frames",
    )
    group.add_argument(
        "--kinematics",
        default=None,
        choices=("auto", "none", "joint-offsets", "dh"),
        help="bundle, with joints and a robot model in the data set: calibrate the arm's "
        "kinematics (default auto: the corrections held-out frames support)",
    )
    group.add_argument(
        "--prior",
        dest="priors",
        action="append",
        default=None,
        metavar="NAME=VALUE+-STD",
        help="bundle: a Gaussian prior on one mount or target-pose parameter, e.g. "
        "base_T_target.translation_z=0.012+-0.0005 (metres; degrees for rotations; repeatable; "
        "overrides the data set's prior of the same name)",
    )
    group.add_argument(
        "--workers",
        type=int,
        default=2,
        help="detection threads; evaluate: fold processes (default 2)",
    )


def given_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The calibration option flags the user gave (`handeye.io.options` keys, None dropped)."""
    from handeye.io.options import OPTION_KEYS

    return {k: v for k in OPTION_KEYS if (v := getattr(args, k, None)) is not None}


def calibration_options(args: argparse.Namespace, base: Mapping[str, Any] | None = None) -> Any:
    """`CalibrationOptions` from the flags; given flags override `base` (recorded values)."""
    from handeye.io.options import flag_name, options_from_values

    return options_from_values({**(base or {}), **given_flags(args)}, name=flag_name)


FAIL_EXIT = 3
"""Exit status when the verdict is FAIL (the doctor found a mistake in the input)."""


def diagnosis_lines(findings: Sequence[Any]) -> list[str]:
    """The doctor's findings as text lines (level, code, message, fix)."""
    lines: list[str] = []
    for f in findings:
        lines.append(f"{f.level.value} {f.code.value}: {f.message}")
        lines.append(f"  fix: {f.fix}")
    return lines


def exit_status(cal: Any) -> int:
    """0, or `FAIL_EXIT` when the calibration's verdict is FAIL."""
    return FAIL_EXIT if cal.level.value == "FAIL" else 0


def print_json(document: Any, *, stream: TextIO | None = None) -> None:
    """Print one JSON document to stdout."""
    from handeye.files import jsonable

    out = stream if stream is not None else sys.stdout
    out.write(json.dumps(jsonable(document), indent=2, allow_nan=False) + "\n")


def format_table(headers: list[str], rows: list[list[str]]) -> str:
    """Format a plain-text table with left-aligned first column, right-aligned others."""
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)
    ]

    def line(cells: list[str]) -> str:
        parts = [c.ljust(widths[i]) if i == 0 else c.rjust(widths[i]) for i, c in enumerate(cells)]
        return "  ".join(parts).rstrip()

    sep = "  ".join("-" * w for w in widths)
    return "\n".join([line(headers), sep, *(line(r) for r in rows)])


__all__ = [
    "FAIL_EXIT",
    "ProgressBar",
    "add_calibration_flags",
    "add_command",
    "add_optical_to_body_flag",
    "calibration_options",
    "diagnosis_lines",
    "exit_status",
    "format_table",
    "given_flags",
    "is_terminal",
    "print_json",
    "progress_callback",
]
