"""`handeye calibrate`: capture a data set through a robot and camera, then solve it.

`--sim` drives the simulator (a rendered camera on a simulated arm with realistic noise);
`--viam CONFIG.json` drives a Viam machine (`handeye.viam.backend`: address and API key from
`VIAM_MACHINE_ADDRESS`, `VIAM_MACHINE_API_KEY_ID`, `VIAM_MACHINE_API_KEY` or a `.env` file);
`--resume DIR` continues an interrupted session in DIR with the backend recorded there.
Each backend supplies a `Robot`, a `Camera`, a target and a pose plan; the capture loop
(`handeye.session`) and the solve are shared. A backend is registered in `BACKENDS` with a
`from_meta` constructor (what `--resume` calls on the `session.json` meta block); a
hardware backend adds its own flag next to `--sim`.

The simulator's poses come from the look-at sampler around the target (`--plan random`) or
from next-best-pose selection over the sampler's candidates (`--plan best`). Both plan with
a rough guess of the cell (the true mount and target pose off by a few millimetres and
degrees, as a tape measure would give), so a few poses miss the target, as on a real cell.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from handeye.cli.solve import solve_folder, write_result

if TYPE_CHECKING:
    from handeye.geometry import Pose
    from handeye.session import Camera, Robot, SessionProgress, SessionResult
    from handeye.setup import Setup
    from handeye.sim import SimScene
    from handeye.targets import Target

logger = logging.getLogger(__name__)

EPILOG = """examples:
  handeye calibrate --sim --out sim-run/
  handeye calibrate --viam cell.json --out viam-run/   # VIAM_MACHINE_ADDRESS etc. or .env
  handeye calibrate --sim --setup eye-to-hand --robot panda --n-poses 20 --plan best --out e2h/
  handeye calibrate --resume sim-run/
  handeye calibrate --resume sim-run/ --n-poses 25      # extend a finished session
  handeye solve sim-run/
"""

DEFAULT_N_POSES = 15
ATTEMPTS_PER_POSE = 3
"""Default `--max-attempts` is this many times `--n-poses`."""

SIM_BACKEND = "sim"
VIAM_BACKEND = "viam"


class PlanKind(str, Enum):
    """How the simulator's poses are planned."""

    RANDOM = "random"
    BEST = "best"


# ---- the simulator backend ------------------------------------------------------------------

SIM_META_VERSION = 1
GUESS_TRANS_ERROR_M = 0.005
"""Per-axis error of the planner's guess of the mount and target positions, metres."""
GUESS_ROT_ERROR_RAD = 0.03
"""Rotation error of the planner's guess of the mount and target orientations, radians."""
PLAN_MARGIN_PX = 40.0
"""Predicted distance of the target from the image border that a planned view keeps, pixels."""
MAX_DRAWS_PER_POSE = 200
"""The random plan gives up after this many sampler draws per yielded pose."""
BEST_CANDIDATES = 240
"""Candidates (predicted visible and reachable) the next-best-pose plan chooses from."""
EYE_IN_HAND_LATERAL_M = 0.2
"""Eye-in-hand: camera positions within this distance of the target centre along x and y."""
EYE_IN_HAND_HEIGHT_M = (0.3, 0.5)
"""Eye-in-hand: camera heights above the target, metres."""
EYE_TO_HAND_BOX_M = 0.12
"""Eye-to-hand: target-centre positions within this distance of the presenting point, per axis."""


