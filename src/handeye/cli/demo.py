"""`handeye demo`: calibrate a simulated robot end to end and compare every solver with the truth.

A simulated arm with a camera (realistic image noise, robot repeatability and DH error)
moves through auto-planned poses; the capture session renders and checks each image and
writes a real data set to `--out` (default `./handeye-demo/`). Every solver then runs on it
and the table shows each one's error against the true mount, with its reported standard
deviation where it has one. The folder ends with `dataset.json` + `images/` (re-solve with
`handeye solve handeye-demo`), `session.json`, `truth.json` (the true mount, written only
here and never read by a solver), `result.json` and `report.html`.

The arm has a fixed DH error. Part of it no data can separate from the mount (the first
link's parameters before its joint and the last link's after it,
`handeye.kinematics.corrections.determined_split`): `truth.json` holds the physical mount
and, under `determined`, the mount and target pose with that part folded in. The table
scores against the determined mount, the one a user's controller needs.

`--robot scara` (an Epson GX4-C351S) and `--robot gantry` simulate robots whose flange only
turns about base z, or not at all (`handeye.sim.planar`; no DH model, so the determined mount
is the physical one). The data then leave part of the mount open: the demo prints which part
and the `--prior` that fixes it; `--prior` on the demo (or on `handeye solve` of its folder)
gives the full mount. The table's translation errors then count the determined axes only.

`--synthetic` keeps the quick in-memory variant: corners projected with Gaussian noise,
no images, nothing written.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from handeye.calibration import Calibration
    from handeye.geometry import Pose

EPILOG = """examples:
  handeye demo
  handeye demo --setup eye-to-hand --robot panda --n-poses 25 --seed 3
  handeye demo --plan best --out /tmp/demo
  handeye demo --robot scara
  handeye demo --robot scara --prior base_T_target.translation_z=0.012+-0.0005
  handeye solve handeye-demo
  handeye demo --synthetic --setup eye-to-hand --n-poses 20 --seed 3
"""

DEFAULT_OUT = "handeye-demo"
DEFAULT_SIM_POSES = 20
DEFAULT_SYNTHETIC_POSES = 15
DEMO_FILES = ("truth.json", "session.json", "dataset.json", "result.json", "report.html")
"""Files a previous demo run leaves in its folder (removed before a new run)."""


def add_parser(subparsers: Any) -> None:
    """Register the `demo` subcommand."""
    from handeye.cli.flags import add_command

    parser = add_command(
        subparsers,
        "demo",
        help="calibrate a simulated robot and camera end to end, compared with the truth",
        description=(
            "Simulate a robot arm and camera with realistic noise, capture rendered images at "
            "auto-planned poses into a real data set folder, solve it with every solver and "
            "compare each with the known true camera mount. --synthetic runs the quick "
            "in-memory variant (projected corners, no images, no files)."
        ),
        epilog=EPILOG,
    )
    parser.add_argument("--setup", default="eye-in-hand", choices=("eye-in-hand", "eye-to-hand"))
    parser.add_argument(
        "--robot",
        default="ur5e",
        choices=("ur5e", "ur10e", "panda", "scara", "gantry"),
        help="simulated arm (scara: an Epson GX4-C351S; gantry: 3 linear axes)",
    )
    parser.add_argument(
        "--prior",
        dest="priors",
        action="append",
        default=None,
        metavar="NAME=VALUE+-STD",
        help="a prior on one mount or target-pose parameter for the bundle, e.g. "
        "base_T_target.translation_z=0.012+-0.0005 (metres; degrees for rotations; repeatable)",
    )
    parser.add_argument(
        "--n-poses",
        type=int,
        default=None,
        help=f"robot poses (default {DEFAULT_SIM_POSES}; {DEFAULT_SYNTHETIC_POSES} with --synthetic)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--plan",
        default="random",
        choices=("random", "best"),
        help="random look-at poses or next-best-pose selection (default random)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(DEFAULT_OUT),
        metavar="DIR",
        help=f"folder for the data set and results (default ./{DEFAULT_OUT}; a previous demo "
        "there is replaced)",
    )
    parser.add_argument("--synthetic", action="store_true", help="in-memory synthetic scene")
    parser.add_argument(
        "--pixel-noise-px",
        type=float,
        default=0.5,
        help="corner noise sigma (--synthetic, default 0.5 px)",
    )
    parser.add_argument(
        "--robot-noise-mm",
        type=float,
        default=0.0,
        help="robot translation noise sigma, mm (--synthetic)",
    )
    parser.add_argument(
        "--robot-noise-deg",
        type=float,
        default=0.0,
        help="robot rotation noise sigma, deg (--synthetic)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the demo (simulated by default, `--synthetic` in memory)."""
    if args.synthetic:
        return run_synthetic(args)
    return run_simulated(args)


