"""Assemble benchmarks/RESULTS.md from the per-script sections in benchmarks/results/.

Each benchmark script writes `benchmarks/results/<script>.md` (with the command that made it);
this script concatenates them in a fixed order. Run: `.venv/bin/python benchmarks/collect.py`.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
ORDER = (
    "bench_detection",
    "bench_accuracy",
    "bench_kinematics",
    "bench_realdata",
    "bench_speed",
    "bench_render",
    "bench_planning",
    "bench_demo",
    "bench_doctor",
)


def main() -> None:
    sections = {p.stem: p for p in (HERE / "results").glob("*.md")}
    names = [n for n in ORDER if n in sections] + sorted(set(sections) - set(ORDER))
    parts = [
        "# Benchmark results\n",
        "Latest numbers of every benchmark in this folder, each with the command that produced it.",
        "Regenerate a section by running its script (`.venv/bin/python benchmarks/<name>.py`), then",
        "this file with `.venv/bin/python benchmarks/collect.py` (or `make bench` for all).\n",
    ]
    for name in names:
        parts.append(sections[name].read_text(encoding="utf-8").strip() + "\n")
    (HERE / "RESULTS.md").write_text("\n".join(parts), encoding="utf-8")


if __name__ == "__main__":
    main()
