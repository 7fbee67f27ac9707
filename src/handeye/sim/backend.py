"""The simulator as a capture backend: a simulated cell, the planner's guess of it, its plan.

`SimBackend(SimSettings(...))` builds a cell (`make_sim_scene`) and a pose plan from its
settings alone, so that `handeye calibrate --resume` re-creates the same cell and plan from
the settings stored in `session.json` (`meta.sim`). Poses come from the look-at planner
around the target (`PlanKind.RANDOM`), from next-best-pose selection over its candidates
(`PlanKind.BEST`), or, with a goal, chosen one by one from the solve so far among the same
candidates (`PlanKind.ADAPTIVE`, `SimBackend.adaptive_plan`). They plan with a rough guess of
the cell (the true mount and target pose off by a few millimetres and degrees, as a tape
measure would give), so a few poses miss the target, as on a real cell.

Frames record the measured flange pose and encoder readings; the data set names the arm
(`robot: {"model": ...}`). The robots `scara` and `gantry` (`handeye.sim.planar`) have no DH
model: their data sets name no arm (kinematic calibration does not apply to them), and their
poses come from `planar_views` (their flange only turns about base z, or not at all); the best
plan orders those views by next-best-pose selection (sessions recorded before it did, whose
`meta.sim` has no `planar_best`, replay the views in their drawn order).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics import RobotDescription, arm_model
from handeye.planning import LookAtPlanner
from handeye.planning.adaptive import AdaptivePlan, PlanGoal
from handeye.planning.nbv import plan_next_best_poses
from handeye.planning.plans import BEST_CANDIDATES
from handeye.session import CaptureSettings, ImageObserver
from handeye.sim.adapters import SimCameraAdapter, SimRobotAdapter, scene_devices
from handeye.sim.cells import truth_document
from handeye.sim.noise import ImageNoise, RobotNoise
from handeye.sim.planar import PLANAR_ROBOTS, make_planar_scene, planar_views
from handeye.sim.scene import SimScene, make_sim_scene, target_outline, view_geometry
from handeye.targets import Target

if TYPE_CHECKING:
    from handeye.calibration.result import Calibration

BACKEND = "sim"
"""The backend's name in `session.json` (`meta.backend`)."""

META_VERSION = 1

GUESS_TRANS_ERROR_M = 0.005
"""Per-axis error of the planner's guess of the mount and target positions, metres."""

GUESS_ROT_ERROR_RAD = 0.03
"""Rotation error of the planner's guess of the mount and target orientations, radians."""


class PlanKind(str, Enum):
    """How the simulator's poses are planned."""

    RANDOM = "random"
    BEST = "best"
    ADAPTIVE = "adaptive"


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
        planar_best: SCARA and gantry `best` plans: `nbv` (next-best-pose order over the
            planar views) or `views` (the views as drawn: sessions recorded before `nbv`).
    """

    setup: Setup
    robot: str
    seed: int
    plan: PlanKind = PlanKind.RANDOM
    view_distance_m: float = 0.42
    realistic_noise: bool = True
    fail_first: int = 0
    planar_best: str = "nbv"

    def __post_init__(self) -> None:
        if self.planar_best not in ("nbv", "views"):
            msg = f"simulator: planar_best: expected 'nbv' or 'views', got {self.planar_best!r}"
            raise InvalidInputError(msg)

    def to_meta(self) -> dict[str, Any]:
        """The JSON block stored under `meta.sim`."""
        return {
            "version": META_VERSION,
            "setup": self.setup.value,
            "robot": self.robot,
            "seed": self.seed,
            "plan": self.plan.value,
            "view_distance_m": self.view_distance_m,
            "realistic_noise": self.realistic_noise,
            "fail_first": self.fail_first,
            "planar_best": self.planar_best,
        }

    @classmethod
    def from_meta(cls, data: Any, *, where: str) -> SimSettings:
        """Parse the `meta.sim` block.

        Raises:
            InvalidInputError: Naming the field that is missing or invalid.
        """
        if not isinstance(data, Mapping) or data.get("version") != META_VERSION:
            msg = f"{where}: expected a simulator block of version {META_VERSION}, got {data!r:.80}"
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
                planar_best=str(data.get("planar_best", "views")),
            )
        except (KeyError, ValueError, TypeError) as err:
            msg = f"{where}: expected setup, robot, seed, plan, view_distance_m, realistic_noise, fail_first; {err!r}"
            raise InvalidInputError(msg) from None


def perturbed(pose: Pose, rng: np.random.Generator) -> Pose:
    """`pose` moved by the planner's guess error (`GUESS_ROT_ERROR_RAD`, `GUESS_TRANS_ERROR_M`)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    offset = Pose.from_rotvec(
        axis * GUESS_ROT_ERROR_RAD, rng.uniform(-GUESS_TRANS_ERROR_M, GUESS_TRANS_ERROR_M, 3)
    )
    return pose @ offset


