"""Adaptive capture plan: each next pose chosen from the solve of the frames kept so far.

`AdaptivePlan` is a pose plan (`handeye.session.run_session`) over a fixed pool of candidate
flange poses (reachable views, e.g. `LookAtPlanner.views` or the Viam sampler's draws). Before
each move it asks for the latest solve of the session (`latest`, the stopping rule's own: the
engine asks the rule after every kept frame, then the plan for its next entry) and picks the
candidate whose view is predicted to bring the goal's worst ratio down most
(`PlanGoal.ratio`: the mount's 1-sigma over the requested one, or the predicted error at a
work point over its goal).

The prediction is the estimator's Fisher information at the solved mount and target pose with
the fitted noise levels (`handeye.solvers.bundle.ChainAt.frame_informations`): pixel noise on
every predicted corner, robot noise as a prior on each frame's correction, and, when the fit
calibrated the arm from recorded joints, the kinematic corrections it chose as parameters (a
candidate's joints from the nominal inverse kinematics, started at the last kept frame's). The
per-axis ratio of the reported to the predicted 1-sigma of the kept frames scales every
prediction (what the fit adds besides: the noise selection, the spatial-block jackknife's
inflation), and the frame jackknife's inflation is predicted for each design: the jackknife
the model expects for it (large where one frame carries much of the information) times the
misfit the last jackknife measured. Before the first solve the plan follows the next-best-pose
order of the guess over its first `OPENING_POSES` picks (`handeye.planning.nbv`), then, or
without a guess, the pool's own order. A prediction that fails is logged and the pool's next
pose taken: the plan never ends a capture.

Conventions:
    Poses `base_T_flange`, metres; covariances as `handeye.quality.covariance` (w rad, v m).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from handeye._types import FloatArray
from handeye.calibration.result import Calibration
from handeye.errors import HandEyeError, InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel, UnreachablePoseError, solve_ik
from handeye.kinematics.corrections import KinematicSet, candidate_parameters, identifiable
from handeye.planning.nbv import DEFAULT_NOISE, ViewGeometry, plan_next_best_poses
from handeye.quality.covariance import predicted_detections
from handeye.solvers.bundle import JACKKNIFE_MIN_RATIO, MIN_JACKKNIFE_FRAMES, ChainAt, NoiseLevels

logger = logging.getLogger(__name__)

WEAK_PRIOR_ROT_RAD = 1.0
"""Weak prior on the mount's and target pose's rotations (keeps few views invertible)."""

WEAK_PRIOR_TRANS_M = 1.0
"""Weak prior on their translations, metres."""

SAME_POSE_TRANS_M = 1e-3
"""A candidate within this distance (and `SAME_POSE_ROT_RAD`) of a kept frame was taken."""

SAME_POSE_ROT_RAD = 1e-2
"""Rotation part of the same-pose test, radians."""

OPENING_POSES = 12
"""Poses of the guess's next-best-pose order the plan starts with (a solve needs 5 frames)."""

IK_SEED = 0
"""Seed of the random restarts of the candidates' inverse kinematics (the plan is repeatable)."""