# ---- the simulated demo -----------------------------------------------------------------------


def _prepare_folder(out: Path) -> None:
    """Make `out` (a writable folder or none yet) ready: new, empty, or a previous demo's.

    A previous demo's files are removed; any other content is refused.
    """
    import json

    from handeye.errors import InvalidInputError

    if not out.is_dir():
        return
    entries = list(out.iterdir())
    if not entries:
        return
    session = out / "session.json"
    previous = False
    if (out / "truth.json").is_file() and session.is_file():
        try:
            previous = bool(json.loads(session.read_text(encoding="utf-8"))["meta"]["demo"])
        except (OSError, ValueError, KeyError, TypeError):
            previous = False
    if not previous:
        msg = (
            f"--out: expected a new or empty folder (or a previous demo's), got {out} holding "
            f"{len(entries)} other entries; choose another --out"
        )
        raise InvalidInputError(msg)
    for name in DEMO_FILES:
        (out / name).unlink(missing_ok=True)
    images = out / "images"
    if images.is_dir():
        for png in images.glob("*.png"):
            png.unlink()
        if not any(images.iterdir()):
            images.rmdir()


def determined_mount(scene: Any) -> Pose:
    """The mount the simulated data determine (`handeye.sim.cells.scene_truth`)."""
    from handeye.sim.cells import scene_truth

    return scene_truth(scene)[0]


def _rss(values: Any) -> float:
    import numpy as np

    return float(np.sqrt(np.sum(np.square(np.asarray(values, dtype=np.float64)))))


def _errors(pose: Pose, truth: Pose, open_axes: tuple[int, ...] = ()) -> tuple[str, str]:
    """Rotation and translation error; the translation without the `open_axes` components."""
    import numpy as np

    from handeye.units import deg_from_rad, mm_from_m

    difference = np.array(pose.translation - truth.translation)
    difference[list(open_axes)] = 0.0
    return (
        f"{deg_from_rad(pose.rotation_angle_to(truth)):.4f}",
        f"{mm_from_m(float(np.linalg.norm(difference))):.3f}",
    )


def _open_axes(cal: Calibration) -> tuple[int, ...]:
    """The mount translation axes a bundle result leaves open (`unobservable`)."""
    from handeye.data.priors import parameter_names

    names = parameter_names(cal.setup)
    return tuple(
        names.index(u.parameter) - 3 for u in cal.unobservable if 3 <= names.index(u.parameter) < 6
    )


def comparison_rows(
    cals: dict[str, Calibration | str], truth: Pose, *, result_solver: str
) -> list[list[str]]:
    """Table rows: every closed-form method, then every solver, each against the truth.

    Args:
        cals: Solver name -> its calibration, or the reason it failed.
        truth: The true mount.
        result_solver: The solver whose calibration is `result.json`.
    """
    from handeye.units import deg_from_rad, mm_from_m

    rows: list[list[str]] = []
    first = next((c for c in cals.values() if not isinstance(c, str)), None)
    if first is not None:
        for outcome in first.comparison.outcomes:
            if outcome.result is None:
                rows.append([outcome.method.value, "-", "-", "-", f"failed: {outcome.reason}"])
                continue
            note = f"failed: {outcome.reason}" if outcome.failed else "closed form"
            rows.append([outcome.method.value, *_errors(outcome.result.mount, truth), "-", note])
    for name, cal in cals.items():
        if isinstance(cal, str):
            rows.append([name, "-", "-", "-", f"failed: {cal[:60]}"])
            continue
        std = "-"
        open_axes = _open_axes(cal)
        std_trans, std_rot = cal.std_translation_m, cal.std_rotation_rad
        if std_trans is not None and std_rot is not None:
            std_t = [v for k, v in enumerate(std_trans) if k not in open_axes]
            std = f"{deg_from_rad(_rss(std_rot)):.4f} / {mm_from_m(_rss(std_t)):.3f}"
        notes = ["solver"]
        if open_axes:
            notes.append("t" + "".join("xyz"[k] for k in open_axes) + " not determined")
        if cal.refinement is not None and cal.covariance is None:
            notes.append("robot poses trusted: no error bar")
        elif cal.method is not None and cal.covariance is None:
            notes.append(f"picked {cal.method.value}")
        kinematics = _kinematics_note(cal)
        if kinematics:
            notes.append(kinematics)
        if name == result_solver:
            notes.append("<- result.json")
        rows.append([name, *_errors(cal.mount, truth, open_axes), std, ", ".join(notes)])
    # format_table right-aligns every column after the first: pad the notes to read left.
    width = max((len(r[-1]) for r in rows), default=0)
    return [[*r[:-1], r[-1].ljust(width)] for r in rows]


