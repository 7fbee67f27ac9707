"""Goals on the mount's 1-sigma, and advice on which motion brings a session closer to one.

`SigmaGoal` is the requested 1-sigma (the root sum of squares of the per-axis 1-sigmas, as the
verdict prints it). When a calibration is above its goal, `goal_advice` says how far it is,
which axis dominates and which motion would help most: `advise` predicts, with the estimator's
Fisher information (`handeye.planning.nbv`) at the solved mount and the fitted noise levels, what
one more view of each kind (tilted about the camera's x or y axis, rolled about the optical
axis, closer, farther) would do, scaled per axis by the ratio of the reported to the predicted
1-sigma, and how many such views the goal needs.

Conventions:
    Metres and radians, also in `SigmaGoal.as_dict` (the `stop_when` block of `session.json`);
    the messages print millimetres and degrees, like the flags, which are converted at the
    edges (`handeye.cli.calibrate`, the Viam attribute `stop_when`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye.calibration.result import Calibration
from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.solvers.bundle import NoiseLevels
from handeye.units import deg_from_rad, mm_from_m


def check_goal_value(value: Any, *, name: str) -> float | None:
    """A goal number: None (no goal on this quantity) or a finite number > 0.

    Raises:
        InvalidInputError: Naming the setting, the expected and the given value.
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        msg = f"{name}: expected a finite number > 0, got {value!r}"
        raise InvalidInputError(msg)
    if value <= 0:
        msg = f"{name}: expected a number > 0, got {value!r}"
        raise InvalidInputError(msg)
    return float(value)


RULE_NAME = "sigma"
"""`stop_when.rule` in `session.json`."""


AXES = ("x", "y", "z")


TILT_RAD = math.radians(20.0)
"""Tilt of the advised views about the camera's x or y axis, around the target centre."""


ROLL_RAD = math.radians(45.0)
"""Roll of the advised views about the optical axis."""


DISTANCE_FACTORS = {"closer": 0.8, "farther": 1.25}
"""Camera-to-target distance of the advised closer / farther views, relative to the frame's."""


MAX_ADVISED_POSES = 60
"""The advice stops counting views after this many (and says "more than")."""


MAX_PREDICTION_SCALE = 3.0
"""Above this ratio of reported to predicted 1-sigma the advice does not count views."""


