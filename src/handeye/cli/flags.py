"""Helpers shared by the subcommands: parsers, progress bars, JSON output, argument types."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any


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
    add_output_level_flags(parser)
    return parser


def add_output_level_flags(parser: argparse.ArgumentParser) -> None:
    """`-q` / `-v` after the subcommand too (`handeye solve DIR -q`), as before it.

    The default is suppressed, so a flag given before the subcommand is kept when it is not
    given again after it.
    """
    parser.add_argument(
        "-v", "--verbose", action="count", default=argparse.SUPPRESS, help="more log output"
    )
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="no progress or log output",
    )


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
    from handeye.choices import KinematicsMode, Solver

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
        choices=[m.value for m in KinematicsMode],
        help="bundle, with joints and a robot model in the data set: calibrate the arm's "
        "kinematics (default auto: the corrections held-out frames support)",
    )
    group.add_argument(
        "--target-scale-pct",
        type=float,
        help="bundle: how well the target's printed size is known, %% (1 sigma; default 0.2; "
        "0: exact, e.g. a measured or certified target)",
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


__all__ = [
    "add_calibration_flags",
    "add_command",
    "add_optical_to_body_flag",
    "calibration_options",
    "given_flags",
]