class SimBackend:
    """A simulated cell: robot, camera, target, the planner's guess and the pose plan.

    Implements `handeye.session.Backend`.
    """

    name = BACKEND
    replays_plan = True

    def __init__(self, settings: SimSettings) -> None:
        self.sim_settings = settings
        scene_seq, plan_seq, guess_seq = np.random.SeedSequence(settings.seed).spawn(3)
        image_noise = ImageNoise.realistic() if settings.realistic_noise else None
        self.scene: SimScene
        if settings.robot in PLANAR_ROBOTS:
            self.scene = make_planar_scene(
                rng=np.random.default_rng(scene_seq),
                setup=settings.setup,
                robot_model=PLANAR_ROBOTS[settings.robot],
                realistic_noise=settings.realistic_noise,
                image_noise=image_noise,
                fail_first=settings.fail_first,
            )
        else:
            self.scene = make_sim_scene(
                rng=np.random.default_rng(scene_seq),
                setup=settings.setup,
                robot_model=arm_model(settings.robot),
                robot_noise=RobotNoise() if settings.realistic_noise else RobotNoise.none(),
                image_noise=image_noise,
                view_distance_m=settings.view_distance_m,
                fail_first=settings.fail_first,
            )
        self._plan_seed = plan_seq
        guess_rng = np.random.default_rng(guess_seq)
        scene = self.scene
        target = scene.target
        self.geometry = view_geometry(
            scene,
            mount=perturbed(scene.mount, guess_rng),
            target_pose=perturbed(scene.target_pose, guess_rng),
        )
        outline = target_outline(target)
        self.planner = LookAtPlanner(
            geometry=self.geometry,
            target_centre_m=0.5 * (outline.min(axis=0) + outline.max(axis=0)),
            present_at_m=scene.look_at_point,
        )
        self.robot: SimRobotAdapter
        self.camera: SimCameraAdapter
        self.robot, self.camera = scene_devices(scene)
        self.observer = ImageObserver(self.camera, target)

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any], *, where: str) -> SimBackend:
        """Re-create the backend from a session's meta block."""
        return cls(SimSettings.from_meta(meta.get(BACKEND), where=f"{where}: meta.sim"))

    @property
    def target(self) -> Target:
        """The calibration target."""
        return self.scene.target

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        return self.sim_settings.setup

    @property
    def planar(self) -> bool:
        """Whether the robot is a SCARA or a gantry (`handeye.sim.planar`)."""
        return self.sim_settings.robot in PLANAR_ROBOTS

    @property
    def robot_description(self) -> RobotDescription | None:
        """The simulated arm's model (None for a SCARA or gantry: no DH model)."""
        return None if self.planar else RobotDescription(model=self.sim_settings.robot)

    @property
    def settings(self) -> CaptureSettings:
        """No settling; the default camera retries, without waiting."""
        return CaptureSettings()

    def meta(self) -> dict[str, Any]:
        """The block stored in `session.json` so that `--resume` can re-create the backend."""
        return {"backend": BACKEND, BACKEND: self.sim_settings.to_meta()}

    def dataset_meta(self) -> dict[str, Any]:
        """Nothing beyond the session's own data set meta."""
        return {}

    def truth(self) -> dict[str, Any]:
        """The session's `truth.json` (`handeye.sim.cells.truth_document`)."""
        return truth_document(self.scene)

    def describe(self) -> str:
        """One line about the cell."""
        s = self.sim_settings
        noise = (
            "realistic image noise, robot repeatability and DH error"
            if s.realistic_noise
            else "no noise"
        )
        if self.planar and s.realistic_noise:
            noise = "realistic image noise and robot repeatability (no DH model)"
        cam = self.scene.camera_model
        return (
            f"simulated {s.setup.value} cell: {s.robot} arm, {self.target.describe()}, "
            f"{cam.width}x{cam.height} camera, {noise}, seed {s.seed}"
        )

    def plan(self, *, max_attempts: int | None) -> Iterable[Pose]:
        """The pose plan (the same sequence every time for the same settings).

        Random: views the guess predicts in view (reachability is left to the robot, so some
        are skipped as unreachable). Best: the next-best-pose order over `BEST_CANDIDATES`
        predicted-visible, reachable candidates.

        Raises:
            InvalidInputError: For the adaptive plan (it needs a goal: `adaptive_plan`).
        """
        rng = np.random.default_rng(self._plan_seed)
        kind = self.sim_settings.plan
        if kind is PlanKind.ADAPTIVE:
            msg = "simulator: the adaptive plan needs its goal (SimBackend.adaptive_plan)"
            raise InvalidInputError(msg)
        if self.planar and (kind is PlanKind.RANDOM or self.sim_settings.planar_best == "views"):
            return planar_views(self.geometry, PLANAR_ROBOTS[self.sim_settings.robot], rng)
        if kind is PlanKind.RANDOM:
            return self.planner.views(rng)
        candidates = self._candidates(rng)
        n = min(len(candidates), max(BEST_CANDIDATES // 4, max_attempts or 0))
        if n < 1:
            return ()
        return plan_next_best_poses(
            candidates, n, geometry=self.geometry, require_visible=False
        ).poses

    @property
    def adaptive(self) -> bool:
        """Whether the plan is made as the session goes (`adaptive_plan`, needs a goal)."""
        return self.sim_settings.plan is PlanKind.ADAPTIVE

    def _candidates(self, rng: np.random.Generator) -> tuple[Pose, ...]:
        """The pool the best and adaptive plans choose from (reachable, predicted in view)."""
        if self.planar:
            views = planar_views(self.geometry, PLANAR_ROBOTS[self.sim_settings.robot], rng)
            return tuple(itertools.islice(views, BEST_CANDIDATES))
        return self.planner.candidates(rng, reachable=self.scene.robot.is_reachable)

    def adaptive_plan(
        self,
        goal: PlanGoal,
        latest: Callable[[], Calibration | None],
        *,
        max_poses: int | None,
        tried: Sequence[Pose] = (),
    ) -> AdaptivePlan:
        """The adaptive plan over the best plan's candidates (`handeye.planning.adaptive`).

        Made as it goes: a resumed session passes the poses it `tried` and continues from the
        solve of the frames it kept.
        """
        rng = np.random.default_rng(self._plan_seed)
        return AdaptivePlan(
            self._candidates(rng),
            goal=goal,
            latest=latest,
            guess=self.geometry,
            max_poses=max_poses,
            tried=tried,
        )

    def close(self) -> None:
        """Nothing to release."""


__all__ = [
    "BACKEND",
    "GUESS_ROT_ERROR_RAD",
    "GUESS_TRANS_ERROR_M",
    "PlanKind",
    "SimBackend",
    "SimSettings",
    "perturbed",
]