def _kinematics_note(cal: Calibration) -> str:
    """What the bundle did with the joints ("" for other solvers)."""
    ref = cal.bundle
    if ref is None or ref.robot_calibration is None:
        return ""
    rc = ref.robot_calibration
    if not rc.parameters:
        return "nominal kinematics"
    return f"{rc.kind.value} calibrated ({len(rc.parameters)})"


NOMINAL_ROW = "bundle, no joints"
"""The table row of the bundle solved without the joints (what a pose-only data set gets)."""


def _write_report(folder: Path, doc: dict[str, Any], dataset: Any, prepared: Any) -> str:
    """Write `report.html` when `handeye.report` is available; return a line about it."""
    try:
        from handeye.report import render_report
    except ImportError:
        return "report: skipped (handeye.report is not available in this build)"
    from handeye.files import atomic_write_text

    html = render_report(doc, dataset=dataset, prepared=prepared)
    atomic_write_text(folder / "report.html", html)
    return f"report: {folder / 'report.html'}"


NEXT_STEPS = """next, on your own robot:
  1. print a target:   handeye target chessboard --cols 9 --rows 6 --square-size-mm 25 --out board.pdf
  2. plan poses:       handeye generate-poses --bounds XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX --look-at X,Y,Z --plan best
  3. record at each pose an image and the robot's flange pose into a data set folder
     (docs/formats.md), or import one: handeye import --help
  4. solve:            handeye solve my-set/
re-solve this demo's data set: handeye solve {out}
"""


def _capture(args: argparse.Namespace, out: Path, n_poses: int, note: Any) -> tuple[Any, Any]:
    """Build the simulated cell, write `truth.json`, capture the session into `out`.

    Returns:
        (the `SimBackend`, the `SessionResult`).
    """
    from handeye.choices import Setup
    from handeye.cli.calibrate import ATTEMPTS_PER_POSE, SessionReporter
    from handeye.errors import InvalidInputError
    from handeye.files import atomic_write_json
    from handeye.session import start_capture
    from handeye.sim.backend import PlanKind, SimBackend, SimSettings

    backend = SimBackend(
        SimSettings(
            setup=Setup.parse(args.setup),
            robot=args.robot,
            seed=int(args.seed),
            plan=PlanKind(args.plan),
        )
    )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "truth.json", backend.truth())
    max_attempts = ATTEMPTS_PER_POSE * n_poses
    note(f"{backend.describe()}")
    note(f"capturing {n_poses} poses ({args.plan} plan) into {out}/ ...")
    session = start_capture(
        backend,
        out,
        n_poses=n_poses,
        max_attempts=max_attempts,
        progress=SessionReporter(args),
        meta={"demo": True},
    )
    if len(session.frames) < 3:
        msg = (
            f"demo: expected >= 3 kept frames, got {len(session.frames)} of "
            f"{len(session.attempts)} planned poses; try another --seed"
        )
        raise InvalidInputError(msg)
    return backend, session


