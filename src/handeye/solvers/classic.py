"""Closed-form hand-eye solvers: OpenCV's five `calibrateHandEye` methods plus SHAH/LI.

The methods themselves are OpenCV's (STYLE §1); this module maps frames, checks the motion
set before solving, and compares methods against each other.

Conventions:
    One chain for both setups, `Y = G_i @ X @ C_i`, `C_i = camera_T_target[i]`:

    - eye-in-hand: `G_i = base_T_flange[i]`, `X = flange_T_camera`, `Y = base_T_target`;
    - eye-to-hand: `G_i = inv(base_T_flange[i])`, `X = base_T_camera`, `Y = flange_T_target`.

    Literature names: `A = inv(G_i) @ G_j`, `B = C_i @ inv(C_j)`, `A @ X == X @ B`. For
    eye-in-hand `A = flange_i_T_flange_j`, `B = camera_i_T_camera_j`, `X = flange_T_camera`.

    OpenCV `calibrateHandEye` (always by keyword): `R/t_gripper2base = G_i`,
    `R/t_target2cam = C_i`, output `cam2gripper = X`. For eye-to-hand this is OpenCV's
    documented inversion (pass `inv(base_T_flange)`; the output is `base_T_camera`).
    For hand-eye methods, `Y` is the chordal-mean rotation and mean translation of the
    per-frame `G_i @ X @ C_i`. Robot-world methods: see `handeye.solvers.robot_world`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from handeye.choices import Method, MethodFamily, Setup
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.solvers._common import (
    MotionStats,
    check_motion,
    opencv_solve,
    pose_from_rt,
    solved_result,
)
from handeye.solvers.chain import chain_poses, mean_pose, median_pose, validate_frames
from handeye.solvers.results import EyeInHandResult, EyeToHandResult, HandEyeResult
from handeye.solvers.robot_world import robot_world_chain
from handeye.units import deg_from_rad, mm_from_m

logger = logging.getLogger(__name__)

CONSENSUS_ROT_TOL_RAD = float(np.deg2rad(5.0))
"""A method whose mount rotation is further than this from the consensus is marked failed."""

CONSENSUS_TRANS_FLOOR_M = 0.05
"""Smallest translation distance from the consensus that marks a method failed."""

CONSENSUS_TRANS_SCALE = 5.0
"""Translation threshold includes this x the median distance of the methods to the consensus."""

CONSENSUS_TRANS_RANGE_FRACTION = 0.1
"""Translation threshold includes this x the median camera-to-target distance.

