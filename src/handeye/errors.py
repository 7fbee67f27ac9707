"""Errors raised by handeye (STYLE §7). Messages stand alone: expected versus got, with units."""

from __future__ import annotations


class HandEyeError(Exception):
    """Base class for every error raised by handeye."""


class InvalidInputError(HandEyeError, ValueError):
    """A value has the wrong shape, type, range or meaning."""


class FrameMismatchError(HandEyeError, ValueError):
    """Two framed poses were composed whose inner frames differ."""


class ConfigError(HandEyeError, ValueError):
    """A configuration attribute is missing or invalid."""


class TargetNotFoundError(HandEyeError):
    """The calibration target was not found in an image; the message gives the reason."""


class SolverError(HandEyeError):
    """A solver could not produce a trustworthy result; the message gives the reason."""


class InputMistakeError(HandEyeError):
    """The doctor found a mistake in the input that makes any result wrong (CLI exit 3).

    `findings` holds the doctor's findings (`handeye.calibration.doctor.Finding`).
    """

    def __init__(self, msg: str, *, findings: tuple[object, ...]) -> None:
        super().__init__(msg)
        self.findings = findings


class DegenerateMotionError(SolverError):
    """The robot motions do not constrain the calibration (too few, or rotations about one axis)."""

    def __init__(self, msg: str, *, rotation_spread_rad: float, n_pairs: int) -> None:
        super().__init__(msg)
        self.rotation_spread_rad = rotation_spread_rad
        self.n_pairs = n_pairs


__all__ = [
    "ConfigError",
    "DegenerateMotionError",
    "FrameMismatchError",
    "HandEyeError",
    "InputMistakeError",
    "InvalidInputError",
    "SolverError",
    "TargetNotFoundError",
]
