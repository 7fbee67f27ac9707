"""Break features on purpose, one at a time, and show which tests notice (issue 23).

Usage:
    python scripts/mutations.py                   # every mutation, 2 pytest workers
    python scripts/mutations.py --only doctor_floor_20mm ros_quaternion_w_first
    python scripts/mutations.py --list            # the mutations and their tests
    python scripts/mutations.py --workers 1 --no-baseline

Each mutation is one or more exact text substitutions in `src/handeye`. The checkout is never
edited: `src/` is copied to a temporary folder, the copy is patched (the script stops with an
error when a substitution's text is not found exactly once, so a mutation cannot silently go
stale when the code moves), and pytest runs the mutation's tests with `PYTHONPATH` pointing at
the copy (checked by importing `handeye` from it first). Slow tests are included: `make test`
runs them. Before the mutations, the same tests run once on an unmodified copy; a mutation
counts as caught only when a test that passes there fails on the mutant.

The output is a table: mutation | tests that fail (slow ones marked) | caught.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    """One deliberate bug: substitutions (file under src/handeye, old, new) and its tests."""

    name: str
    what: str
    edits: tuple[tuple[str, str, str], ...]
    tests: tuple[str, ...]


_T = "tests/calibration/test_time_offset.py"
_STOP = "tests/session/test_session_stopping.py"
_KIN = "tests/solvers/bundle/test_bundle_kinematics.py"
_DOC = "tests/calibration/test_doctor.py"
_ROS = "tests/ros/test_ros_live.py"
_BUNDLE = "tests/solvers/bundle/test_bundle_crb.py"

MUTATIONS: tuple[Mutation, ...] = (
    Mutation(
        "time_offset_bias_0.8ms",
        "time offset biased by +0.8 ms",
        (
            (
                "solvers/time_offset.py",
                "        seconds=seconds,\n",
                "        seconds=seconds + 8e-4,\n",
            ),
        ),
        (_T, "tests/ros/test_ros_bag_time_offset.py"),
    ),
    Mutation(
        "time_offset_std_div3",
        "time-offset std divided by 3",
        (
            (
                "solvers/time_offset.py",
                "std_seconds=math.sqrt(max(var_s, 0.0)),",
                "std_seconds=math.sqrt(max(var_s, 0.0)) / 3.0,",
            ),
        ),
        (_T, "tests/ros/test_ros_bag_time_offset.py"),
    ),
    Mutation(
        "stopping_every_4th_frame",
        'stopping rule reports "reached" only every 4th frame',
        (
            (
                "session/stopping.py",
                "        return goal_check(cal, self.goal, n)\n",
                "        check = goal_check(cal, self.goal, n)\n"
                "        return __import__('dataclasses').replace(\n"
                "            check, reached=check.reached and n % 4 == 0\n"
                "        )\n",
            ),
        ),
        (_STOP, "tests/session/test_session_goal.py"),
    ),
    Mutation(
        "dh_prior_100x_tighter",
        "DH prior 100x tighter",
        (
            ("kinematics/corrections.py", "PRIOR_STD_RAD = 0.01\n", "PRIOR_STD_RAD = 0.0001\n"),
            ("kinematics/corrections.py", "PRIOR_STD_M = 0.005\n", "PRIOR_STD_M = 0.00005\n"),
        ),
        (_KIN, "tests/kinematics"),
    ),
    Mutation(
        "doctor_floor_20mm",
        "doctor's 2 mm FAIL floor raised to 20 mm",
        (("calibration/doctor.py", "MIN_BAD_SCORE_M = 0.002\n", "MIN_BAD_SCORE_M = 0.020\n"),),
        (_DOC,),
    ),
    Mutation(
        "doctor_floor_150mm",
        "doctor's 2 mm FAIL floor raised to 150 mm",
        (("calibration/doctor.py", "MIN_BAD_SCORE_M = 0.002\n", "MIN_BAD_SCORE_M = 0.150\n"),),
        (_DOC,),
    ),
    Mutation(
        "doctor_far_better_40",
        'doctor\'s "fits 4x better" factor raised to 40',
        (("calibration/doctor.py", "FAR_BETTER = 4.0\n", "FAR_BETTER = 40.0\n"),),
        (_DOC,),
    ),
    Mutation(
        "ros_quaternion_w_first",
        "ROS live adapter reads quaternions w-first",
        (
            (
                "ros/live.py",
                "Pose.from_quat_xyzw([q.x, q.y, q.z, q.w], [t.x, t.y, t.z])",
                "Pose.from_quat_xyzw([q.w, q.x, q.y, q.z], [t.x, t.y, t.z])",
            ),
        ),
        ("tests/ros",),
    ),
    Mutation(
        "ros_joint_names_ignored",
        "ROS live adapter ignores joint names (message order)",
        (
            (
                "ros/live.py",
                "        return tuple(positions[index[name]] for name in self.names)\n",
                "        return tuple(positions)\n",
            ),
        ),
        ("tests/ros",),
    ),
    Mutation(
        "bundle_every_4th_corner",
        "bundle keeps every 4th corner",
        (
            (
                "solvers/bundle/_model.py",
                "            cf.append(np.full(len(obs), index, dtype=np.int64))\n"
                "            obj.append(np.asarray(obs.object_points))\n"
                "            uv.append(np.asarray(obs.pixels))\n",
                "            cf.append(np.full(len(obs.pixels[::4]), index, dtype=np.int64))\n"
                "            obj.append(np.asarray(obs.object_points)[::4])\n"
                "            uv.append(np.asarray(obs.pixels)[::4])\n",
            ),
        ),
        (_BUNDLE, "tests/solvers/bundle/test_bundle.py"),
    ),
    Mutation(
        "correlated_robot_error_off",
        "the robot error nearby poses share left out of the covariance (weight 0)",
        (("solvers/bundle/_correlated.py", "    weight = model.weight\n", "    weight = 0.0\n"),),
        ("tests/solvers/bundle/test_bundle_correlated.py",),
    ),
    Mutation(
        "target_scale_term_overstated",
        "the nominal size's uncertainty enters the mount covariance 1.3x",
        (
            (
                "solvers/bundle/_scale.py",
                "    term = var * (gain @ gain.T)\n",
                "    term = 1.3 * var * (gain @ gain.T)\n",
            ),
        ),
        ("tests/solvers/bundle/test_bundle_scale.py",),
    ),
    Mutation(
        "intrinsics_correlation_dropped",
        "the intrinsics' covariance is propagated without its correlations (fx with fy)",
        (
            (
                "solvers/bundle/_scale.py",
                "    out = gain @ covariance @ gain.T\n",
                "    out = gain @ np.diag(np.diag(covariance)) @ gain.T\n",
            ),
        ),
        ("tests/solvers/bundle/test_bundle_scale.py",),
    ),
    Mutation(
        "correlated_base_frame_wrong_sign",
        "the base-frame part maps a twist with the wrong lever sign",
        (
            (
                "solvers/bundle/_correlated.py",
                "    out[:, 3:, :3] = -rt @ hat\n",
                "    out[:, 3:, :3] = rt @ hat\n",
            ),
        ),
        ("tests/solvers/bundle/test_bundle_correlated.py",),
    ),
    Mutation(
        "correlated_turning_frame_order",
        "the turning part's twist turned after the base-frame map instead of before",
        (
            (
                "solvers/bundle/_correlated.py",
                "maps=np.stack([flange, base, base @ spin]),",
                "maps=np.stack([flange, base, spin @ base]),",
            ),
        ),
        ("tests/solvers/bundle/test_bundle_correlated.py",),
    ),
    Mutation(
        "correlated_turning_unturned_distances",
        "the turning part correlated over the poses' distances as they are, not turned back",
        (
            (
                "solvers/bundle/_correlated.py",
                "(slice(4, 6), self.dist2[1])",
                "(slice(4, 6), self.dist2[0])",
            ),
        ),
        ("tests/solvers/bundle/test_bundle_correlated.py",),
    ),
    Mutation(
        "correlated_rotation_lever_off",
        "the covariance keeps the likelihood's rotation levels (no rotation from the lever)",
        (
            (
                "solvers/bundle/_correlated.py",
                "    q = lever_coupled(p, lever) if arm else p\n",
                "    q = p\n",
            ),
        ),
        ("tests/solvers/bundle/test_bundle_correlated.py",),
    ),
)


class MutationError(RuntimeError):
    """A mutation's text is not in the source exactly once (the code moved)."""