Closed-form translation errors grow with the viewing distance (Tsai & Lenz); on the Tabb set
(board 1.6-2.2 m away) sound methods differ by up to ~90 mm.
"""

MIN_METHODS_FOR_CONSENSUS = 3
"""Fewest successful methods for the consensus check to run."""


def hand_eye_chain(chain: Sequence[Pose], camera_T_target: Sequence[Pose], method: Method) -> Pose:
    """Solve `X` from `(G_i, C_i)` with one of OpenCV's five hand-eye methods (no checks).

    Raises:
        SolverError: If OpenCV fails or returns non-finite values.
    """
    rotation, translation = opencv_solve(
        cv2.calibrateHandEye, method, gripper2base=chain, target2cam=camera_T_target
    )
    return pose_from_rt(rotation, translation, what=f"{method.value} cam2gripper")


def solve_chain(
    chain: Sequence[Pose], camera_T_target: Sequence[Pose], method: Method
) -> tuple[Pose, Pose]:
    """Solve the chain for `(X, Y)` with any method, without input or motion checks.

    Raises:
        SolverError: If OpenCV fails or returns non-finite values.
    """
    if method.family is MethodFamily.ROBOT_WORLD:
        return robot_world_chain(chain, camera_T_target, method)
    mount = hand_eye_chain(chain, camera_T_target, method)
    target_pose = mean_pose([g @ mount @ c for g, c in zip(chain, camera_T_target, strict=True)])
    return mount, target_pose


def solve_classic(
    base_T_flange: Sequence[Pose],
    camera_T_target: Sequence[Pose],
    *,
    setup: Setup,
    method: Method | str,
) -> EyeInHandResult | EyeToHandResult:
    """Solve the hand-eye calibration in closed form.

    Args:
        base_T_flange: Flange poses in the base frame, one per frame (metres).
        camera_T_target: Target poses in the camera frame, one per frame (metres).
        setup: Eye-in-hand or eye-to-hand.
        method: Any `Method` (names such as `"park"` or `"CALIB_HAND_EYE_PARK"` accepted).

    Returns:
        `EyeInHandResult` (flange_T_camera, base_T_target) or `EyeToHandResult`
        (base_T_camera, flange_T_target).

    Raises:
        InvalidInputError: If the inputs are malformed or the method name is unknown.
        DegenerateMotionError: Fewer than 3 frames, near-pure translations, or all relative
            rotations about one axis.
        SolverError: If OpenCV fails or returns non-finite values.
    """
    method = Method.parse(method)
    setup = Setup.parse(setup)
    validate_frames(base_T_flange, camera_T_target)
    chain = chain_poses(setup, base_T_flange)
    return _solve_checked(setup, chain, camera_T_target, method, check_motion(setup, chain))


def _solve_checked(
    setup: Setup,
    chain: Sequence[Pose],
    camera_T_target: Sequence[Pose],
    method: Method,
    stats: MotionStats,
) -> HandEyeResult:
    mount, target_pose = solve_chain(chain, camera_T_target, method)
    return solved_result(
        setup, method=method, mount=mount, target_pose=target_pose, n_frames=len(chain), stats=stats
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodOutcome:
    """One method's run inside `solve_all`.

    Attributes:
        method: The method.
        result: Its result (kept even when marked failed by the consensus check, so that the
            outlier can be inspected); None when the solver raised.
        failed: True when the solver raised, returned non-finite values, or disagreed with the
            consensus of the other methods.
        reason: Why it failed, else None.
    """

    method: Method
    result: HandEyeResult | None
    failed: bool
    reason: str | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodComparison:
    """All methods run on the same data (`solve_all`)."""

    setup: Setup
    n_frames: int
    outcomes: tuple[MethodOutcome, ...]

    @property
    def successful(self) -> tuple[HandEyeResult, ...]:
        """Results of the methods not marked failed, in run order."""
        return tuple(o.result for o in self.outcomes if not o.failed and o.result is not None)

    @property
    def failed(self) -> tuple[MethodOutcome, ...]:
        """Outcomes marked failed."""
        return tuple(o for o in self.outcomes if o.failed)

    def outcome(self, method: Method | str) -> MethodOutcome:
        """The outcome of one method.

        Raises:
            InvalidInputError: If the method was not run.
        """
        wanted = Method.parse(method)
        for o in self.outcomes:
            if o.method is wanted:
                return o
        ran = ", ".join(o.method.value for o in self.outcomes)
        msg = f"method: expected one of the methods run ({ran}), got {wanted.value}"
        raise InvalidInputError(msg)


def _consensus_reasons(
    results: dict[Method, HandEyeResult], viewing_distance_m: float
) -> dict[Method, str]:
    """Mark methods far from the robust consensus of the mounts."""
    if len(results) < MIN_METHODS_FOR_CONSENSUS:
        return {}
    mounts = [r.mount for r in results.values()]
    centre = median_pose(mounts)
    distances = np.array([m.translation_distance_to(centre) for m in mounts])
    trans_tol = max(
        CONSENSUS_TRANS_FLOOR_M,
        CONSENSUS_TRANS_RANGE_FRACTION * viewing_distance_m,
        CONSENSUS_TRANS_SCALE * float(np.median(distances)),
    )
    reasons = {}
    for (method, result), dist in zip(results.items(), distances, strict=True):
        angle = result.mount.rotation_angle_to(centre)
        if angle > CONSENSUS_ROT_TOL_RAD or dist > trans_tol:
            reasons[method] = (
                f"disagrees with the other methods: {result.setup.mount_name} is "
                f"{deg_from_rad(angle):.2f} deg and {mm_from_m(dist):.1f} mm from their consensus "
                f"(limits {deg_from_rad(CONSENSUS_ROT_TOL_RAD):.2f} deg, {mm_from_m(trans_tol):.1f} mm)"
            )
    return reasons


def solve_all(
    base_T_flange: Sequence[Pose],
    camera_T_target: Sequence[Pose],
    *,
    setup: Setup,
    methods: Sequence[Method | str] = tuple(Method),
) -> MethodComparison:
    """Run several closed-form methods and flag the ones that fail or disagree.

    A method is marked failed when it raises (`SolverError`, e.g. non-finite output) or when,
    with at least MIN_METHODS_FOR_CONSENSUS successful methods, its mount is more than
    CONSENSUS_ROT_TOL_RAD, or more than max(CONSENSUS_TRANS_FLOOR_M,
    CONSENSUS_TRANS_RANGE_FRACTION x median camera-to-target distance, CONSENSUS_TRANS_SCALE x
    median distance of the methods), from the consensus (medoid rotation, per-axis median
    translation).

    Args:
        base_T_flange: Flange poses in the base frame, one per frame (metres).
        camera_T_target: Target poses in the camera frame, one per frame (metres).
        setup: Eye-in-hand or eye-to-hand.
        methods: Methods to run, in order (default: all seven).

    Returns:
        One outcome per method.

    Raises:
        InvalidInputError: If the inputs are malformed, a method is unknown or repeated.
        DegenerateMotionError: If the motion set is degenerate (the same for every method).
    """
    setup = Setup.parse(setup)
    parsed = [Method.parse(m, where="methods") for m in methods]
    if len(set(parsed)) != len(parsed) or not parsed:
        msg = f"methods: expected distinct method names, got {[m.value for m in parsed]}"
        raise InvalidInputError(msg)
    validate_frames(base_T_flange, camera_T_target)
    chain = chain_poses(setup, base_T_flange)
    stats = check_motion(setup, chain)
    results: dict[Method, HandEyeResult] = {}
    errors: dict[Method, str] = {}

    def solve(method: Method) -> HandEyeResult | str:
        try:
            return _solve_checked(setup, chain, camera_T_target, method, stats)
        except HandEyeError as err:
            return str(err)

    # OpenCV releases the GIL, so the methods run side by side on the cores (each is
    # independent: the results do not depend on the threads).
    with ThreadPoolExecutor(max_workers=max(1, min(len(parsed), os.cpu_count() or 1))) as pool:
        solved = list(pool.map(solve, parsed))
    for method, outcome in zip(parsed, solved, strict=True):
        if isinstance(outcome, str):
            errors[method] = outcome
            logger.warning("%s failed: %s", method.value, outcome)
        else:
            results[method] = outcome
    viewing_distance_m = float(np.median([np.linalg.norm(c.translation) for c in camera_T_target]))
    reasons = _consensus_reasons(results, viewing_distance_m)
    outcomes = []
    for method in parsed:
        if method in errors:
            outcomes.append(
                MethodOutcome(method=method, result=None, failed=True, reason=errors[method])
            )
        elif method in reasons:
            logger.warning("%s marked failed: %s", method.value, reasons[method])
            outcomes.append(
                MethodOutcome(
                    method=method, result=results[method], failed=True, reason=reasons[method]
                )
            )
        else:
            outcomes.append(MethodOutcome(method=method, result=results[method], failed=False))
    return MethodComparison(setup=setup, n_frames=len(base_T_flange), outcomes=tuple(outcomes))


__all__ = [
    "CONSENSUS_ROT_TOL_RAD",
    "CONSENSUS_TRANS_FLOOR_M",
    "CONSENSUS_TRANS_RANGE_FRACTION",
    "CONSENSUS_TRANS_SCALE",
    "EyeInHandResult",
    "EyeToHandResult",
    "HandEyeResult",
    "Method",
    "MethodComparison",
    "MethodFamily",
    "MethodOutcome",
    "hand_eye_chain",
    "solve_all",
    "solve_chain",
    "solve_classic",
]