@dataclass(frozen=True, slots=True, kw_only=True)
class SimSettings:
    """Everything that re-creates a simulated cell and its plan (stored in `session.json`).

    Attributes:
        setup: Eye-in-hand or eye-to-hand.
        robot: Built-in arm name.
        seed: Seed of every random stream (cell, noise, plan, the planner's guess).
        plan: Random look-at poses or next-best-pose selection.
        view_distance_m: Camera-to-target distance of the nominal view, metres.
        realistic_noise: Image blur/noise/vignetting and robot repeatability + DH error;
            False gives a perfect robot and sharp noise-free images.
        fail_first: The first captures that fail (tests the retries).
    """

    setup: Setup
    robot: str
    seed: int
    plan: PlanKind = PlanKind.RANDOM
    view_distance_m: float = 0.42
    realistic_noise: bool = True
    fail_first: int = 0

    def to_meta(self) -> dict[str, Any]:
        """The JSON block stored under `meta.sim`."""
        return {
            "version": SIM_META_VERSION,
            "setup": self.setup.value,
            "robot": self.robot,
            "seed": self.seed,
            "plan": self.plan.value,
            "view_distance_m": self.view_distance_m,
            "realistic_noise": self.realistic_noise,
            "fail_first": self.fail_first,
        }

    @classmethod
    def from_meta(cls, data: Any, *, where: str) -> SimSettings:
        """Parse the `meta.sim` block.

        Raises:
            InvalidInputError: Naming the field that is missing or invalid.
        """
        from handeye.errors import InvalidInputError
        from handeye.setup import Setup

        if not isinstance(data, Mapping) or data.get("version") != SIM_META_VERSION:
            msg = f"{where}: expected a simulator block of version {SIM_META_VERSION}, got {data!r:.80}"
            raise InvalidInputError(msg)
        try:
            return cls(
                setup=Setup.parse(data["setup"], where=f"{where}.setup"),
                robot=str(data["robot"]),
                seed=int(data["seed"]),
                plan=PlanKind(data["plan"]),
                view_distance_m=float(data["view_distance_m"]),
                realistic_noise=bool(data["realistic_noise"]),
                fail_first=int(data["fail_first"]),
            )
        except (KeyError, ValueError, TypeError) as err:
            msg = f"{where}: expected setup, robot, seed, plan, view_distance_m, realistic_noise, fail_first; {err!r}"
            raise InvalidInputError(msg) from None


def _perturbed(pose: Pose, rng: Any) -> Pose:
    import numpy as np

    from handeye.geometry import Pose

    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    offset = Pose.from_rotvec(
        axis * GUESS_ROT_ERROR_RAD, rng.uniform(-GUESS_TRANS_ERROR_M, GUESS_TRANS_ERROR_M, 3)
    )
    return pose @ offset