@dataclass(frozen=True, slots=True, kw_only=True)
class SigmaGoal:
    """The requested 1-sigma of the mount (None: no goal on that quantity).

    Each is the root sum of squares of the three per-axis 1-sigmas, as the verdict prints it.

    Attributes:
        translation_m: Translation 1-sigma, metres.
        rotation_rad: Rotation 1-sigma, radians.
    """

    translation_m: float | None = None
    rotation_rad: float | None = None

    def __post_init__(self) -> None:
        t = check_goal_value(self.translation_m, name="until_sigma (translation, m)")
        r = check_goal_value(self.rotation_rad, name="until_sigma (rotation, rad)")
        if t is None and r is None:
            msg = "stopping rule: expected a translation or rotation goal, got neither"
            raise InvalidInputError(msg)
        object.__setattr__(self, "translation_m", t)
        object.__setattr__(self, "rotation_rad", r)

    @classmethod
    def from_dict(cls, data: Any, *, where: str) -> SigmaGoal:
        """Read a `stop_when` block written by `as_dict`.

        Raises:
            InvalidInputError: Naming `where` when the block is not a sigma goal.
        """
        if not isinstance(data, Mapping) or data.get("rule") != RULE_NAME:
            msg = f"{where}: expected a {RULE_NAME!r} stopping rule, got {data!r:.80}"
            raise InvalidInputError(msg)
        try:
            return cls(
                translation_m=data.get("translation_m"), rotation_rad=data.get("rotation_rad")
            )
        except InvalidInputError as err:
            msg = f"{where}: {err}"
            raise InvalidInputError(msg) from None

    def as_dict(self) -> dict[str, Any]:
        """The `stop_when` block: `{"rule": "sigma", "translation_m": ..., "rotation_rad": ...}`."""
        return {
            "rule": RULE_NAME,
            "translation_m": self.translation_m,
            "rotation_rad": self.rotation_rad,
        }

    def describe(self) -> str:
        """E.g. `1-sigma <= 0.1 mm and 0.01 deg`."""
        parts = []
        if self.translation_m is not None:
            parts.append(f"{mm_from_m(self.translation_m):.3g} mm")
        if self.rotation_rad is not None:
            parts.append(f"{deg_from_rad(self.rotation_rad):.3g} deg")
        return f"1-sigma <= {' and '.join(parts)}"

    def words(self, rotation_rad: np.ndarray, translation_m: np.ndarray) -> str:
        """E.g. `0.12 mm (goal 0.1), 0.008 deg (goal 0.01)` for the goals set."""
        parts = []
        if self.translation_m is not None:
            sigma, asked = mm_from_m(_rss(translation_m)), mm_from_m(self.translation_m)
            parts.append(f"{sigma:.3g} mm (goal {asked:.3g})")
        if self.rotation_rad is not None:
            sigma, asked = deg_from_rad(_rss(rotation_rad)), deg_from_rad(self.rotation_rad)
            parts.append(f"{sigma:.3g} deg (goal {asked:.3g})")
        return ", ".join(parts)

    def ratio(self, mount: Pose, covariance: np.ndarray) -> float:
        """The worse of the predicted 1-sigmas over their goals (`covariance`: 6x6, w rad, v m).

        The adaptive plan's objective (`handeye.planning.adaptive.PlanGoal`); `mount` unused.
        """
        sigma = np.sqrt(np.maximum(np.diag(np.asarray(covariance, dtype=np.float64)), 0.0))
        return float(np.nanmax(self.ratios(sigma[:3], sigma[3:])))

    def ratios(self, rotation_rad: np.ndarray, translation_m: np.ndarray) -> np.ndarray:
        """The 1-sigma over the goal, (rotation, translation); a ratio <= 1 meets the goal.

        Each 1-sigma is the root sum of squares of its three per-axis values (the verdict's);
        NaN where there is no goal on that quantity, infinity where an axis has no finite
        1-sigma (a parameter the data leave open, `BundleResult.unobservable`).
        """
        out = np.full(2, np.nan)
        if self.rotation_rad is not None:
            out[0] = _rss(rotation_rad) / self.rotation_rad
        if self.translation_m is not None:
            out[1] = _rss(translation_m) / self.translation_m
        goals = np.array([self.rotation_rad is not None, self.translation_m is not None])
        out[goals & ~np.isfinite(out)] = np.inf
        return out


WORK_POINT_RULE = "work_point"
"""`stop_when.rule` of a `WorkPointGoal` in `session.json`."""