class PlanGoal(Protocol):
    """What the adaptive plan brings down: a ratio of a predicted mount covariance to a goal."""

    def ratio(self, mount: Pose, covariance: FloatArray) -> float:
        """The worst ratio of what `covariance` (6x6, w rad, v m) predicts to the goal (<= 1: met)."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class Estimate:
    """What the plan assumes about the cell at one step.

    Attributes:
        geometry: Camera, target corners, mount and target pose (solved, or the guess).
        noise: Noise levels of the prediction.
        kept: Flange poses of the frames in the fit.
        scale: Per-axis ratio of the reported (before the jackknife's inflation) to the
            predicted 1-sigma of `kept`, (6,) (rotation, translation).
        misfit: Per block (rotation, translation), the frame jackknife's variance over what
            the model predicts for the jackknife of the kept design (1: the frames scatter as
            the noise model says; None: no jackknife yet, taken as 1).
        arm: The nominal arm, when the fit calibrated its kinematics from recorded joints.
        kept_joints: The kept frames' joints (with `arm`).
        kinematics: Entries of the kinematic correction vector in the prediction (with `arm`).
        shared: The reported covariance's part that every frame shares (the target's size,
            the intrinsics: `BundleResult.shared_covariance`), added to every prediction
            unchanged: more views do not shrink it.
    """

    geometry: ViewGeometry
    noise: NoiseLevels
    kept: tuple[Pose, ...]
    scale: FloatArray
    misfit: tuple[float, float] | None = None
    arm: ArmModel | None = None
    kept_joints: tuple[tuple[float, ...], ...] = ()
    kinematics: tuple[int, ...] = ()
    shared: FloatArray = field(default_factory=lambda: np.zeros((6, 6)))


def _weak_prior(size: int) -> FloatArray:
    prior = np.zeros((size, size))
    diag = [WEAK_PRIOR_ROT_RAD**-2] * 3 + [WEAK_PRIOR_TRANS_M**-2] * 3
    prior[np.arange(12), np.arange(12)] = diag * 2
    return prior


def _chain(
    estimate: Estimate, poses: Sequence[Pose], joints: Sequence[Sequence[float]] | None
) -> tuple[FloatArray, FloatArray, list[int]]:
    """Per-view information of the views that see the target, the prior, their positions."""
    g = estimate.geometry
    detections = predicted_detections(
        g.setup, g.mount, g.target_pose, poses, g.camera, g.object_points
    )
    seen = [k for k, d in enumerate(detections) if d is not None]
    kinematic = estimate.arm is not None and joints is not None and bool(estimate.kinematics)
    size = 12 + (len(estimate.kinematics) if kinematic else 0)
    if not seen:
        return np.zeros((0, size, size)), np.zeros((size, size)), []
    infos, prior = ChainAt(
        setup=g.setup,
        mount=g.mount,
        target_pose=g.target_pose,
        base_T_flange=[poses[k] for k in seen],
        detections=[d for d in detections if d is not None],
        camera=g.camera,
        robot=estimate.arm if kinematic else None,
        joints_rad=[joints[k] for k in seen] if kinematic and joints is not None else None,
        kinematics=estimate.kinematics if kinematic else (),
    ).frame_informations(estimate.noise)
    return infos, prior, seen


def _kept_chain(estimate: Estimate) -> tuple[FloatArray, FloatArray]:
    """The kept frames' per-frame information and the prior (weak pose prior included)."""
    infos, prior, _ = _chain(
        estimate, estimate.kept, estimate.kept_joints if estimate.arm is not None else None
    )
    return infos, _weak_prior(prior.shape[0]) + prior


def _block_traces(cov: FloatArray) -> FloatArray:
    """Traces of the mount's rotation and translation blocks, (..., 6, 6) -> (..., 2)."""
    rot = np.trace(cov[..., :3, :3], axis1=-2, axis2=-1)
    trans = np.trace(cov[..., 3:6, 3:6], axis1=-2, axis2=-1)
    return np.stack([rot, trans], axis=-1)


