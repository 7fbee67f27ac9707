"""Wall time of `handeye demo` (the one-command simulated run) as a user starts it.

Run: .venv/bin/python benchmarks/bench_demo.py [--repeats N] [--out FILE]
Writes benchmarks/results/bench_demo.md (or FILE).

Each case runs `python -m handeye demo ... --out TMP` in a fresh process (interpreter start
and imports included) and records the wall time; the table gives the median and the
maximum over the repeats, and the demo's own split (capture vs detect and solve) of the
median run. The default case's full output is included. Budget: 60 s on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stamp import commit

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bench_demo.md"
BUDGET_S = 60.0
CASES: list[tuple[str, list[str]]] = [
    ("default (eye-in-hand, ur5e, 20 poses, random plan)", []),
    ("--plan best", ["--plan", "best"]),
    ("--setup eye-to-hand", ["--setup", "eye-to-hand"]),
    ("--robot panda --n-poses 30", ["--robot", "panda", "--n-poses", "30"]),
]
SPLIT = re.compile(r"time: [\d.]+ s \(capture ([\d.]+) s, detect and solve ([\d.]+) s\)")


def run_demo(extra: list[str]) -> tuple[float, str]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "handeye-demo"
        cmd = [sys.executable, "-m", "handeye", "-q", "demo", *extra, "--out", str(out)]
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=tmp)
        elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        msg = f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()}"
        raise RuntimeError(msg)
    return elapsed, proc.stdout.replace(str(out), "handeye-demo")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=RESULTS, help="section to write")
    args = parser.parse_args()
    command = f".venv/bin/python benchmarks/bench_demo.py --repeats {args.repeats}"
    if args.out.resolve() != RESULTS.resolve():
        command += f" --out {args.out}"
    rows = []
    default_output = ""
    for label, extra in CASES:
        runs = [run_demo(extra) for _ in range(args.repeats)]
        times = [t for t, _ in runs]
        median = statistics.median(times)
        _, output = min(runs, key=lambda r: abs(r[0] - median))
        split = SPLIT.search(output)
        capture, solve = (split.group(1), split.group(2)) if split else ("?", "?")
        rows.append(
            f"| {label} | {median:.1f} | {max(times):.1f} | {capture} | {solve} | "
            f"{'yes' if max(times) <= BUDGET_S else 'NO'} |"
        )
        if not default_output:
            default_output = output
        print(f"{label}: median {median:.1f} s, max {max(times):.1f} s", file=sys.stderr)

    cpus = os.cpu_count()
    text = "\n".join(
        [
            "# bench_demo: wall time of `handeye demo`",
            "",
            f"Command: `{command}` at commit {commit()}",
            "",
            f"Machine: {platform.machine()}, {cpus} CPUs, Python {platform.python_version()}; "
            f"each run is a fresh `python -m handeye demo` process (imports included), "
            f"{args.repeats} repeats. Budget: {BUDGET_S:.0f} s on 2 cores.",
            "",
            "| case | median wall (s) | max wall (s) | capture (s) | detect + solve (s) | "
            "within budget |",
            "|---|---|---|---|---|---|",
            *rows,
            "",
            "Output of the default case (`handeye demo`):",
            "",
            "```",
            default_output.rstrip(),
            "```",
            "",
        ]
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