def _solve_all(
    prepared: Any, note: Any, priors: tuple[Any, ...] = ()
) -> tuple[dict[str, Any], str, Calibration]:
    """Calibrate with every solver (a failure becomes its one-line message).

    Returns:
        (calibration or failure text by solver name, the solver of `result.json`, its result).

    Raises:
        InvalidInputError: If every solver failed.
    """
    import dataclasses

    from handeye.calibration import DEFAULT_SOLVER, CalibrationOptions, Solver, calibrate_prepared
    from handeye.choices import KinematicsMode
    from handeye.errors import HandEyeError, InvalidInputError
    from handeye.solvers.bundle import BundleOptions

    # `reprojection` is the reference module's second name for `hybrid` (same computation): solve it once.
    solvers = [s for s in Solver if s is not Solver.REPROJECTION]
    names = [s.value for s in solvers]
    note(f"solving with every solver: {', '.join(names)} ...")
    cals: dict[str, Any] = {}
    for solver in solvers:
        try:
            options = CalibrationOptions(solver=solver, bundle=BundleOptions(priors=priors))
            cals[solver.value] = calibrate_prepared(prepared, options)
        except HandEyeError as err:
            cals[solver.value] = " ".join(str(err).split())
    if prepared.robot is not None and prepared.joints_rad:
        nominal = CalibrationOptions(solver=Solver.BUNDLE)
        nominal = dataclasses.replace(
            nominal, bundle=dataclasses.replace(nominal.bundle, kinematics=KinematicsMode.NONE)
        )
        try:
            cals[NOMINAL_ROW] = calibrate_prepared(prepared, nominal)
        except HandEyeError as err:
            cals[NOMINAL_ROW] = " ".join(str(err).split())
    result_solver = DEFAULT_SOLVER.value if DEFAULT_SOLVER.value in cals else names[0]
    result = cals[result_solver]
    if isinstance(result, str):
        result_solver = next((n for n, c in cals.items() if not isinstance(c, str)), result_solver)
        result = cals[result_solver]
    if isinstance(result, str):
        msg = f"demo: every solver failed (first: {result})"
        raise InvalidInputError(msg)
    return cals, result_solver, result


def _print_comparison(backend: Any, cals: dict[str, Any], result_solver: str) -> None:
    """The true mount, then every method's and solver's error against it (stdout)."""
    import numpy as np

    from handeye.cli.output import format_table
    from handeye.units import deg_from_rad, mm_from_m

    truth = determined_mount(backend.scene)
    physical = backend.scene.mount
    t = [mm_from_m(float(v)) for v in truth.translation]
    o = sys.stdout
    o.write(
        f"true {backend.setup.mount_name}: translation ({t[0]:.2f}, {t[1]:.2f}, {t[2]:.2f}) mm, "
        f"rotation {deg_from_rad(float(np.linalg.norm(truth.rotvec))):.3f} deg "
        f"(truth.json, determined: {mm_from_m(truth.translation_distance_to(physical)):.3f} mm "
        f"from the physical mount)\n\n"
    )
    rows = comparison_rows(cals, truth, result_solver=result_solver)
    o.write(
        format_table(
            [
                "method",
                "rotation error (deg)",
                "translation error (mm)",
                "reported 1-sigma (deg / mm)",
                "kind",
            ],
            rows,
        )
    )
    o.write(
        "\n(errors against the determined mount, which folds in the part of the arm's DH error\n"
        " no data separate from it; 1-sigma: root sum of the per-axis std devs; the bundle\n"
        " calibrates the DH error from the joints: docs/estimator.md, 'Kinematic calibration')\n\n"
    )


def _unobservable_text(cal: Calibration) -> str:
    """What the data leave open and how to fix it ("" when they determine the whole mount)."""
    ref = cal.bundle
    if ref is None or not ref.unobservable:
        return ""
    lines = [f"motion class {ref.motion_class.value}: the data do not determine"]
    for u in ref.unobservable:
        lines += [f"  {u.parameter}: {u.why}", f"    fix: {u.fix}"]
    return "\n".join(lines) + "\n\n"


def run_simulated(args: argparse.Namespace) -> int:
    """Capture a simulated data set through the session loop, solve it with every solver."""
    from handeye.calibration.prepare import prepare_dataset
    from handeye.cli.calibrate import session_summary
    from handeye.cli.progress import progress_callback
    from handeye.data import load_dataset
    from handeye.errors import InvalidInputError
    from handeye.files import check_output_folder
    from handeye.io.options import priors_from_values
    from handeye.io.results import write_result

    started = time.perf_counter()
    quiet = bool(getattr(args, "quiet", False))
    n_poses = DEFAULT_SIM_POSES if args.n_poses is None else int(args.n_poses)
    if n_poses < 3:
        msg = f"--n-poses: expected >= 3 poses, got {n_poses}"
        raise InvalidInputError(msg)
    out: Path = args.out
    check_output_folder(out, name="--out")
    _prepare_folder(out)

    def note(text: str) -> None:
        if not quiet:
            sys.stderr.write(text + "\n")
            sys.stderr.flush()

    backend, session = _capture(args, out, n_poses, note)
    captured = time.perf_counter()

    dataset = load_dataset(out)
    prepared = prepare_dataset(dataset, progress=progress_callback("detecting", args))
    priors = priors_from_values(args.priors or [], where="--prior")
    cals, result_solver, result = _solve_all(prepared, note, priors)
    doc = write_result(out, result)
    report_line = _write_report(out, doc, dataset, prepared)
    solved = time.perf_counter()

    o = sys.stdout
    o.write(backend.describe() + "\n")
    o.write(session_summary(session))
    _print_comparison(backend, cals, result_solver)
    o.write(_unobservable_text(result))
    o.write(f"verdict of the {result_solver} result: {result.verdict}\n")
    o.write(f"files: {out}/dataset.json + images/, truth.json, result.json\n")
    o.write(report_line + "\n")
    o.write(
        f"time: {solved - started:.1f} s (capture {captured - started:.1f} s, "
        f"detect and solve {solved - captured:.1f} s)\n\n"
    )
    o.write(NEXT_STEPS.format(out=out))
    return 0