class SimBackend:
    """A simulated cell: robot, camera, target, the planner's guess and the pose plan."""

    name = SIM_BACKEND

    def __init__(self, settings: SimSettings) -> None:
        import numpy as np

        from handeye.kinematics import arm_model
        from handeye.planning import ViewGeometry
        from handeye.sim import ImageNoise, RobotNoise, make_sim_scene
        from handeye.sim.adapters import scene_devices
        from handeye.sim.scene import target_outline

        self.settings = settings
        scene_seq, plan_seq, guess_seq = np.random.SeedSequence(settings.seed).spawn(3)
        self.scene: SimScene = make_sim_scene(
            rng=np.random.default_rng(scene_seq),
            setup=settings.setup,
            robot_model=arm_model(settings.robot),
            robot_noise=RobotNoise() if settings.realistic_noise else RobotNoise.none(),
            image_noise=ImageNoise.realistic() if settings.realistic_noise else None,
            view_distance_m=settings.view_distance_m,
            fail_first=settings.fail_first,
        )
        self._plan_seed = plan_seq
        guess_rng = np.random.default_rng(guess_seq)
        scene = self.scene
        target = scene.target
        self.geometry = ViewGeometry(
            setup=settings.setup,
            camera=scene.camera_model,
            object_points=target.object_points(np.arange(target.n_corners)),
            mount=_perturbed(scene.mount, guess_rng),
            target_pose=_perturbed(scene.target_pose, guess_rng),
            visibility_points=target_outline(target, margin_m=scene.camera.margin_m),
        )
        self.robot: Robot
        self.camera: Camera
        self.robot, self.camera = scene_devices(scene)

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any], *, where: str) -> SimBackend:
        """Re-create the backend from a session's meta block."""
        return cls(SimSettings.from_meta(meta.get(SIM_BACKEND), where=f"{where}: meta.sim"))

    @property
    def target(self) -> Target:
        """The calibration target."""
        return self.scene.target

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        return self.settings.setup

    def meta(self) -> dict[str, Any]:
        """The block stored in `session.json` so that `--resume` can re-create the backend."""
        return {"backend": SIM_BACKEND, SIM_BACKEND: self.settings.to_meta()}

    def describe(self) -> str:
        """One line about the cell."""
        s = self.settings
        noise = (
            "realistic image noise, robot repeatability and DH error"
            if s.realistic_noise
            else "no noise"
        )
        cam = self.scene.camera_model
        return (
            f"simulated {s.setup.value} cell: {s.robot} arm, {self.target.describe()}, "
            f"{cam.width}x{cam.height} camera, {noise}, seed {s.seed}"
        )

    def _draw(self, rng: Any) -> Pose:
        """One look-at sample, aimed with the planner's guess of the cell.

        Eye-in-hand: the camera (guessed mount) is placed in a box above the target and looks
        at the target centre. Eye-to-hand: the target centre is placed in a box around the
        presenting point, its back (-z) turned towards the guessed camera position.
        """
        import numpy as np

        from handeye.geometry import Pose
        from handeye.planning import WorkspaceBounds, sample_look_at_pose
        from handeye.setup import Setup
        from handeye.sim.scene import target_outline

        scene = self.scene
        geometry = self.geometry
        outline = target_outline(scene.target)
        centre = 0.5 * (outline.min(axis=0) + outline.max(axis=0))
        if self.setup is Setup.EYE_IN_HAND:
            point = geometry.target_pose.apply(centre[None])[0]
            lat = EYE_IN_HAND_LATERAL_M
            low, high = EYE_IN_HAND_HEIGHT_M
            bounds = WorkspaceBounds.from_limits(
                (point[0] - lat, point[0] + lat),
                (point[1] - lat, point[1] + lat),
                (point[2] + low, point[2] + high),
            )
            base_T_camera = sample_look_at_pose(bounds, point, rng=rng)
            return base_T_camera @ geometry.mount.inverse()
        box = EYE_TO_HAND_BOX_M
        bounds = WorkspaceBounds(
            lower_m=scene.look_at_point - box, upper_m=scene.look_at_point + box
        )
        facing = sample_look_at_pose(bounds, geometry.mount.translation, rng=rng)
        base_T_target = facing @ Pose(np.diag([1.0, -1.0, -1.0]), -centre * [1.0, -1.0, -1.0])
        return base_T_target @ geometry.target_pose.inverse()

    def _visible_candidates(self, *, reachable: bool) -> Iterator[Pose]:
        import numpy as np

        rng = np.random.default_rng(self._plan_seed)
        while True:
            for _ in range(MAX_DRAWS_PER_POSE):
                pose = self._draw(rng)
                if not self.geometry.sees_target(pose, margin_px=PLAN_MARGIN_PX):
                    continue
                if reachable and not self.scene.robot.is_reachable(pose):
                    continue
                yield pose
                break
            else:
                return

    def plan(self, *, max_attempts: int) -> Iterable[Pose]:
        """The pose plan (the same sequence every time for the same settings).

        Random: sampler poses the guess predicts in view (reachability is left to the robot,
        so some are skipped as unreachable). Best: the next-best-pose order over
        `BEST_CANDIDATES` predicted-visible, reachable candidates.
        """
        if self.settings.plan is PlanKind.RANDOM:
            return self._visible_candidates(reachable=False)
        import itertools

        from handeye.planning import plan_next_best_poses

        candidates = list(
            itertools.islice(self._visible_candidates(reachable=True), BEST_CANDIDATES)
        )
        n = min(len(candidates), max(BEST_CANDIDATES // 4, max_attempts))
        plan = plan_next_best_poses(candidates, n, geometry=self.geometry, require_visible=False)
        return plan.poses


class Backend(Protocol):
    """What `calibrate` needs from a source of robot poses and images (sim, hardware)."""

    robot: Robot
    camera: Camera

    @property
    def target(self) -> Target:
        """The calibration target."""
        ...

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        ...

    def plan(self, *, max_attempts: int) -> Iterable[Pose]:
        """The pose plan; the same sequence on every call with the same stored settings."""
        ...

    def meta(self) -> dict[str, Any]:
        """JSON block for `session.json`: `{"backend": NAME, ...}` that `from_meta` reads."""
        ...

    def describe(self) -> str:
        """One line about the cell."""
        ...


def _viam_from_meta(meta: Mapping[str, Any], *, where: str) -> Backend:
    from handeye.viam.backend import ViamBackend

    return ViamBackend.from_meta(meta, where=where)


BACKENDS: dict[str, Callable[..., Backend]] = {
    SIM_BACKEND: SimBackend.from_meta,
    VIAM_BACKEND: _viam_from_meta,
}
"""Backend name (`meta.backend` in `session.json`) -> `from_meta(meta, *, where)` constructor.

Optional backend members the command uses when present: `session_settings()` (settling and
camera-retry keywords of `run_session`), `default_n_poses` / `default_max_attempts`,
`solver` / `method` (preferences for the solve) and `close()`.
"""


def _close(backend: Any) -> None:
    close = getattr(backend, "close", None)
    if close is not None:
        close()


# ---- progress -------------------------------------------------------------------------------


class SessionReporter:
    """Render session progress on stderr: a bar on a terminal, skip lines beside it."""

    def __init__(self, args: argparse.Namespace, *, label: str = "capturing") -> None:
        from handeye.cli._common import ProgressBar, is_terminal

        quiet = bool(getattr(args, "quiet", False))
        self.stream = sys.stderr
        self.enabled = not quiet and is_terminal(self.stream)
        self.bar = ProgressBar(label, stream=self.stream, enabled=self.enabled)

    def __call__(self, progress: SessionProgress) -> None:
        """Show one progress report."""
        attempt = progress.attempt
        if attempt is not None and attempt.reason is not None and self.enabled:
            self.stream.write(
                f"\r  pose {attempt.plan_index}: skipped, {attempt.reason.value}: "
                f"{attempt.detail[:70]}\x1b[K\n"
            )
        self.bar(progress.kept, progress.n_poses)


# ---- shared steps (also used by `handeye demo`) ----------------------------------------------


def session_summary(result: SessionResult) -> str:
    """Lines about what the session kept and skipped."""
    from collections import Counter

    counts = Counter(a.reason.value for a in result.skipped if a.reason is not None)
    skipped = ", ".join(f"{n} {reason}" for reason, n in sorted(counts.items()))
    retried = sum(a.camera_failures for a in result.attempts)
    lines = [
        f"session: {len(result.frames)}/{result.n_poses} frames kept from "
        f"{len(result.attempts)} planned poses ({result.status.value}) in {result.folder}",
    ]
    if skipped:
        lines.append(f"  skipped: {skipped}")
    if retried:
        lines.append(f"  camera retries: {retried} failed captures retried")
    return "\n".join(lines) + "\n"


def _check_min_frames(result: SessionResult) -> None:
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


def add_parser(subparsers: Any) -> None:
    """Register the `calibrate` subcommand."""
    from handeye.cli._common import add_calibration_flags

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
        "--resume", metavar="DIR", type=Path, help="continue the session in DIR and solve"
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="session folder (with --sim or --viam)"
    )
    parser.add_argument(
        "--setup", default="eye-in-hand", choices=("eye-in-hand", "eye-to-hand"), help="(--sim)"
    )
    parser.add_argument(
        "--robot", default="ur5e", choices=("ur5e", "ur10e", "panda"), help="(--sim)"
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (--sim, default 0)")
    parser.add_argument(
        "--plan",
        default=PlanKind.RANDOM.value,
        choices=[p.value for p in PlanKind],
        help="random look-at poses or next-best-pose selection (--sim, default random)",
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
    add_calibration_flags(parser, solver_default_help="default bundle; --viam: CONFIG's solver")
    parser.add_argument("--json", action="store_true", help="print one JSON result document")
    parser.set_defaults(func=run)


def _start_sim(args: argparse.Namespace) -> tuple[Backend, SessionResult]:
    from handeye.errors import InvalidInputError
    from handeye.setup import Setup

    if args.out is None:
        msg = "--out: expected the session folder to write, got none (--sim needs --out DIR)"
        raise InvalidInputError(msg)
    n_poses = DEFAULT_N_POSES if args.n_poses is None else args.n_poses
    max_attempts = ATTEMPTS_PER_POSE * n_poses if args.max_attempts is None else args.max_attempts
    backend = SimBackend(
        SimSettings(
            setup=Setup.parse(args.setup),
            robot=args.robot,
            seed=args.seed,
            plan=PlanKind(args.plan),
        )
    )
    return backend, _capture(backend, args, n_poses=n_poses, max_attempts=max_attempts)


def _capture(
    backend: Any, args: argparse.Namespace, *, n_poses: int, max_attempts: int, **settings: Any
) -> SessionResult:
    """Run a new capture session with a backend into `args.out`."""
    from handeye.session import run_session

    if not getattr(args, "quiet", False):
        sys.stderr.write(backend.describe() + "\n")
    return run_session(
        backend.robot,
        backend.camera,
        backend.plan(max_attempts=max_attempts),
        target=backend.target,
        setup=backend.setup,
        folder=args.out,
        n_poses=n_poses,
        max_attempts=max_attempts,
        progress=SessionReporter(args),
        meta=backend.meta(),
        **settings,
    )


def _start_viam(args: argparse.Namespace) -> tuple[Backend, SessionResult]:
    from handeye.errors import InvalidInputError
    from handeye.viam.backend import ViamBackend

    if args.out is None:
        msg = "--out: expected the session folder to write, got none (--viam needs --out DIR)"
        raise InvalidInputError(msg)
    backend = ViamBackend.from_config_file(args.viam)
    try:
        n_poses = backend.default_n_poses if args.n_poses is None else args.n_poses
        max_attempts = (
            max(backend.default_max_attempts, n_poses)
            if args.max_attempts is None
            else args.max_attempts
        )
        result = _capture(
            backend,
            args,
            n_poses=n_poses,
            max_attempts=max_attempts,
            **backend.session_settings(),
        )
    finally:
        backend.close()
    return backend, result


def resume(
    folder: Path, args: argparse.Namespace, *, n_poses: int | None, max_attempts: int | None
) -> tuple[Backend, SessionResult]:
    """Re-create the backend recorded in `folder` and continue its session."""
    from handeye.errors import InvalidInputError
    from handeye.session import SESSION_FILE, load_session, resume_session

    state = load_session(folder)
    where = str(folder / SESSION_FILE)
    name = state.meta.get("backend")
    if name not in BACKENDS:
        known = ", ".join(sorted(BACKENDS))
        msg = f"{where}: meta.backend: expected one of {known}, got {name!r}"
        raise InvalidInputError(msg)
    backend = BACKENDS[name](state.meta, where=where)
    if not getattr(args, "quiet", False):
        sys.stderr.write(
            f"resuming {folder}: {state.n_kept} frames kept, continuing at planned pose "
            f"{state.next_plan_index}\n{backend.describe()}\n"
        )
    total_attempts = state.max_attempts if max_attempts is None else max_attempts
    try:
        result = resume_session(
            folder,
            backend.robot,
            backend.camera,
            backend.plan(max_attempts=total_attempts),
            n_poses=n_poses,
            max_attempts=max_attempts,
            progress=SessionReporter(args),
        )
    finally:
        _close(backend)
    return backend, result


def run(args: argparse.Namespace) -> int:
    """Capture (or resume), solve, print the result and write `result.json`."""
    from handeye.cli._common import (
        calibration_options,
        exit_status,
        print_json,
        progress_callback,
    )
    from handeye.cli.solve import render_table
    from handeye.errors import InvalidInputError

    if args.resume is not None:
        if args.out is not None:
            msg = f"--out: the resumed session writes to its own folder {args.resume}, got --out {args.out}"
            raise InvalidInputError(msg)
        backend, result = resume(
            args.resume, args, n_poses=args.n_poses, max_attempts=args.max_attempts
        )
    elif args.viam is not None:
        backend, result = _start_viam(args)
    else:
        backend, result = _start_sim(args)
    _check_min_frames(result)
    configured = {
        "solver": getattr(backend, "solver", None),
        "method": getattr(backend, "method", None),
    }
    options = calibration_options(args, {k: v for k, v in configured.items() if v is not None})
    cal = solve_folder(result.folder, options, progress=progress_callback("detecting", args))
    doc = write_result(result.folder, cal)
    if args.json:
        print_json(doc)
        return exit_status(cal)
    out = sys.stdout
    out.write(session_summary(result))
    out.write("\n")
    out.write(render_table(cal, doc))
    out.write(f"\nwrote {result.folder / 'result.json'}\n")
    return exit_status(cal)


__all__ = [
    "BACKENDS",
    "VIAM_BACKEND",
    "Backend",
    "PlanKind",
    "SessionReporter",
    "SimBackend",
    "SimSettings",
    "add_parser",
    "run",
    "session_summary",
    "solve_folder",
    "write_result",
]
