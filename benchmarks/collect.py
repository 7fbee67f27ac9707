"""Assemble benchmarks/RESULTS.md from the per-script sections in benchmarks/results/.

Each benchmark script writes `benchmarks/results/<script>.md` (with the command that made it);
this script concatenates them in a fixed order. Run: `.venv/bin/python benchmarks/collect.py`.

A section whose command line names the commit it ran at (`... at commit abc1234`) is marked
stale when `src/` changed after that commit; a section that names no commit is marked as such.
Either way the reader sees that its numbers may not be those of the code as it is.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

STAMP = re.compile(r"at commit ([0-9a-f]{7,40})")

HERE = Path(__file__).resolve().parent
ORDER = (
    "bench_detection",
    "bench_accuracy",
    "bench_kinematics",
    "bench_pose_only",
    "bench_two_boards",
    "bench_realdata",
    "bench_speed",
    "bench_render",
    "bench_planning",
    "bench_demo",
    "bench_doctor",
)


CLAIMS = (
    (
        "Kinematic calibration from joints reaches the Cramér-Rao bound",
        "bench_kinematics",
        "tests/solvers/bundle/test_bundle_kinematics.py::"
        "test_kinematic_calibration_errors_follow_the_cramer_rao_bound (slow: 8 held-out seeds, "
        "the bound from a finite-difference Fisher matrix of the pixels through the arm's "
        "kinematics, not the estimator's information code)",
    ),
    (
        "A named arm without recorded joints is calibrated as with them (joints by the nominal "
        "inverse kinematics, the configuration branch chosen by held-out corners); without "
        "an arm the error bar is still too small (see the section)",
        "bench_pose_only",
        "tests/kinematics/test_branches.py (the recorded joints among the branches, the mount "
        "within half a sigma of the recorded joints' one, verify on other frames, a controller "
        "with calibrated kinematics); tests/solvers/bundle/test_bundle_honesty.py (the spatial "
        "block jackknife against exact refits)",
    ),
    (
        "Two sessions of one mount with different boards agree within 2 combined sigma: the "
        "target's size and the image-calibrated intrinsics are in the error bar",
        "bench_two_boards",
        "tests/solvers/bundle/test_bundle_scale.py (two sessions, one board printed 0.3 % "
        "small; the shared terms against finite differences of whole solves; a board's size "
        "measured and used), tests/test_intrinsics.py (the full intrinsics covariance against "
        "OpenCV's std and the scatter of repeated calibrations)",
    ),
    (
        "The doctor names every mistake with the right fix and FAILs no clean set",
        "bench_doctor",
        "tests/calibration/test_doctor.py (mistakes near the thresholds on a cell written apart "
        "from the simulator), tests/calibration/test_catch_all.py, "
        "tests/data/test_corner_layout.py, tests/targets/test_dictionary_probe.py; the other "
        "generators and the real sets: measured only by the benchmark",
    ),
    (
        "The stopping rule against a search over other orders of the same poses (the rule's "
        "count within 1.2x of the best other order: see the section; not on every seed)",
        "bench_stopping",
        "measured only by the benchmark (the test, tests/session/test_session_stopping.py, holds "
        "that the rule stops at the first count meeting the goal and that the stop's error "
        "against the truth is within 2x the goal)",
    ),
    (
        "The time offset is recovered to its stated std",
        "bench_streams",
        "tests/ros/test_ros_bag_time_offset.py and tests/calibration/test_time_offset.py "
        "(against the true offset, within 3 of its std; a Monte Carlo tells a std 3x off)",
    ),
    (
        "handeye solve against the plain OpenCV pipeline, at equal detection threads (goal "
        "<= 2x; see the section for whether it is met)",
        "bench_speed",
        "measured only by the benchmark (timings are never asserted)",
    ),
)
"""Each headline claim, the section that measures it and what holds it in `make test`."""


def claims_table() -> list[str]:
    """The headline claims as a table (claim, section, held by)."""
    rows = [f"| {claim} | `{section}` | {held} |" for claim, section, held in CLAIMS]
    return ["| claim | measured in | held by |", "|---|---|---|", *rows, ""]


def freshness(text: str) -> str:
    """One line: the commit the section ran at, and whether `src/` changed since."""
    stamp = STAMP.search(text)
    if stamp is None:
        return "> Not stamped with a commit: measured before the benchmarks recorded one; may be stale."
    commit = stamp.group(1)
    out = subprocess.run(
        ["git", "-C", str(HERE.parent), "rev-list", "--count", f"{commit}..HEAD", "--", "src"],
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        return f"> Measured at {commit}, a commit this checkout does not have: may be stale."
    later = int(out.stdout.strip() or 0)
    if later:
        return f"> Stale: measured at {commit}; {later} later commit(s) changed src/."
    return f"> Current: measured at {commit}; src/ unchanged since."


def main() -> None:
    sections = {p.stem: p for p in (HERE / "results").glob("*.md")}
    names = [n for n in ORDER if n in sections] + sorted(set(sections) - set(ORDER))
    parts = [
        "# Benchmark results\n",
        "Latest numbers of every benchmark in this folder, each with the command that produced it.",
        "Regenerate a section by running its script (`.venv/bin/python benchmarks/<name>.py`), then",
        "this file with `.venv/bin/python benchmarks/collect.py` (or `make bench` for all).\n",
        "Headline claims and the tests that hold them:\n",
        *claims_table(),
    ]
    for name in names:
        text = sections[name].read_text(encoding="utf-8").strip()
        head, _, rest = text.partition("\n")
        parts.append(f"{head}\n\n{freshness(text)}\n{rest}\n")
    (HERE / "RESULTS.md").write_text("\n".join(parts), encoding="utf-8")


if __name__ == "__main__":
    main()