def expected_jackknife(frames: FloatArray, total: FloatArray) -> FloatArray:
    """Mount block of the delete-one-frame jackknife covariance the model predicts.

    The bundle's jackknife (`handeye.solvers.bundle._honesty`) is
    `C = (n-1)/n sum_i (d_i - mean)(d_i - mean)^T` with `d_i = (S - S_i)^-1 b_i`. Under the
    model the frames' reduced gradients at the optimum have `E[b_i b_j^T] =
    delta_ij S_i - S_i S^-1 S_j`, so with `A_i = (S - S_i)^-1` and `M = sum_i A_i S_i`:

        E[C] = (n-1)/n [sum_i A_i S_i S^-1 - (sum_i A_i S_i A_i - M S^-1 M^T) / n].

    For small leverages this is `S^-1`; where a frame carries much of the information it is
    more: the jackknife's own excess, which a misfit multiplies.

    Args:
        frames: Per-frame information `S_i`, (..., n, p, p), n >= 2.
        total: `S` (their sum, and a prior), (..., p, p).

    Returns:
        (..., 6, 6).
    """
    n = frames.shape[-3]
    inv = np.linalg.inv(total)
    a = np.linalg.inv(total[..., None, :, :] - frames)
    a_s = a @ frames
    first = np.einsum("...nip,...pj->...ij", a_s[..., :6, :], inv[..., :, :6])
    second = np.einsum("...nip,...npj->...ij", a_s[..., :6, :], a[..., :, :6])
    m = a_s.sum(axis=-3)[..., :6, :]
    third = m @ inv @ np.swapaxes(m, -1, -2)
    out = (n - 1) / n * (first - (second - third) / n)
    return np.asarray(0.5 * (out + np.swapaxes(out, -1, -2)))


def predicted_covariances(
    estimate: Estimate,
    candidates: Sequence[Pose],
    joints: Sequence[Sequence[float]] | None = None,
) -> tuple[FloatArray, list[int]]:
    """The 6x6 mount covariance the solve is predicted to report after adding each view.

    The model's covariance of the kept frames and the candidate, per axis times
    `estimate.scale`, and per block inflated as the jackknife is predicted to inflate it
    (`misfit` times the model's own expectation of the jackknife over the model's variance,
    when above 1 and the design has `MIN_JACKKNIFE_FRAMES` frames).
    `estimate.kept` must hold at least one frame that sees the target.

    Returns:
        (covariances (m, 6, 6) of the candidates predicted to see the target; their indices
        into `candidates`).
    """
    kept_info, base_prior = _kept_chain(estimate)
    infos, _, seen = _chain(estimate, candidates, joints)
    if not seen:
        return np.zeros((0, 6, 6)), []
    base = base_prior + np.sum(kept_info, axis=0)
    totals = base[None] + infos
    inv = np.linalg.inv(totals)
    model = inv[:, :6, :6]
    factor = np.ones((len(seen), 2))
    if len(kept_info) + 1 >= MIN_JACKKNIFE_FRAMES:
        misfit = np.asarray(estimate.misfit if estimate.misfit is not None else (1.0, 1.0))
        frames = np.concatenate(
            [np.broadcast_to(kept_info, (len(seen), *kept_info.shape)), infos[:, None]], axis=1
        )
        ratio = _block_traces(expected_jackknife(frames, totals)) / np.maximum(
            _block_traces(model), 1e-300
        )
        factor = np.maximum(1.0, misfit[None] * ratio)
    d = np.asarray(estimate.scale, dtype=np.float64)[None] * np.sqrt(np.repeat(factor, 3, axis=1))
    return np.asarray(model * d[:, :, None] * d[:, None, :] + estimate.shared[None]), seen


def _frame_share(applied: float, raw: float) -> float:
    """The part of an applied variance inflation the frame jackknife accounts for."""
    if math.isfinite(raw) and raw > JACKKNIFE_MIN_RATIO and applied >= raw:
        return raw
    return 1.0


def _scale(cal: Calibration, predicted: FloatArray) -> FloatArray:
    """Per-axis reported over predicted 1-sigma, the frame jackknife's inflation taken out.

    `predicted_covariances` predicts that inflation for each design; any other (the
    spatial-block jackknife's, without a kinematic calibration) stays in the scale.
    """
    rot, trans = cal.std_rotation_rad, cal.std_translation_m
    bundle = cal.bundle
    if rot is None or trans is None or bundle is None:
        return np.ones(6)
    (f_rot, f_trans), (r_rot, r_trans) = bundle.covariance_inflation, bundle.jackknife_ratio
    # The frames' own part: what every frame shares is added back unscaled by the prediction.
    own = np.sqrt(
        np.maximum(
            np.concatenate([rot, trans]) ** 2 - np.diag(np.asarray(bundle.shared_covariance)), 0.0
        )
    )
    reported = np.concatenate(
        [
            own[:3] / math.sqrt(_frame_share(f_rot, r_rot)),
            own[3:] / math.sqrt(_frame_share(f_trans, r_trans)),
        ]
    )
    sigma = np.sqrt(np.maximum(np.diag(predicted), 0.0))
    ok = np.isfinite(reported) & (sigma > 0)
    return np.where(ok, reported / np.where(ok, sigma, 1.0), 1.0)


