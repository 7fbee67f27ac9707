"""Progress of long work on stderr: a bar on a terminal, timed lines when piped or logged."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from typing import TextIO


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


__all__ = [
    "ProgressBar",
    "is_terminal",
    "progress_callback",
]
