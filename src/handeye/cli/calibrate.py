"""`handeye calibrate`: capture a data set through a robot and camera, then solve it.

`--sim` drives the simulator (`handeye.sim.backend`: a rendered camera on a simulated arm
with realistic noise); `--viam CONFIG.json` drives a Viam machine
(`handeye.viam.client.backend`: address and API key from `VIAM_MACHINE_ADDRESS`,
`VIAM_MACHINE_API_KEY_ID`, `VIAM_MACHINE_API_KEY` or a `.env` file); `--resume DIR` continues
the session in DIR with the backend recorded there, whichever front end wrote it (this
command, the Viam hand-eye service, the ROS capture node). Capture is the engine of
`handeye.session`, the solve `handeye.calibration.calibrate_dataset`; this module parses the
flags and prints. `--until-sigma-mm` / `--until-sigma-deg` stop the capture once the solve of
the frames kept so far meets the goal (`handeye.session.stopping`); that solve is the result.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from handeye.cli.solve import solve_folder

if TYPE_CHECKING:
    from handeye.session import Backend, SessionProgress, SessionResult
    from handeye.session.stopping import SigmaStopRule

EPILOG = """examples:
  handeye calibrate --sim --out sim-run/
  handeye calibrate --viam cell.json --out viam-run/   # VIAM_MACHINE_ADDRESS etc. or .env
  handeye calibrate --sim --setup eye-to-hand --robot panda --n-poses 20 --plan best --out e2h/
  handeye calibrate --resume sim-run/
  handeye calibrate --resume sim-run/ --n-poses 25      # extend a finished session
  handeye calibrate --sim --plan best --until-sigma-mm 0.1 --until-sigma-deg 0.01 --out goal/
  handeye calibrate --sim --plan adaptive --until-sigma-mm 0.1 --until-sigma-deg 0.01 --out ada/
  handeye calibrate --sim --plan adaptive --until-error-mm 0.2 --work-point-mm 0,0,400 --out wp/
  handeye solve sim-run/