def _misfit(
    cal: Calibration, kept_info: FloatArray, total: FloatArray
) -> tuple[float, float] | None:
    """The jackknife's ratio over the one the model predicts for the kept design (None: none)."""
    bundle = cal.bundle
    if bundle is None or len(kept_info) < MIN_JACKKNIFE_FRAMES:
        return None
    raw = np.asarray(bundle.jackknife_ratio, dtype=np.float64)
    if not np.all(np.isfinite(raw)):
        return None
    model = np.asarray(np.linalg.inv(total)[:6, :6], dtype=np.float64)
    expected = _block_traces(expected_jackknife(kept_info, total)) / _block_traces(model)
    out = raw / np.maximum(expected, 1e-300)
    return float(out[0]), float(out[1])


def estimate_from(
    cal: Calibration, guess: ViewGeometry | None, *, kinematics: tuple[int, ...] | None = None
) -> Estimate | None:
    """The plan's view of the cell after a solve (None: no bundle result, target or frame).

    The guess supplies the visibility outline; the solve the rest. `kinematics`: the
    correction entries to predict with when the joints are recorded (default those the fit
    chose); the scale and the misfit are measured with the fit's own.
    """
    from handeye.planning.advice import solved_geometry

    bundle = cal.bundle
    geometry = solved_geometry(
        cal, visibility_points=None if guess is None else guess.visibility_points
    )
    if bundle is None or geometry is None:
        return None
    prepared = cal.prepared
    used = [f.index for f in bundle.frames if f.used and f.index < prepared.n_used]
    kept = tuple(prepared.base_T_flange[i] for i in used)
    if not kept:
        return None
    calibration = bundle.robot_calibration
    joints = [prepared.joints_rad[i] for i in used] if prepared.joints_rad else []
    recorded = (
        calibration is not None
        and prepared.joints_source == "recorded"
        and bool(joints)
        and all(j is not None for j in joints)
    )
    fitted = Estimate(
        geometry=geometry,
        noise=bundle.noise,
        kept=kept,
        scale=np.ones(6),
        arm=calibration.model if recorded and calibration is not None else None,
        kept_joints=tuple(tuple(j) for j in joints if j is not None) if recorded else (),
        kinematics=tuple(calibration.parameters) if recorded and calibration is not None else (),
    )
    kept_info, total = _kept_chain(fitted)
    total = total + np.sum(kept_info, axis=0)
    return dataclasses.replace(
        fitted,
        scale=_scale(cal, np.linalg.inv(total)[:6, :6]),
        misfit=_misfit(cal, kept_info, total),
        kinematics=fitted.kinematics if kinematics is None or not recorded else kinematics,
        shared=np.array(bundle.shared_covariance, dtype=np.float64),
    )