# ---- the synthetic in-memory demo -------------------------------------------------------------


def run_synthetic(args: argparse.Namespace) -> int:
    """Run the synthetic demo and print the truth table."""
    import numpy as np

    from handeye.calibration import calibrate_prepared
    from handeye.calibration.prepare import prepare_frames
    from handeye.choices import Setup
    from handeye.cli.output import format_table
    from handeye.sim.synthetic import SceneConfig, make_scene
    from handeye.targets import Chessboard
    from handeye.units import m_from_mm, rad_from_deg

    setup = Setup.parse(args.setup)
    n_poses = DEFAULT_SYNTHETIC_POSES if args.n_poses is None else args.n_poses
    config = SceneConfig(
        setup=setup,
        n_frames=n_poses,
        pixel_noise_px=args.pixel_noise_px,
        robot_trans_noise_m=m_from_mm(args.robot_noise_mm),
        robot_rot_noise_rad=rad_from_deg(args.robot_noise_deg),
    )
    scene = make_scene(config, rng=np.random.default_rng(args.seed))
    target = Chessboard((config.board_cols, config.board_rows), config.square_size_m)
    prepared = prepare_frames(
        setup=setup,
        target=target,
        camera=scene.camera,
        base_T_flange=scene.base_T_flange,
        corners=scene.detections,
    )
    cal = calibrate_prepared(prepared)
    out = sys.stdout
    out.write(
        f"synthetic {setup.value} scene: {config.n_frames} robot poses, "
        f"{config.board_cols}x{config.board_rows} chessboard ({config.square_size_m * 1000:.0f} mm), "
        f"{scene.camera.width}x{scene.camera.height} camera, corner noise {config.pixel_noise_px} px, "
        f"robot noise {args.robot_noise_mm} mm / {args.robot_noise_deg} deg, seed {args.seed}\n"
    )
    t = scene.mount.translation * 1000.0
    out.write(
        f"true {setup.mount_name}: translation ({t[0]:.2f}, {t[1]:.2f}, {t[2]:.2f}) mm, "
        f"rotation {np.degrees(np.linalg.norm(scene.mount.rotvec)):.3f} deg\n\n"
    )
    rows = []
    for outcome in cal.comparison.outcomes:
        if outcome.result is None:
            rows.append([outcome.method.value, "-", "-", f"failed: {outcome.reason}"])
            continue
        mount = outcome.result.mount
        rot_err = np.degrees(mount.rotation_angle_to(scene.mount))
        trans_err = mount.translation_distance_to(scene.mount) * 1000.0
        note = f"failed: {outcome.reason}" if outcome.failed else ""
        if outcome.method is cal.start_method:
            note = "start"
        rows.append([outcome.method.value, f"{rot_err:.4f}", f"{trans_err:.3f}", note])
    rot_err = np.degrees(cal.mount.rotation_angle_to(scene.mount))
    trans_err = cal.mount.translation_distance_to(scene.mount) * 1000.0
    rows.append([cal.result_label, f"{rot_err:.4f}", f"{trans_err:.3f}", "<- result"])
    out.write(format_table(["method", "rotation error (deg)", "translation error (mm)", ""], rows))
    out.write("\n\n")
    out.write(f"verdict of the {cal.result_label} result: {cal.verdict}\n")
    out.write(
        "next: record your own robot poses and images into a data set "
        "(docs/formats.md) and run `handeye solve DATASET`.\n"
    )
    return 0


__all__ = ["add_parser", "comparison_rows", "run", "run_simulated", "run_synthetic"]
