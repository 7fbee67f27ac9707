"""Helpers shared by the subcommands: progress bars, JSON output, argument types."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import Any, TextIO

import numpy as np


def is_terminal(stream: TextIO) -> bool:
    """Return True when the stream is an interactive terminal."""
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


class ProgressBar:
    """A one-line progress bar on stderr, silent when stderr is not a terminal."""

    def __init__(self, label: str, *, stream: TextIO | None = None, enabled: bool | None = None):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = is_terminal(self.stream) if enabled is None else enabled
        self._last = -1

    def __call__(self, done: int, total: int) -> None:
        """Render `done` of `total` (the core's progress callback signature)."""
        if not self.enabled or total <= 0:
            return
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


def progress_callback(label: str, args: argparse.Namespace) -> Callable[[int, int], None]:
    """Progress callback for a command, honouring `--quiet`."""
    quiet = bool(getattr(args, "quiet", False))
    return ProgressBar(label, enabled=False if quiet else None)


def to_jsonable(value: Any) -> Any:
    """Convert numpy values, tuples and non-finite floats into plain JSON types.

    Non-finite floats become None (JSON has no inf/NaN).
    """
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value


def print_json(document: Any, *, stream: TextIO | None = None) -> None:
    """Print one JSON document to stdout."""
    out = stream if stream is not None else sys.stdout
    out.write(json.dumps(to_jsonable(document), indent=2, allow_nan=False) + "\n")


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
    "ProgressBar",
    "format_table",
    "is_terminal",
    "print_json",
    "progress_callback",
    "to_jsonable",
]