class AdaptivePlan:
    """Iterator of `base_T_flange` poses, each chosen from the latest solve (module docstring).

    Args:
        candidates: The pool (reachable flange poses), each yielded at most once.
        goal: What to bring down.
        latest: The solve of the frames kept so far (None: none yet).
        guess: The cell as guessed before any frame (None: the pool's order until a solve).
        max_poses: Poses yielded at most (None: until the pool is used up).
        tried: Poses a resumed session already tried (their candidates are left out).
    """

    def __init__(
        self,
        candidates: Sequence[Pose],
        *,
        goal: PlanGoal,
        latest: Callable[[], Calibration | None],
        guess: ViewGeometry | None = None,
        max_poses: int | None = None,
        tried: Sequence[Pose] = (),
    ) -> None:
        if not candidates:
            msg = "adaptive plan: expected at least one candidate pose, got none"
            raise InvalidInputError(msg)
        self.candidates = tuple(candidates)
        self.goal = goal
        self.latest = latest
        self.guess = guess
        self.max_poses = max_poses
        self._left = list(range(len(self.candidates)))
        self._dh: tuple[int, ...] | None = None
        self._drop_taken(tried)
        self._opening = self._guess_order()
        self.yielded = 0
        self.last_predicted: float | None = None

    def _guess_order(self) -> list[int]:
        if self.guess is None:
            return list(range(len(self.candidates)))
        geometry = self.guess
        usable = [i for i, p in enumerate(self.candidates) if geometry.sees_target(p)]
        if not usable:
            return list(range(len(self.candidates)))
        plan = plan_next_best_poses(
            [self.candidates[i] for i in usable],
            min(len(usable), OPENING_POSES),
            geometry=geometry,
            noise=DEFAULT_NOISE,
            require_visible=False,
        )
        first = [usable[i] for i in plan.indices]
        return first + [i for i in range(len(self.candidates)) if i not in set(first)]

    def __iter__(self) -> Iterator[Pose]:
        return self

    def __next__(self) -> Pose:
        if not self._left or (self.max_poses is not None and self.yielded >= self.max_poses):
            raise StopIteration
        index = self._choose()
        self._left.remove(index)
        self.yielded += 1
        return self.candidates[index]

    def _drop_taken(self, kept: Sequence[Pose]) -> None:
        """Remove candidates a kept frame already took (a resumed session's)."""
        for pose in kept:
            for i in list(self._left):
                c = self.candidates[i]
                if (
                    c.translation_distance_to(pose) < SAME_POSE_TRANS_M
                    and c.rotation_angle_to(pose) < SAME_POSE_ROT_RAD
                ):
                    self._left.remove(i)

    def _choose(self) -> int:
        """The next candidate; the pool's next one when the prediction fails (logged).

        A plan that cannot predict must not end the capture: the session keeps going.
        """
        try:
            return self._predicted_choice()
        except Exception:
            logger.warning(
                "adaptive plan: prediction failed; next pose in the pool's order", exc_info=True
            )
            return self._left[0]

    def _predicted_choice(self) -> int:
        cal = self.latest()
        estimate = None
        if cal is not None:
            try:
                estimate = estimate_from(cal, self.guess)
            except (HandEyeError, np.linalg.LinAlgError) as err:
                logger.info("adaptive plan: no prediction from the solve (%s)", err)
        if estimate is None:
            self._opening = [i for i in self._opening if i in set(self._left)]
            return self._opening[0] if self._opening else self._left[0]
        self._drop_taken(estimate.kept)
        if not self._left:
            raise StopIteration
        left, joints = self._candidate_joints(estimate)
        if not left:
            return self._left[0]
        if estimate.arm is not None and joints is not None:
            estimate = self._with_dh(estimate, joints)
        poses = [self.candidates[i] for i in left]
        try:
            covs, seen = predicted_covariances(estimate, poses, joints)
        except (HandEyeError, np.linalg.LinAlgError) as err:
            logger.info("adaptive plan: prediction failed (%s); next pose in the pool's order", err)
            return left[0]
        visible = [k for k in seen if estimate.geometry.sees_target(poses[k])]
        if not visible:
            return left[0]
        rows = [seen.index(k) for k in visible]
        mount = estimate.geometry.mount
        values = [self.goal.ratio(mount, covs[r]) for r in rows]
        best = int(np.argmin(values))
        self.last_predicted = float(values[best])
        logger.info(
            "adaptive plan: next pose %d of %d left, predicted goal ratio %.3g",
            left[visible[best]],
            len(self._left),
            values[best],
        )
        return left[visible[best]]

    def _with_dh(self, estimate: Estimate, joints: Sequence[Sequence[float]]) -> Estimate:
        """Predict with every DH entry the session can identify, not only those chosen so far.

        With few frames the fit calibrates fewer entries than it will at the stop; planning
        for the larger set keeps the design good for it (the set is fixed on first use, from
        the kept and the candidates' joints).
        """
        arm = estimate.arm
        if arm is None:
            return estimate
        if self._dh is None:
            every = [*estimate.kept_joints, *joints]
            self._dh = identifiable(arm, every, candidate_parameters(KinematicSet.DH, arm.n_joints))
        if set(self._dh) <= set(estimate.kinematics):
            return estimate
        merged = tuple(sorted(set(self._dh) | set(estimate.kinematics)))
        # The scale and the misfit stay those measured with the fit's own set (as
        # `estimate_from(..., kinematics=merged)` would give, without linearising again).
        return dataclasses.replace(estimate, kinematics=merged)

    def _candidate_joints(
        self, estimate: Estimate
    ) -> tuple[list[int], list[tuple[float, ...]] | None]:
        """The candidates left that the prediction can score, and their nominal IK joints.

        Without a calibrated arm: every candidate left, no joints. With one: the candidates
        the nominal model reaches, their joints started at the last kept frame's, as a
        controller moving from there would choose them (again at every step: a redundant
        arm's choice depends on where it starts).
        """
        arm = estimate.arm
        if arm is None or not estimate.kept_joints:
            return list(self._left), None
        seed = np.asarray(estimate.kept_joints[-1], dtype=np.float64)
        rng = np.random.default_rng(IK_SEED)
        left: list[int] = []
        out: list[tuple[float, ...]] = []
        for i in self._left:
            try:
                q = solve_ik(arm, self.candidates[i], seeds=[seed], rng=rng).joints_rad
            except UnreachablePoseError:
                continue
            left.append(i)
            out.append(tuple(float(v) for v in q))
        return left, out