def _patched_copy(mutation: Mutation | None, root: Path) -> Path:
    """Copy src/ under `root` and apply the mutation's substitutions to the copy."""
    src = root / "src"
    shutil.copytree(REPO / "src", src, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for rel, old, new in mutation.edits if mutation else ():
        path = src / "handeye" / rel
        text = path.read_text()
        count = text.count(old)
        if count != 1:
            name = mutation.name if mutation else "?"
            msg = f"{name}: expected the text once in src/handeye/{rel}, found {count}:\n{old}"
            raise MutationError(msg)
        path.write_text(text.replace(old, new))
    return src


def _env(src: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _check_import(src: Path) -> None:
    code = "import handeye, sys; sys.stdout.write(handeye.__file__)"
    out = subprocess.run(
        [sys.executable, "-c", code], env=_env(src), cwd=REPO, capture_output=True, text=True
    )
    if not out.stdout.startswith(str(src)):
        msg = f"handeye imported from {out.stdout or out.stderr!r}, not from the copy {src}"
        raise MutationError(msg)


_FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.MULTILINE)


def _run_tests(src: Path, tests: tuple[str, ...], workers: int) -> tuple[set[str], str]:
    """Run pytest on the copy; return the failing test ids and the summary line."""
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts="]
    command += ["-rfE", *(["-n", str(workers)] if workers > 1 else []), *tests]
    out = subprocess.run(command, env=_env(src), cwd=REPO, capture_output=True, text=True)
    lines = [line for line in out.stdout.splitlines() if line.strip()]
    summary = lines[-1] if lines else out.stderr.strip()[-200:]
    return set(_FAILED.findall(out.stdout)), summary


def _slow_ids(src: Path, tests: tuple[str, ...]) -> set[str]:
    """The ids of the tests marked slow (`make test` runs them too; the fast suite does not)."""
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts="]
    command += ["--collect-only", "-m", "slow", *tests]
    out = subprocess.run(command, env=_env(src), cwd=REPO, capture_output=True, text=True)
    return {line.strip() for line in out.stdout.splitlines() if "::" in line}


def _short(test_id: str) -> str:
    path, _, name = test_id.partition("::")
    return f"{Path(path).name}::{name}" if name else Path(path).name


def _table(rows: list[tuple[str, list[str], bool]], slow: set[str]) -> str:
    out = ["| mutation | test(s) that fail | caught |", "|---|---|---|"]
    for what, failing, caught in rows:
        names = [_short(t) + (" (slow)" if t in slow else "") for t in sorted(failing)]
        if caught and all(t in slow for t in failing):
            caught_text = "yes (slow tests only)"
        else:
            caught_text = "yes" if caught else "no"
        out.append(f"| {what} | {'<br>'.join(names) or 'none'} | {caught_text} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Apply each mutation to a copy of src/, run its tests, print who caught it."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", nargs="*", help="mutation names (default: all)")
    parser.add_argument("--workers", type=int, default=2, help="pytest-xdist workers (default 2)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTATIONS if not args.only or m.name in args.only]
    if args.list:
        for m in chosen:
            print(f"{m.name}: {m.what} -> {' '.join(m.tests)}")
        return 0
    baseline_failures: set[str] = set()
    slow: set[str] = set()
    with tempfile.TemporaryDirectory(prefix="handeye-mutants-") as tmp:
        if not args.no_baseline:
            src = _patched_copy(None, Path(tmp) / "baseline")
            _check_import(src)
            tests = tuple(dict.fromkeys(t for m in chosen for t in m.tests))
            baseline_failures, summary = _run_tests(src, tests, args.workers)
            print(f"baseline (unmodified copy): {summary}", file=sys.stderr)
        rows = []
        for m in chosen:
            src = _patched_copy(m, Path(tmp) / m.name)
            _check_import(src)
            failing, summary = _run_tests(src, m.tests, args.workers)
            slow |= _slow_ids(src, m.tests)
            print(f"{m.name}: {summary}", file=sys.stderr)
            new = sorted(failing - baseline_failures)
            rows.append((m.what, new, bool(new)))
            shutil.rmtree(src.parent)
    if baseline_failures:
        print("baseline failures (not counted): " + ", ".join(sorted(baseline_failures)))
    print(_table(rows, slow))
    return 0 if all(caught for _, _, caught in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
