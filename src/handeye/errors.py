"""Errors raised by handeye (STYLE §7). Messages stand alone: expected versus got, with units."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager


class HandEyeError(Exception):
    """Base class for every error raised by handeye."""


class InvalidInputError(HandEyeError, ValueError):
    """A value has the wrong shape, type, range or meaning.

    `field` names the input the message is about (`method`, `solver`, a data set key), when the
    raiser knows it: code that rewords or re-prefixes an error reads it, not the message text.
    """

    def __init__(self, msg: str = "", *, field: str | None = None) -> None:
        super().__init__(msg)
        self.field = field


class FrameMismatchError(HandEyeError, ValueError):
    """Two framed poses were composed whose inner frames differ."""


class ConfigError(HandEyeError, ValueError):
    """A configuration attribute is missing or invalid."""


class TargetNotFoundError(HandEyeError):
    """The calibration target was not found in an image; the message gives the reason."""


class SolverError(HandEyeError):
    """A solver could not produce a trustworthy result; the message gives the reason."""


class InputMistakeError(InvalidInputError):
    """The doctor found a mistake in the input that makes any result wrong (CLI exit 3).

    `findings` holds the doctor's findings (`handeye.findings.Finding`).
    """

    def __init__(self, msg: str, *, findings: tuple[object, ...]) -> None:
        super().__init__(msg)
        self.findings = findings

    def prefixed(self, prefix: str) -> InputMistakeError:
        """The same error with `prefix: ` before its message and its findings' messages."""
        findings = tuple(
            dataclasses.replace(f, message=f"{prefix}: {f.message}")  # type: ignore[type-var]
            if dataclasses.is_dataclass(f) and hasattr(f, "message")
            else f
            for f in self.findings
        )
        return InputMistakeError(f"{prefix}: {self}", findings=findings)


class DegenerateMotionError(SolverError):
    """The robot motions do not constrain the calibration (too few, or rotations about one axis)."""

    def __init__(self, msg: str, *, rotation_spread_rad: float, n_pairs: int) -> None:
        super().__init__(msg)
        self.rotation_spread_rad = rotation_spread_rad
        self.n_pairs = n_pairs


class NotEnoughFramesError(DegenerateMotionError, InvalidInputError):
    """Fewer usable frames than a solve needs (the one "at least 3 frames" rule).

    A `DegenerateMotionError` (`rotation_spread_rad` 0, `n_pairs` the pairs of the frames
    there are) and an `InvalidInputError` (frames were lost to detection or capture).
    """

    def __init__(self, msg: str, *, n_used: int, n_total: int) -> None:
        super().__init__(msg, rotation_spread_rad=0.0, n_pairs=n_used * (n_used - 1) // 2)
        self.n_used = n_used
        self.n_total = n_total


@contextmanager
def prefixed_errors(
    where: str,
    *,
    catch: type[Exception] | tuple[type[Exception], ...] = InvalidInputError,
    error: type[HandEyeError] = InvalidInputError,
) -> Iterator[None]:
    """Re-raise a `catch` error of the block as `error("{where}: {message}")`, cause hidden.

    For parsers that build a value whose own message does not say which field it came from.
    """
    try:
        yield
    except catch as err:
        msg = f"{where}: {err}"
        if issubclass(error, InvalidInputError):
            raise error(msg, field=where) from None
        raise error(msg) from None


__all__ = [
    "ConfigError",
    "DegenerateMotionError",
    "FrameMismatchError",
    "HandEyeError",
    "InputMistakeError",
    "InvalidInputError",
    "NotEnoughFramesError",
    "SolverError",
    "TargetNotFoundError",
    "prefixed_errors",
]
