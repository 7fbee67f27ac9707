"""The commit a benchmark table was made at, for its `Command: ... at commit X` line.

`benchmarks/collect.py` reads that stamp and marks the table stale when `src/` changed since.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The checkout's short HEAD commit ("unknown" outside a git checkout)."""
    out = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        check=False,
    )
    return out.stdout.strip() or "unknown"
