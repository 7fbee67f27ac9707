"""The one library call every front end makes: `calibrate_dataset(dataset, options)`.

Stages, each a function of the previous stage's frozen value:

    prepare  (`handeye.calibration.prepare`: detect, intrinsics, PnP)       ->  PreparedFrames
    examine  (`handeye.calibration.doctor`: the user's mistakes)  ->  Examination
    fit      (`handeye.calibration.fit`: closed forms, solver)     ->  Fit
    assess   (`handeye.calibration.result`: quality, verdict)      ->  Calibration

The CLI (`solve`, `calibrate`, `demo`, `report`), the Viam services, ROS and the Python facade
all come through here; cross-validation (`handeye.validation.crossval`) fits its folds with `fit_prepared`
on the same options.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from handeye.calibration.assess import UNEXPLAINED_FIX, assess
from handeye.calibration.doctor import Code, Finding, Level, examine
from handeye.calibration.fit import fit_joints, fit_prepared
from handeye.calibration.options import DEFAULT_OPTIONS, CalibrationOptions
from handeye.calibration.prepare import PreparedFrames, prepare_dataset
from handeye.calibration.result import Calibration
from handeye.data import Dataset
from handeye.errors import DegenerateMotionError, HandEyeError, InputMistakeError, SolverError

Progress = Callable[[int, int], None]


def calibrate_prepared(
    prepared: PreparedFrames, options: CalibrationOptions = DEFAULT_OPTIONS
) -> Calibration:
    """Examine prepared frames for input mistakes, solve them and assess the result.

    The frames carry the data set's priors and stream alignment (`prepare_dataset`); the fit
    adds the priors to the options' (`handeye.calibration.fit.fit_options`) and the result's
    covariance includes the clock offset's uncertainty.

    Raises:
        InputMistakeError: If the solve fails on data the doctor FAILs (the findings say why),
            or fails numerically on data no test flagged (`unexplained_fit`).
        NotEnoughFramesError: With fewer than 3 usable frames.
        DegenerateMotionError: If the motions do not constrain the mount.
        SolverError: If no method produces a result.
    """
    examination = examine(prepared)
    try:
        fit = fit_prepared(examination.prepared, options)
    except HandEyeError as err:
        if examination.level is Level.FAIL:
            first = next(f for f in examination.findings if f.level is Level.FAIL)
            msg = f"{first.message}; fix: {first.fix} (the solve failed too: {err})"
            raise InputMistakeError(msg, findings=examination.findings) from err
        if not isinstance(err, SolverError) or isinstance(err, DegenerateMotionError):
            raise  # too few frames or too little motion: its own message says what to add
        # A numerical failure on data no test flagged is a finding, not a crash.
        finding = Finding(
            code=Code.UNEXPLAINED_FIT,
            level=Level.FAIL,
            message=(
                f"the solve failed on these data ({' '.join(str(err).split())}): they fit no "
                "hand-eye chain and no test named why (or handeye has a bug: report it with the "
                "data set)"
            ),
            fix=UNEXPLAINED_FIX,
        )
        msg = f"{finding.message}; fix: {finding.fix}"
        raise InputMistakeError(msg, findings=(*examination.findings, finding)) from err
    prepared = examination.prepared
    if fit.joint_branch is not None:  # the branch the fit chose is the frames' joints from here
        prepared = dataclasses.replace(prepared, joints_rad=fit_joints(fit, prepared))
        examination = dataclasses.replace(examination, prepared=prepared)
    return assess(prepared, fit, examination)


def calibrate_dataset(
    dataset: Dataset,
    options: CalibrationOptions = DEFAULT_OPTIONS,
    *,
    progress: Progress | None = None,
) -> Calibration:
    """Calibrate a data set: `calibrate_prepared(prepare_dataset(dataset), options)`.

    Args:
        dataset: The data set (images resolved against its folder).
        options: Solver, method, bundle options, detection threads. The data set's priors
            are added to the bundle's; the options' own win on the same parameter.
        progress: Called with (done, total) while images are detected.

    With a data set `robot_stream` asking for it, the camera-minus-robot clock offset is
    estimated first (`handeye.solvers.time_offset`); the result's `time_offset` holds it and
    its covariance includes the offset's uncertainty.

    Raises:
        InvalidInputError: Unusable input, or too few usable frames.
        DegenerateMotionError: If the motions do not constrain the mount.
        SolverError: If no method produces a result.
    """
    prepared = prepare_dataset(dataset, workers=options.workers, progress=progress)
    return calibrate_prepared(prepared, options)


__all__ = ["calibrate_dataset", "calibrate_prepared"]