@dataclass(frozen=True, slots=True, kw_only=True)
class WorkPointGoal:
    """A goal on the predicted error of a point the user works at.

    The point is fixed in the camera frame (where the camera sees what the robot will pick);
    its error is the 3-D RMS displacement the mount's uncertainty gives it in the mount's
    parent frame (flange eye-in-hand, base eye-to-hand): `sqrt(trace(J C J^T))` with
    `J = [-(R p)^, I]` for the mount's rotation `R`, the point `p` and the 6x6 covariance `C`
    (w rad, v m). The same at any robot pose: moving the parent frame rotates, not stretches,
    the error.

    Attributes:
        error_m: The goal on the point's RMS error, metres (> 0).
        point_m: The point in the camera frame, metres (3,).
    """

    error_m: float
    point_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        if check_goal_value(self.error_m, name="work point error (m)") is None:
            msg = "work point error (m): expected a finite number > 0, got None"
            raise InvalidInputError(msg)
        point = np.asarray(self.point_m, dtype=np.float64).reshape(-1)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            msg = (
                f"work point: expected 3 finite camera-frame coordinates (m), got {self.point_m!r}"
            )
            raise InvalidInputError(msg)
        object.__setattr__(self, "error_m", float(self.error_m))
        object.__setattr__(self, "point_m", (float(point[0]), float(point[1]), float(point[2])))

    @classmethod
    def from_dict(cls, data: Any, *, where: str) -> WorkPointGoal:
        """Read a `stop_when` block written by `as_dict`.

        Raises:
            InvalidInputError: Naming `where` when the block is not a work-point goal.
        """
        if not isinstance(data, Mapping) or data.get("rule") != WORK_POINT_RULE:
            msg = f"{where}: expected a {WORK_POINT_RULE!r} stopping rule, got {data!r:.80}"
            raise InvalidInputError(msg)
        point, error = data.get("point_m"), data.get("error_m")
        numbers = isinstance(point, list | tuple) and len(point) == 3
        numbers = numbers and all(
            isinstance(v, int | float) and not isinstance(v, bool)
            for v in point  # type: ignore[union-attr]
        )
        if not numbers:
            msg = f"{where}: point_m: expected 3 numbers (camera frame, m), got {point!r:.80}"
            raise InvalidInputError(msg)
        try:
            x, y, z = (float(v) for v in point)  # type: ignore[union-attr]
            return cls(error_m=error, point_m=(x, y, z))  # type: ignore[arg-type]  # checked
        except InvalidInputError as err:
            msg = f"{where}: {err}"
            raise InvalidInputError(msg) from None

    def as_dict(self) -> dict[str, Any]:
        """`{"rule": "work_point", "error_m": ..., "point_m": [x, y, z]}` (metres)."""
        return {"rule": WORK_POINT_RULE, "error_m": self.error_m, "point_m": list(self.point_m)}

    def _point_words(self) -> str:
        return "(" + ", ".join(f"{mm_from_m(v):.4g}" for v in self.point_m) + ") mm"

    def describe(self) -> str:
        """E.g. `error at the work point (0, 0, 400) mm in the camera frame <= 0.2 mm`."""
        return (
            f"error at the work point {self._point_words()} in the camera frame <= "
            f"{mm_from_m(self.error_m):.3g} mm"
        )

    def error(self, mount: Pose, covariance: np.ndarray) -> float:
        """The point's predicted RMS error, metres (infinity when the covariance has no value)."""
        cov = np.asarray(covariance, dtype=np.float64)
        if not np.all(np.isfinite(cov)):
            return math.inf
        p = mount.rotation @ np.asarray(self.point_m)
        skew = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        jac = np.hstack([-skew, np.eye(3)])
        return math.sqrt(max(float(np.trace(jac @ cov @ jac.T)), 0.0))

    def ratio(self, mount: Pose, covariance: np.ndarray) -> float:
        """The predicted error over the goal (the adaptive plan's objective)."""
        return self.error(mount, covariance) / self.error_m

    def error_of(self, cal: Calibration) -> float | None:
        """The point's error under a calibration's reported covariance (None: it has none).

        Infinity when the data leave a mount axis open.
        """
        if cal.covariance is None:
            return None
        rot, trans = cal.std_rotation_rad, cal.std_translation_m
        if rot is not None and trans is not None and not np.all(np.isfinite([*rot, *trans])):
            return math.inf
        return self.error(cal.mount, np.asarray(cal.covariance))


StopGoal = SigmaGoal | WorkPointGoal
"""What a capture session stops on."""


def stop_goal_from_dict(data: Any, *, where: str) -> StopGoal:
    """The goal of a stored `stop_when` block (`rule` `sigma` or `work_point`).

    Raises:
        InvalidInputError: Naming `where` when the block is neither.
    """
    if isinstance(data, Mapping) and data.get("rule") == WORK_POINT_RULE:
        return WorkPointGoal.from_dict(data, where=where)
    return SigmaGoal.from_dict(data, where=where)


def _rss(values: np.ndarray) -> float:
    return float(np.sqrt(np.sum(np.square(np.asarray(values, dtype=np.float64)))))


