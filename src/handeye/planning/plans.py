"""Pose plans for a capture session: random look-at views, next-best-pose order, `pose_sampling`.

A plan is an iterable of commanded `base_T_flange` poses (`handeye.session.run_session`).

- `LookAtPlanner.views`: look-at samples around the target, aimed with a guess of the cell
  and kept only when the guess predicts the target in view (reachability is the robot's to
  report, so some are skipped as unreachable, as on a real cell);
- `LookAtPlanner.best_plan`: the next-best-pose order (`plan_next_best_poses`) over such
  views that are also reachable;
- `sampled_plan`: the Viam module's auto mode, the configured sampler's draws one by one.

Conventions:
    Poses are `base_T_flange`, metres. The guess (`ViewGeometry`) gives the mount and target
    pose of the setup (eye-in-hand: `flange_T_camera` and `base_T_target`; eye-to-hand:
    `base_T_camera` and `flange_T_target`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from handeye._types import Vec3
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.planning.nbv import ViewGeometry, plan_next_best_poses
from handeye.planning.sampler import PoseSamplingConfig, WorkspaceBounds, sample_look_at_pose

PLAN_MARGIN_PX = 40.0
"""Predicted distance of the target from the image border that a planned view keeps, pixels."""

MAX_DRAWS_PER_POSE = 200
"""A look-at plan gives up after this many sampler draws per yielded pose."""

BEST_CANDIDATES = 240
"""Candidates (predicted visible and reachable) the next-best-pose plan chooses from."""

EYE_IN_HAND_LATERAL_M = 0.2
"""Eye-in-hand: camera positions within this distance of the target centre along x and y."""

EYE_IN_HAND_HEIGHT_M = (0.3, 0.5)
"""Eye-in-hand: camera heights above the target, metres."""

EYE_TO_HAND_BOX_M = 0.12
"""Eye-to-hand: target-centre positions within this distance of the presenting point, per axis."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class LookAtPlanner:
    """Random look-at views of a target, aimed with a guess of the cell.

    Attributes:
        geometry: The planner's guess of the cell (mount, target pose, camera, the target
            points that must stay in the image).
        target_centre_m: Centre of the printed target in the target frame, metres.
        present_at_m: Eye-to-hand: the base-frame point around which the flange presents the
            target, metres (unused eye-in-hand).
    """

    geometry: ViewGeometry
    target_centre_m: Vec3
    present_at_m: Vec3 | None = None

    def __post_init__(self) -> None:
        if self.geometry.setup is Setup.EYE_TO_HAND and self.present_at_m is None:
            msg = "look-at planner: eye-to-hand needs present_at_m (where the target is shown)"
            raise InvalidInputError(msg)

    def draw(self, rng: np.random.Generator) -> Pose:
        """One look-at sample.

        Eye-in-hand: the camera (guessed mount) is placed in a box above the target and looks
        at the target centre. Eye-to-hand: the target centre is placed in a box around the
        presenting point, its back (-z) turned towards the guessed camera position.
        """
        geometry = self.geometry
        centre = np.asarray(self.target_centre_m, dtype=np.float64)
        if geometry.setup is Setup.EYE_IN_HAND:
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
        present = np.asarray(self.present_at_m, dtype=np.float64)
        bounds = WorkspaceBounds(
            lower_m=present - EYE_TO_HAND_BOX_M, upper_m=present + EYE_TO_HAND_BOX_M
        )
        facing = sample_look_at_pose(bounds, geometry.mount.translation, rng=rng)
        base_T_target = facing @ Pose(np.diag([1.0, -1.0, -1.0]), -centre * [1.0, -1.0, -1.0])
        return base_T_target @ geometry.target_pose.inverse()

    def views(
        self,
        rng: np.random.Generator,
        *,
        reachable: Callable[[Pose], bool] | None = None,
        margin_px: float = PLAN_MARGIN_PX,
        max_draws: int = MAX_DRAWS_PER_POSE,
    ) -> Iterator[Pose]:
        """Yield draws the guess predicts in view (and `reachable` accepts).

        The plan ends after `max_draws` misses in a row.
        """
        while True:
            for _ in range(max_draws):
                pose = self.draw(rng)
                if not self.geometry.sees_target(pose, margin_px=margin_px):
                    continue
                if reachable is not None and not reachable(pose):
                    continue
                yield pose
                break
            else:
                return

    def candidates(
        self,
        rng: np.random.Generator,
        *,
        reachable: Callable[[Pose], bool],
        n_candidates: int = BEST_CANDIDATES,
    ) -> tuple[Pose, ...]:
        """`n_candidates` predicted-visible, reachable views (fewer when the draws run out)."""
        return tuple(itertools.islice(self.views(rng, reachable=reachable), n_candidates))

    def best_plan(
        self,
        rng: np.random.Generator,
        *,
        reachable: Callable[[Pose], bool],
        n_poses: int,
        n_candidates: int = BEST_CANDIDATES,
    ) -> tuple[Pose, ...]:
        """The next-best-pose order over `n_candidates` predicted-visible, reachable views.

        Returns:
            At most `n_poses` poses (fewer when fewer candidates were found).
        """
        candidates = self.candidates(rng, reachable=reachable, n_candidates=n_candidates)
        n = min(len(candidates), n_poses)
        if n < 1:
            return ()
        plan = plan_next_best_poses(candidates, n, geometry=self.geometry, require_visible=False)
        return plan.poses


def sampled_plan(config: PoseSamplingConfig) -> Iterator[Pose]:
    """The configured sampler's draws, `config.max_attempts` of them (failed draws dropped).

    Seeded with `config.rng()`, so a configuration with a seed gives the same plan each time.
    """
    rng = config.rng()
    for _ in range(config.max_attempts):
        try:
            yield sample_look_at_pose(
                config.bounds,
                config.look_at_point_m,
                rng=rng,
                roll_range_rad=config.roll_range_rad,
                roll_reference=config.roll_reference,
            )
        except InvalidInputError:
            continue


__all__ = [
    "BEST_CANDIDATES",
    "EYE_IN_HAND_HEIGHT_M",
    "EYE_IN_HAND_LATERAL_M",
    "EYE_TO_HAND_BOX_M",
    "MAX_DRAWS_PER_POSE",
    "PLAN_MARGIN_PX",
    "LookAtPlanner",
    "sampled_plan",
]