"""

PLANS = ("random", "best", "adaptive")
"""`--plan` values (`handeye.sim.backend.PlanKind`)."""

DEFAULT_N_POSES = 15
DEFAULT_GOAL_N_POSES = 30
"""Default `--n-poses` (the cap) when a stopping goal is given."""
ATTEMPTS_PER_POSE = 3
"""Default `--max-attempts` is this many times `--n-poses`."""


# ---- progress -------------------------------------------------------------------------------


class SessionReporter:
    """Render session progress on stderr: a bar on a terminal, timed lines off it.

    On a terminal each skipped pose gets a line beside the bar (`ProgressBar`).
    """

    def __init__(self, args: argparse.Namespace, *, label: str = "capturing") -> None:
        from handeye.cli.progress import ProgressBar, is_terminal

        quiet = bool(getattr(args, "quiet", False))
        self.stream = sys.stderr
        self.skips = not quiet and is_terminal(self.stream)
        self.bar = ProgressBar(label, stream=self.stream, enabled=not quiet)
        self.goals = not quiet

    def __call__(self, progress: SessionProgress) -> None:
        """Show one progress report (and the stopping rule's answer, on and off a terminal)."""
        attempt = progress.attempt
        if attempt is not None and attempt.reason is not None and self.skips:
            self.stream.write(
                f"\r  pose {attempt.plan_index}: skipped, {attempt.reason.value}: "
                f"{attempt.detail[:70]}\x1b[K\n"
            )
        if progress.goal is not None and self.goals:
            end = "\x1b[K\n" if self.skips else "\n"
            self.stream.write(
                f"{chr(13) if self.skips else ''}  goal: {progress.goal.summary}{end}"
            )
            self.stream.flush()
        self.bar(progress.kept, progress.total)


# ---- shared steps (also used by `handeye demo`) ----------------------------------------------


def session_summary(result: SessionResult) -> str:
    """Lines about what the session kept and skipped."""
    from collections import Counter

    counts = Counter(a.reason.value for a in result.skipped if a.reason is not None)
    skipped = ", ".join(f"{n} {reason}" for reason, n in sorted(counts.items()))
    retried = sum(a.camera_failures for a in result.attempts)
    wanted = "" if result.n_poses is None else f"/{result.n_poses}"
    lines = [
        f"session: {len(result.frames)}{wanted} frames kept from "
        f"{len(result.attempts)} planned poses ({result.status.value}) in {result.folder}",
    ]
    if skipped:
        lines.append(f"  skipped: {skipped}")
    if retried:
        lines.append(f"  camera retries: {retried} failed captures retried")
    if result.goal_check is not None:
        lines.append(f"  goal: {result.goal_check.summary}")
    return "\n".join(lines) + "\n"


def check_min_frames(result: SessionResult) -> None:
    """Refuse to solve a session with too few kept frames (one line, with the skip reasons).

    Raises:
        NotEnoughFramesError: With fewer than `MIN_FRAMES` kept frames.
    """
    from handeye.calibration import require_frames

    require_frames(
        len(result.frames),
        what="kept frames",
        context=f"session {result.folder}",
        n_total=len(result.attempts),
        reasons=[f"pose {a.plan_index}: {a.reason.value}" for a in result.skipped if a.reason],
        hint="raise --max-attempts and resume",
    )


# ---- command ----------------------------------------------------------------------------------


def add_goal_flags(parser: argparse.ArgumentParser, *, cap: str) -> None:
    """Add `--until-sigma-mm` and `--until-sigma-deg` (also the ROS capture node's)."""
    parser.add_argument(
        "--until-sigma-mm",
        type=float,
        default=None,
        metavar="MM",
        help="stop capturing once the mount's translation 1-sigma (as the verdict prints it) is "
        f"at most MM (the solve of the frames kept so far, with its robot-noise model; {cap})",
    )
    parser.add_argument(
        "--until-sigma-deg",
        type=float,
        default=None,
        metavar="DEG",
        help="the same for the mount's rotation 1-sigma, degrees",
    )
    parser.add_argument(
        "--until-error-mm",
        type=float,
        default=None,
        metavar="MM",
        help="instead: stop once the predicted RMS error of the point --work-point-mm (as the "
        "mount's reported covariance maps it) is at most MM",
    )
    parser.add_argument(
        "--work-point-mm",
        default=None,
        metavar="X,Y,Z",
        help="the point you work at, in the camera frame, millimetres (e.g. 0,0,400: on the "
        "optical axis 400 mm out); with --until-error-mm",
    )


def add_parser(subparsers: Any) -> None:
    """Register the `calibrate` subcommand."""
    from handeye.cli.flags import add_calibration_flags, add_output_level_flags

    parser = subparsers.add_parser(
        "calibrate",
        help="capture a data set with a robot and camera, then solve it",
        description=(
            "Move the robot through a pose plan, capture and check an image at each pose "
            "(every kept frame is written to the output folder at once, so the folder is "
            "always a valid data set), then solve it and write result.json. An interrupted "
            "session continues with --resume."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_output_level_flags(parser)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--sim", action="store_true", help="use the simulator")
    source.add_argument(
        "--viam",
        metavar="CONFIG",
        type=Path,
        help="use a Viam machine: CONFIG.json holds the hand-eye service's attributes and "
        "the image source (pose_tracker, or camera_name and the target); the connection comes "
        "from VIAM_MACHINE_ADDRESS, VIAM_MACHINE_API_KEY_ID, VIAM_MACHINE_API_KEY or .env",
    )
    source.add_argument(
        "--resume",
        metavar="DIR",
        type=Path,
        help="continue the session in DIR (written by calibrate, the Viam service or the ROS "
        "capture node) and solve",
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="session folder (with --sim or --viam)"
    )
    parser.add_argument(
        "--setup", default="eye-in-hand", choices=("eye-in-hand", "eye-to-hand"), help="(--sim)"
    )
    parser.add_argument(
        "--robot",
        default="ur5e",
        choices=("ur5e", "ur10e", "panda", "scara", "gantry"),
        help="(--sim)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (--sim, default 0)")
    parser.add_argument(
        "--plan",
        default="random",
        choices=PLANS,
        help="random look-at poses, next-best-pose selection made once from the cell's guess, "
        "or adaptive: each next pose from the solve of the frames kept so far (needs a goal: "
        "--until-sigma-mm/-deg or --until-error-mm) (--sim, default random)",
    )
    parser.add_argument(
        "--n-poses",
        type=int,
        default=None,
        metavar="N",
        help=f"frames to keep (default {DEFAULT_N_POSES}, --viam: the configured positions or "
        "pose_sampling.n_poses; with --resume: as stored)",
    )
    parser.add_argument(
        "--max-attempts",
        type=int,
        default=None,
        metavar="M",
        help=f"planned poses to try at most (default {ATTEMPTS_PER_POSE} x N; with --resume: "
        "as stored)",
    )
    add_goal_flags(
        parser,
        cap=f"--n-poses then caps the frames, default {DEFAULT_GOAL_N_POSES}; with --resume: "
        "as stored",
    )
    add_calibration_flags(parser, solver_default_help="default bundle; --viam: CONFIG's solver")
    parser.add_argument("--json", action="store_true", help="print one JSON result document")
    parser.set_defaults(func=run)


def _new_backend(args: argparse.Namespace) -> Backend:
    """The backend of `--sim` or `--viam` (after `--out` was checked: nothing moved yet)."""
    from handeye.errors import InvalidInputError
    from handeye.files import check_output_folder
    from handeye.session import SessionStore

    flag = "--viam" if args.viam is not None else "--sim"
    if args.out is None:
        msg = f"--out: expected the session folder to write, got none ({flag} needs --out DIR)"
        raise InvalidInputError(msg)
    check_output_folder(args.out, name="--out")
    SessionStore.check_new(args.out)
    if args.viam is not None:
        from handeye.viam.client.backend import ViamBackend

        return ViamBackend.from_config_file(args.viam)
    from handeye.choices import Setup
    from handeye.sim.backend import PlanKind, SimBackend, SimSettings

    settings = SimSettings(
        setup=Setup.parse(args.setup), robot=args.robot, seed=args.seed, plan=PlanKind(args.plan)
    )
    return SimBackend(settings)


def _resumed_backend(args: argparse.Namespace) -> Backend:
    """The backend recorded in the session folder `--resume` names."""
    from handeye.errors import InvalidInputError
    from handeye.session import SESSION_FILE, load_session
    from handeye.session.backend import backend_from_meta

    folder: Path = args.resume
    if args.out is not None:
        msg = f"--out: the resumed session writes to its own folder {folder}, got --out {args.out}"
        raise InvalidInputError(msg)
    state = load_session(folder)
    where = str(folder / SESSION_FILE)
    backend = backend_from_meta(state.meta, where=where)
    if not getattr(args, "quiet", False):
        sys.stderr.write(
            f"resuming {folder}: {state.n_kept} frames kept, continuing at planned pose "
            f"{state.next_plan_index}\n"
        )
    return backend


def _solve_options(args: argparse.Namespace, backend: Backend) -> Any:
    """The calibration options (flags over the backend's preferences), checked against it.

    Raises:
        InvalidInputError: If the solver needs corners and the backend observes poses only.
    """
    from handeye.cli.flags import calibration_options
    from handeye.errors import InvalidInputError

    preferred = {k: getattr(backend, k, None) for k in ("solver", "method")}
    options = calibration_options(args, {k: v for k, v in preferred.items() if v is not None})
    if options.solver.needs_corners and backend.observer.target is None:
        msg = (
            f"--solver {options.solver.value}: expected images of the target (it minimises "
            "pixel reprojection error), got a pose tracker that reports poses only; use "
            "--solver bundle or opencv"
        )
        raise InvalidInputError(msg)
    return options


def _work_point_goal(args: argparse.Namespace) -> Any:
    """The goal of `--until-error-mm` and `--work-point-mm` (None: no such goal).

    Raises:
        InvalidInputError: If one is given without the other, or a value is malformed.
    """
    from handeye.errors import InvalidInputError
    from handeye.planning.advice import WorkPointGoal, check_goal_value
    from handeye.units import m_from_mm

    error = check_goal_value(getattr(args, "until_error_mm", None), name="--until-error-mm")
    point = getattr(args, "work_point_mm", None)
    if error is None and point is None:
        return None
    if error is None or point is None:
        msg = (
            "--until-error-mm and --work-point-mm: expected both (the goal and the camera-frame "
            f"point it is measured at), got only {'--until-error-mm' if point is None else '--work-point-mm'}"
        )
        raise InvalidInputError(msg)
    try:
        xyz = [float(v) for v in str(point).split(",")]
    except ValueError:
        xyz = []
    if len(xyz) != 3:
        msg = f"--work-point-mm: expected X,Y,Z in millimetres (e.g. 0,0,400), got {point!r}"
        raise InvalidInputError(msg)
    x, y, z = (m_from_mm(v) for v in xyz)
    return WorkPointGoal(error_m=m_from_mm(error), point_m=(x, y, z))


def stop_rule(
    args: argparse.Namespace, options: Any, *, stored: Mapping[str, Any] | None = None
) -> SigmaStopRule | None:
    """The rule of `--until-sigma-mm/-deg` or `--until-error-mm` (else a resumed `stop_when`).

    Raises:
        InvalidInputError: If a goal is not a number > 0, both kinds are given, or the solver
            reports no 1-sigma.
    """
    from handeye.errors import InvalidInputError
    from handeye.planning.advice import SigmaGoal, check_goal_value, stop_goal_from_dict
    from handeye.session.stopping import SigmaStopRule
    from handeye.units import m_from_mm, rad_from_deg

    mm = check_goal_value(args.until_sigma_mm, name="--until-sigma-mm")
    deg = check_goal_value(args.until_sigma_deg, name="--until-sigma-deg")
    work = _work_point_goal(args)
    if work is not None and (mm is not None or deg is not None):
        msg = (
            "--until-error-mm: expected one kind of goal, got it with --until-sigma-mm/-deg "
            "(the work point's error already combines the mount's rotation and translation)"
        )
        raise InvalidInputError(msg)
    if work is not None:
        return SigmaStopRule(work, options, where="--until-error-mm")
    if mm is None and deg is None:
        if not stored:
            return None
        where = (
            "the session's stored stop_when (give --until-sigma-mm/-deg or --until-error-mm to "
            "replace it)"
        )
        return SigmaStopRule(stop_goal_from_dict(stored, where=where), options, where=where)
    goal = SigmaGoal(
        translation_m=None if mm is None else m_from_mm(mm),
        rotation_rad=None if deg is None else rad_from_deg(deg),
    )
    return SigmaStopRule(goal, options)


def _plan(
    backend: Backend,
    rule: SigmaStopRule | None,
    max_attempts: int | None,
    folder: Path,
    *,
    resumed: bool = False,
) -> Any:
    """The adaptive plan of a backend that plans adaptively (None: the backend's own plan).

    It asks the rule for the solve of `folder` (the session's) before each pose; a `resumed`
    session's tried poses leave its pool.

    Raises:
        InvalidInputError: If the plan is adaptive and the session has no goal.
    """
    if not getattr(backend, "adaptive", False):
        return None
    if rule is None:
        from handeye.errors import InvalidInputError

        msg = (
            "--plan adaptive: expected a goal to plan towards (--until-sigma-mm/-deg or "
            "--until-error-mm with --work-point-mm), got none"
        )
        raise InvalidInputError(msg)
    from handeye.session import tried_poses

    tried = tried_poses(folder) if resumed else ()
    return backend.adaptive_plan(  # type: ignore[attr-defined]
        rule.goal, lambda: rule.latest_for(folder), max_poses=max_attempts, tried=tried
    )


def _capture(
    args: argparse.Namespace, backend: Backend, rule: SigmaStopRule | None
) -> SessionResult:
    from handeye.session import resume_capture, start_capture

    if not getattr(args, "quiet", False):
        sys.stderr.write(backend.describe() + "\n")
        if rule is not None:
            sys.stderr.write(f"stopping when {rule.goal.describe()}\n")
    if args.resume is not None:
        return resume_capture(
            backend,
            args.resume,
            n_poses=args.n_poses,
            max_attempts=args.max_attempts,
            progress=SessionReporter(args),
            stop_rule=rule,
            plan=_plan(backend, rule, None, args.resume, resumed=True),
        )
    n_poses = args.n_poses
    if n_poses is None and rule is not None:
        n_poses = DEFAULT_GOAL_N_POSES
    if n_poses is None:
        n_poses = getattr(backend, "default_n_poses", DEFAULT_N_POSES)
    max_attempts = args.max_attempts
    if max_attempts is None:
        default = getattr(backend, "default_max_attempts", None)
        max_attempts = ATTEMPTS_PER_POSE * n_poses if default is None else max(default, n_poses)
    plan = _plan(backend, rule, max_attempts, args.out)  # before anything is written
    truth = getattr(backend, "truth", None)
    if callable(truth):  # a simulated session records what it should find, as the demo does
        from handeye.files import atomic_write_json

        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(args.out / "truth.json", truth())
    return start_capture(
        backend,
        args.out,
        n_poses=n_poses,
        max_attempts=max_attempts,
        progress=SessionReporter(args),
        stop_rule=rule,
        plan=plan,
    )


def goal_document(
    result: SessionResult, cal: Any, rule: SigmaStopRule | None
) -> dict[str, Any] | None:
    """The result's `goal` key: the goal, whether it was reached, and the advice when not."""
    from handeye.session.stopping import goal_report

    if rule is None:
        return None
    return {"goal": goal_report(rule.goal, result.goal_check, cal, len(result.frames))}


def goal_lines(doc: dict[str, Any]) -> str:
    """How far a session that ended above its goal is, and which motion helps most."""
    goal = doc.get("goal")
    return "" if not goal else "".join(f"{line}\n" for line in goal["advice"])


def run(args: argparse.Namespace) -> int:
    """Capture (or resume), solve, print the result and write `result.json`."""
    from handeye.cli.output import exit_status, print_json
    from handeye.cli.progress import progress_callback
    from handeye.cli.solve import render_table
    from handeye.io.results import write_result

    backend = _resumed_backend(args) if args.resume is not None else _new_backend(args)
    try:
        options = _solve_options(args, backend)
        stored = getattr(backend, "stop_when", None)
        if args.resume is not None:
            from handeye.session import load_session

            stored = load_session(args.resume).stop_when
        rule = stop_rule(args, options, stored=stored)
        result = _capture(args, backend, rule)
    finally:
        backend.close()
    check_min_frames(result)
    cal = None if rule is None else rule.calibration_for(result.folder, len(result.frames))
    if cal is None:
        cal = solve_folder(result.folder, options, progress=progress_callback("detecting", args))
    doc = write_result(result.folder, cal, extra=goal_document(result, cal, rule))
    if args.json:
        print_json(doc)
        return exit_status(cal)
    out = sys.stdout
    out.write(session_summary(result))
    out.write(goal_lines(doc))
    out.write("\n")
    out.write(render_table(cal, doc))
    out.write(f"\nwrote {result.folder / 'result.json'}\n")
    return exit_status(cal)


__all__ = [
    "ATTEMPTS_PER_POSE",
    "DEFAULT_GOAL_N_POSES",
    "DEFAULT_N_POSES",
    "PLANS",
    "SessionReporter",
    "add_goal_flags",
    "add_parser",
    "check_min_frames",
    "goal_document",
    "goal_lines",
    "run",
    "session_summary",
    "solve_folder",
    "stop_rule",
]