def _noise(cal: Calibration) -> NoiseLevels:
    from handeye.planning.nbv import DEFAULT_NOISE

    if cal.bundle is not None:
        return cal.bundle.noise
    rms = cal.reprojection_rmse_px
    if rms is None or not math.isfinite(rms) or rms <= 0:
        return DEFAULT_NOISE
    return NoiseLevels(
        pixel_noise_px=rms,
        robot_trans_noise_m=DEFAULT_NOISE.robot_trans_noise_m,
        robot_rot_noise_rad=DEFAULT_NOISE.robot_rot_noise_rad,
    )


def _flange_for_view(setup: Setup, mount: Pose, target_pose: Pose, view: Pose) -> Pose:
    """The `base_T_flange` at which the camera sees the target at `view` (`camera_T_target`)."""
    if setup is Setup.EYE_IN_HAND:
        return target_pose @ view.inverse() @ mount.inverse()
    return mount @ view @ target_pose.inverse()


def _motions(view: Pose, centre: np.ndarray) -> dict[str, list[Pose]]:
    """Views one motion away from `view`, by kind (rotations about the target centre)."""
    p = view.apply(centre[None])[0]
    around = Pose(np.eye(3), p)
    back = Pose(np.eye(3), -p)

    def turned(axis: Sequence[float], angle: float) -> Pose:
        return (
            around
            @ Pose.from_rotvec(np.asarray(axis, dtype=np.float64) * angle, np.zeros(3))
            @ back
            @ view
        )

    out = {
        "tilt-x": [turned((1, 0, 0), TILT_RAD), turned((1, 0, 0), -TILT_RAD)],
        "tilt-y": [turned((0, 1, 0), TILT_RAD), turned((0, 1, 0), -TILT_RAD)],
        "roll": [turned((0, 0, 1), ROLL_RAD), turned((0, 0, 1), -ROLL_RAD)],
    }
    for name, factor in DISTANCE_FACTORS.items():
        out[name] = [Pose(np.eye(3), (factor - 1.0) * p) @ view]
    return out


def solved_geometry(cal: Calibration, *, visibility_points: Any = None) -> Any:
    """The cell as a solve sees it (a `handeye.planning.nbv.ViewGeometry`).

    Its camera, the target's corners, the solved mount and target pose; None without a
    target or camera.
    """
    from handeye.planning.nbv import ViewGeometry

    target, camera = cal.prepared.target, cal.camera
    if target is None or camera is None:
        return None
    return ViewGeometry(
        setup=cal.setup,
        camera=camera,
        object_points=target.object_points(np.arange(target.n_corners)),
        mount=cal.mount,
        target_pose=cal.target_pose,
        visibility_points=visibility_points,
    )


def one_motion_views(cal: Calibration) -> list[tuple[str, Pose]]:
    """Flange poses one motion away from each kept frame (`_motions`), by kind.

    Tilted about the camera's x or y axis or rolled about the optical axis around the target
    centre, or closer or farther, at the solved mount and target pose; only those that keep
    the target in the image. Empty without a target or camera.
    """
    geometry = solved_geometry(cal)
    if geometry is None:
        return []
    points = geometry.object_points
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    out: list[tuple[str, Pose]] = []
    for base_T_flange in cal.prepared.base_T_flange:
        view = geometry.camera_T_target(base_T_flange)
        for kind, views in _motions(view, centre).items():
            for moved in views:
                flange = _flange_for_view(cal.setup, cal.mount, cal.target_pose, moved)
                if geometry.sees_target(flange):
                    out.append((kind, flange))
    return out


def _motion_words(kind: str, setup: Setup) -> str:
    thing = "the camera" if setup is Setup.EYE_IN_HAND else "the target"
    tilt, roll = round(math.degrees(TILT_RAD)), round(math.degrees(ROLL_RAD))
    return {
        "tilt-x": f"views tilted about {tilt} deg about the camera's x axis, around the target",
        "tilt-y": f"views tilted about {tilt} deg about the camera's y axis, around the target",
        "roll": f"views rolled about {roll} deg about the optical axis",
        "closer": f"views with {thing} about 20 % closer",
        "farther": f"views with {thing} about 25 % farther",
    }[kind]


