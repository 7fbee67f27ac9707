"""What a command prints on stdout and returns: JSON, tables, the doctor's lines, the exit status."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any, TextIO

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
    "diagnosis_lines",
    "exit_status",
    "format_table",
    "print_json",
]
