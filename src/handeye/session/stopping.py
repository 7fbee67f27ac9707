"""Knowing when to stop: capture until the mount's 1-sigma reaches a goal.

`SigmaStopRule` is the capture engine's stopping rule (`handeye.session.goal.StopRule`) for
`--until-sigma-mm` / `--until-sigma-deg` (the same flags on the ROS capture node
`handeye-ros2-capture`, the Viam attribute `stop_when`). After every kept frame it solves the
session folder the way the front end will solve it at the end (`calibrate_dataset` with the same
options), so the 1-sigma it judges is the one the result reports. The goal
(`handeye.planning.advice.SigmaGoal`) is reached when the verdict's 1-sigma is at or below it
and the verdict is GOOD: a CHECK means the solve itself doubts its answer (docs/estimator.md
has the measurements behind this). Because the front end reuses the solve that met the goal
(`SigmaStopRule.calibration_for`), a session never stops above the requested 1-sigma; when it
ends above it, `goal_report` carries `handeye.planning.advice.goal_advice`.

It lives in the capture layer, above the calibration it calls; the engine itself knows only
the protocol.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from handeye.calibration.doctor import Level
from handeye.calibration.options import DEFAULT_OPTIONS, CalibrationOptions
from handeye.calibration.result import Calibration
from handeye.calibration.run import calibrate_dataset
from handeye.choices import Solver
from handeye.errors import HandEyeError, InvalidInputError
from handeye.planning.advice import SigmaGoal, StopGoal, WorkPointGoal, goal_advice
from handeye.session.goal import GoalCheck

logger = logging.getLogger(__name__)

MIN_GOAL_FRAMES = 5
"""Frames before the rule first solves: fewer give a noise estimate too rough to stop on."""


def _finite_or_none(value: Any) -> float | None:
    number = float(value)
    return number if math.isfinite(number) else None


def work_point_check(cal: Calibration, goal: WorkPointGoal, n_frames: int) -> GoalCheck:
    """Judge a calibration against a work-point goal (the point's error at or below it, GOOD)."""
    error = goal.error_of(cal)
    if error is None:
        return GoalCheck(
            n_frames=n_frames,
            reached=False,
            summary=f"after {n_frames} frames: the {cal.solver.value} solver reports no 1-sigma",
        )
    met = error <= goal.error_m
    reached = met and cal.level is Level.GOOD
    if reached:
        state = "goal reached"
    elif met:
        state = f"not yet (the verdict is {cal.level.value}, not GOOD)"
    elif not math.isfinite(error):
        state = "not reachable: the data leave a mount parameter open (see unobservable)"
    else:
        state = "not yet"
    shown = f"{error * 1e3:.3g} mm" if math.isfinite(error) else "open"
    return GoalCheck(
        n_frames=n_frames,
        reached=reached,
        summary=(
            f"after {n_frames} frames: work-point error {shown} "
            f"(goal {goal.error_m * 1e3:.3g}): {state}"
        ),
        values={"work_point_error_m": _finite_or_none(error), "level": cal.level.value},
    )


def goal_check(cal: Calibration, goal: StopGoal, n_frames: int) -> GoalCheck:
    """Judge a calibration against either kind of goal."""
    if isinstance(goal, WorkPointGoal):
        return work_point_check(cal, goal, n_frames)
    return sigma_check(cal, goal, n_frames)


PRIOR_LIMITED = 0.9
"""The size's uncertainty at this fraction of its tolerance or more: the data hold under a
quarter of the information about it that the tolerance does (0.9^-2 - 1 = 0.23)."""


def _below_shared(cal: Calibration, goal: SigmaGoal) -> bool:
    """Whether the goal is below the frames' shared 1-sigma, the size known only to its tolerance.

    The data then barely measure the target's size, and more frames of the same kind do not.
    Where the robot's motion measures the size, more frames shrink the shared part too.
    """
    bundle = cal.bundle
    scale = None if bundle is None else bundle.target_scale
    if bundle is None or scale is None or scale.used_std < PRIOR_LIMITED * scale.prior_std:
        return False
    shared = np.sqrt(np.maximum(np.diag(np.asarray(bundle.shared_covariance)), 0.0))
    return bool(np.nanmax(goal.ratios(shared[:3], shared[3:])) > 1.0)


def sigma_check(cal: Calibration, goal: SigmaGoal, n_frames: int) -> GoalCheck:
    """Judge a calibration against the goal (the verdict's 1-sigma at or below it, GOOD)."""
    rot, trans = cal.std_rotation_rad, cal.std_translation_m
    if rot is None or trans is None:
        return GoalCheck(
            n_frames=n_frames,
            reached=False,
            summary=f"after {n_frames} frames: the {cal.solver.value} solver reports no 1-sigma",
        )
    ratios = goal.ratios(rot, trans)
    met = bool(np.nanmax(ratios) <= 1.0)
    good = cal.level is Level.GOOD
    reached = met and good
    if reached:
        state = "goal reached"
    elif met:
        state = f"not yet (the verdict is {cal.level.value}, not GOOD)"
    elif bool(np.any(np.isinf(ratios))):
        state = "not reachable: the data leave a mount parameter open (see unobservable)"
    elif _below_shared(cal, goal):
        state = (
            "not reachable while the target's size is known only to its tolerance (what every "
            "frame shares is above the goal): measure the target (--target-scale-pct) or add "
            "poses that move the camera further"
        )
    else:
        state = "not yet"
    return GoalCheck(
        n_frames=n_frames,
        reached=reached,
        summary=f"after {n_frames} frames: 1-sigma {goal.words(rot, trans)}: {state}",
        values={  # null for an axis the data leave open (session.json holds finite numbers)
            "translation_sigma_m": [_finite_or_none(v) for v in trans],
            "rotation_sigma_rad": [_finite_or_none(v) for v in rot],
            "level": cal.level.value,
        },
    )


class SigmaStopRule:
    """Stop capturing once the solve of the frames kept so far meets a goal.

    The goal is a `SigmaGoal` (the mount's 1-sigma) or a `WorkPointGoal` (the predicted
    error of a camera-frame point).

    Implements `handeye.session.goal.StopRule`. Keeps the last solve so that the front end
    reports exactly the calibration the rule judged (`calibration_for`).

    Args:
        goal: The requested 1-sigma, or the work point's error.
        options: The options the session will be solved with at the end.
        min_frames: Frames before the first solve.

    Raises:
        InvalidInputError: If the solver reports no 1-sigma (the closed forms).
    """

    __slots__ = ("_last", "goal", "min_frames", "options")

    def __init__(
        self,
        goal: StopGoal,
        options: CalibrationOptions = DEFAULT_OPTIONS,
        *,
        min_frames: int = MIN_GOAL_FRAMES,
        where: str = "--until-sigma",
    ) -> None:
        if options.solver is not Solver.BUNDLE:
            msg = (
                f"{where}: expected a solver that reports a 1-sigma (bundle), got "
                f"{options.solver.value}"
            )
            raise InvalidInputError(msg)
        self.goal = goal
        self.options = options
        self.min_frames = max(int(min_frames), 3)
        self._last: tuple[Path, int, Calibration] | None = None

    def as_dict(self) -> dict[str, Any]:
        """The `stop_when` block of `session.json`: the goal and a key of the solve options.

        A stored answer is only reused for the same goal and options (`options_key`: a digest
        of the options' repr; other options may judge the same frames otherwise).
        """
        import hashlib

        key = hashlib.sha256(repr(self.options).encode()).hexdigest()[:16]
        return {**self.goal.as_dict(), "options_key": key}

    def check(self, folder: Path) -> GoalCheck:
        """Solve the session folder as it is now and judge it against the goal."""
        from handeye.data import load_dataset

        dataset = load_dataset(folder)
        n = len(dataset.frames)
        try:
            cal = calibrate_dataset(dataset, self.options)
        except (HandEyeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
            # a solve that fails now (too few or degenerate frames) is no reason to stop the
            # capture; the final solve reports it
            logger.info("stopping rule: no solve of %d frames: %s", n, err)
            self._last = None
            text = " ".join(str(err).split())
            return GoalCheck(
                n_frames=n, reached=False, summary=f"after {n} frames: no solve yet ({text:.160})"
            )
        self._last = (Path(folder).resolve(), n, cal)
        return goal_check(cal, self.goal, n)

    def latest(self) -> Calibration | None:
        """The last solve (None: none yet, or the last one failed)."""
        return None if self._last is None else self._last[2]

    def latest_for(self, folder: Path) -> Calibration | None:
        """The solve of the frames in `folder` now: the last one, else solved here.

        The adaptive plan's input. A resumed session whose stored answer was still fresh has
        not solved yet; this solves it (None: fewer than `min_frames` frames, or no solve).
        """
        from handeye.data import DATASET_FILE, load_dataset

        folder = Path(folder)
        if not (folder / DATASET_FILE).is_file():
            return None
        n = len(load_dataset(folder).frames)
        if n < self.min_frames:
            return None
        cal = self.calibration_for(folder, n)
        if cal is None:
            self.check(folder)
            cal = self.calibration_for(folder, n)
        return cal

    def calibration_for(self, folder: Path, n_frames: int) -> Calibration | None:
        """The last solve when it was of this folder with this many frames, else None."""
        if self._last is None:
            return None
        path, n, cal = self._last
        return cal if path == Path(folder).resolve() and n == n_frames else None


# ---- advice --------------------------------------------------------------------------------


def goal_report(
    goal: StopGoal, check: GoalCheck | None, cal: Calibration, n_frames: int
) -> dict[str, Any]:
    """The `goal` block of a capture's result: the goal, whether it was reached, the advice.

    Args:
        goal: The goal the session ran with.
        check: The rule's last answer (None: never asked, too few frames).
        cal: The calibration of the session's frames.
        n_frames: Frames the session kept.
    """
    # Judged again on the calibration reported (a resumed session may solve with other options).
    reached = (
        check is not None
        and check.reached
        and check.n_frames == n_frames
        and goal_check(cal, goal, n_frames).reached
    )
    if reached:
        advice: list[str] = []
    elif isinstance(goal, WorkPointGoal):
        advice = [
            f"goal not reached ({goal.describe()}): {goal_check(cal, goal, n_frames).summary}"
        ]
    else:
        advice = list(goal_advice(cal, goal))
    return {**goal.as_dict(), "reached": reached, "n_frames": n_frames, "advice": advice}


__all__ = [
    "MIN_GOAL_FRAMES",
    "SigmaStopRule",
    "goal_check",
    "goal_report",
    "sigma_check",
    "work_point_check",
]