def _axis_phrase(
    quantity: str,
    sigma: np.ndarray,
    goal: float,
    ratio: float,
    shown: Callable[[float], float],
    label: str,
    preposition: str,
) -> str:
    """E.g. `translation 0.2 mm (goal 0.1, 2x), mostly along z (0.18 mm)`.

    `sigma` holds the per-axis 1-sigmas and `goal` the goal in SI units; `shown` converts
    them for printing in `label` units.
    """
    k = int(np.argmax(sigma))
    return (
        f"{quantity} {shown(_rss(sigma)):.3g} {label} (goal "
        f"{shown(goal):.3g}, {ratio:.2g}x), mostly {preposition} "
        f"{AXES[k]} ({shown(float(sigma[k])):.3g} {label})"
    )


def _axis_words(goal: SigmaGoal, ratios: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> str:
    out = []
    if goal.translation_m is not None and ratios[1] > 1.0:
        out.append(
            _axis_phrase(
                "translation", trans, goal.translation_m, ratios[1], mm_from_m, "mm", "along"
            )
        )
    if goal.rotation_rad is not None and ratios[0] > 1.0:
        out.append(
            _axis_phrase(
                "rotation", rot, goal.rotation_rad, ratios[0], deg_from_rad, "deg", "about"
            )
        )
    return "; ".join(out)


def _views_to_goal(worst: Callable[[np.ndarray], float], pool: list[np.ndarray]) -> int | None:
    """Views greedily taken from `pool` (each at most once) until `worst` <= 1; None: never."""
    chosen = np.zeros((12, 12))
    left = list(pool)
    for n in range(1, min(MAX_ADVISED_POSES, len(left)) + 1):
        values = [worst(chosen + extra) for extra in left]
        k = int(np.argmin(values))
        chosen = chosen + left.pop(k)
        if values[k] <= 1.0:
            return n
    return None


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionAdvice:
    """The motion whose next view the prediction favours for an unmet goal.

    Attributes:
        kind: `tilt-x`, `tilt-y`, `roll`, `closer` or `farther`.
        words: The motion in plain words.
        base_T_flange: The best such view's flange pose (one motion away from a kept frame).
        worst_ratio: The larger of the translation and rotation 1-sigma over its goal, now.
        predicted_ratio: The same predicted after that one view.
        scale: Largest ratio of reported to predicted 1-sigma over the axes (what the fit
            estimates besides the mount, e.g. kinematic corrections, makes it exceed 1).
        n_more: Views of these kinds (each at most once, greedily) predicted to reach the
            goal; None when all of them (`n_candidates`, at most `MAX_ADVISED_POSES`) fall
            short, or when not predicted (`scale` above `MAX_PREDICTION_SCALE`).
        n_candidates: The views one motion away from the kept frames that keep the target
            in the image.
    """

    kind: str
    words: str
    base_T_flange: Pose
    worst_ratio: float
    predicted_ratio: float
    scale: float
    n_more: int | None
    n_candidates: int


def advise(cal: Calibration, goal: SigmaGoal) -> MotionAdvice | None:
    """Predict which one motion away from the kept frames most reduces the 1-sigma's excess.

    The prediction is the estimator's Fisher information (`handeye.planning.nbv`) at the
    solved mount and target pose with the fitted noise levels, per axis scaled by the ratio
    of the reported to the predicted 1-sigma of the kept frames.

    Returns:
        None when the goal is met, the solver reports no 1-sigma, the frames are tracked
        poses only, or no moved view keeps the target in the image.
    """
    from handeye.planning.nbv import mount_covariance, view_information

    rot, trans = cal.std_rotation_rad, cal.std_translation_m
    geometry = solved_geometry(cal)
    if rot is None or trans is None or geometry is None:
        return None
    now = float(np.nanmax(goal.ratios(rot, trans)))
    if now <= 1.0 or not math.isfinite(now):
        return None
    noise = _noise(cal)
    frames = cal.prepared.base_T_flange
    info = sum(
        (view_information(geometry, b, noise=noise) for b in frames), start=np.zeros((12, 12))
    )
    predicted = np.sqrt(np.diag(mount_covariance(info)))
    reported = np.concatenate([rot, trans])
    scale = np.where(predicted > 0, reported / np.maximum(predicted, 1e-300), 1.0)

    def worst(extra: np.ndarray) -> float:
        sigma = scale * np.sqrt(np.diag(mount_covariance(info + extra)))
        return float(np.nanmax(goal.ratios(sigma[:3], sigma[3:])))

    best: tuple[float, str, Pose] | None = None
    pool: list[np.ndarray] = []
    for kind, flange in one_motion_views(cal):
        extra = view_information(geometry, flange, noise=noise)
        pool.append(extra)
        value = worst(extra)
        if best is None or value < best[0]:
            best = (value, kind, flange)
    if best is None:
        return None
    largest = float(np.max(scale))
    n_more = None if largest > MAX_PREDICTION_SCALE else _views_to_goal(worst, pool)
    return MotionAdvice(
        kind=best[1],
        words=_motion_words(best[1], cal.setup),
        base_T_flange=best[2],
        worst_ratio=now,
        predicted_ratio=best[0],
        scale=largest,
        n_more=n_more,
        n_candidates=len(pool),
    )


def goal_advice(cal: Calibration, goal: SigmaGoal) -> tuple[str, ...]:
    """Lines for a session that ended above its goal: how far, and which motion helps most.

    Returns:
        Empty when the goal is met; else the unmet axes with their ratio to the goal and,
        when the target's corners and the camera are known, the motion `advise` favours and
        how many such views the goal needs (reachability is the arm's to decide).
    """
    rot, trans = cal.std_rotation_rad, cal.std_translation_m
    if rot is None or trans is None:
        return (f"the {cal.solver.value} solver reports no 1-sigma to compare with the goal",)
    ratios = goal.ratios(rot, trans)
    if bool(np.nanmax(ratios) <= 1.0):
        return ()
    if bool(np.any(np.isinf(ratios))):
        open_ = cal.unobservable
        lines = [
            f"goal not reachable with these motions ({goal.describe()}): the data leave "
            f"{', '.join(u.parameter for u in open_) or 'a mount parameter'} open"
        ]
        return (*lines, *(f"fix: {u.fix}" for u in open_))
    lines = [f"goal not reached ({goal.describe()}): {_axis_words(goal, ratios, rot, trans)}"]
    if cal.prepared.target is None or cal.camera is None:
        return (*lines, "tracked poses only: add poses that rotate about the dominant axis")
    advice = advise(cal, goal)
    if advice is None:
        return (*lines, "no view one motion away from the kept ones keeps the target in the image")
    if advice.scale > MAX_PREDICTION_SCALE:
        count = (
            f"how many views is not predicted: the reported 1-sigma is up to "
            f"{advice.scale:.2g}x what pixel and robot noise alone predict (what the fit "
            "estimates besides the mount, such as the arm's kinematic corrections, shares the "
            "data), so varied poses help more than any one kind"
        )
    elif advice.n_more is None:
        tried = min(advice.n_candidates, MAX_ADVISED_POSES)
        count = (
            f"even all {tried} views one motion away from the kept ones are predicted to fall "
            "short, so poses farther from them are needed"
        )
    else:
        plural = "s" if advice.n_more != 1 else ""
        count = f"about {advice.n_more} more view{plural} of these kinds predicted to reach it"
    lines.append(
        f"most help: {advice.words} (one such view: {advice.worst_ratio:.2g}x -> "
        f"{advice.predicted_ratio:.2g}x the goal); {count}, where the arm reaches them"
    )
    return tuple(lines)


__all__ = [
    "WORK_POINT_RULE",
    "MotionAdvice",
    "SigmaGoal",
    "StopGoal",
    "WorkPointGoal",
    "advise",
    "check_goal_value",
    "goal_advice",
    "one_motion_views",
    "solved_geometry",
    "stop_goal_from_dict",
]