@dataclass(frozen=True, slots=True, kw_only=True)
class Suggestion:
    """The next view the adaptive plan suggests to an operator who moves the arm.

    Attributes:
        base_T_flange: The suggested flange pose, metres.
        kind: The motion from a kept frame (`handeye.planning.advice.one_motion_views`).
        predicted_ratio: The goal's worst ratio predicted after that view (<= 1: met).
    """

    base_T_flange: Pose
    kind: str
    predicted_ratio: float

    def words(self) -> str:
        """E.g. `suggested next: flange at (412.1, -20.3, 388.0) mm, rotation vector (...) deg ...`."""
        t = self.base_T_flange.translation * 1e3
        r = np.degrees(self.base_T_flange.rotvec)
        return (
            f"suggested next: flange at ({t[0]:.1f}, {t[1]:.1f}, {t[2]:.1f}) mm, rotation "
            f"vector ({r[0]:.1f}, {r[1]:.1f}, {r[2]:.1f}) deg in the base frame ({self.kind} "
            f"from a kept view; goal ratio after it {self.predicted_ratio:.2g})"
        )


def suggest(cal: Calibration | None, goal: PlanGoal) -> Suggestion | None:
    """The best view one motion away from a kept frame, by the adaptive plan's prediction.

    None before a solve, without a target and camera, or when no such view keeps the target
    in the image.
    """
    from handeye.planning.advice import one_motion_views

    if cal is None:
        return None
    views = one_motion_views(cal)
    if not views:
        return None
    plan = AdaptivePlan([p for _, p in views], goal=goal, latest=lambda: cal)
    pose = next(plan, None)
    if pose is None or plan.last_predicted is None:
        return None
    kind = next(k for k, p in views if p is pose)
    return Suggestion(base_T_flange=pose, kind=kind, predicted_ratio=plan.last_predicted)


__all__ = [
    "AdaptivePlan",
    "Estimate",
    "PlanGoal",
    "Suggestion",
    "estimate_from",
    "predicted_covariances",
    "suggest",
]
