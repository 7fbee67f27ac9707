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

from collections.abc import Callable
from dataclasses import replace

from handeye.calibration.assess import assess
from handeye.calibration.doctor import Level, examine
from handeye.calibration.fit import fit_prepared
from handeye.calibration.options import DEFAULT_OPTIONS, CalibrationOptions
from handeye.calibration.prepare import (
    PreparedFrames,
    prepare_dataset,
    prepared_at_time_offset,
    with_offset_covariance,
)
from handeye.calibration.result import Calibration
from handeye.data import Dataset
from handeye.data.priors import merge_priors
from handeye.errors import HandEyeError, InputMistakeError

Progress = Callable[[int, int], None]


def calibrate_prepared(
    prepared: PreparedFrames, options: CalibrationOptions = DEFAULT_OPTIONS
) -> Calibration:
    """Examine prepared frames for input mistakes, solve them and assess the result.

    Raises:
        InputMistakeError: If the solve fails on data the doctor FAILs (the findings say why).
        NotEnoughFramesError: With fewer than 3 usable frames.
        DegenerateMotionError: If the motions do not constrain the mount.
        SolverError: If no method produces a result.
    """
    examination = examine(prepared)
    try:
        fit = fit_prepared(examination.prepared, options)
    except HandEyeError as err:
        if examination.level is not Level.FAIL:
            raise
        first = next(f for f in examination.findings if f.level is Level.FAIL)
        msg = f"{first.message}; fix: {first.fix} (the solve failed too: {err})"
        raise InputMistakeError(msg, findings=examination.findings) from err
    return assess(examination.prepared, fit, examination)


def calibrate_dataset(
    dataset: Dataset,
    options: CalibrationOptions = DEFAULT_OPTIONS,
    *,
    progress: Progress | None = None,
) -> Calibration:
    """Calibrate a data set: detect, calibrate intrinsics if needed, solve, assess.

    Args:
        dataset: The data set (images resolved against its folder).
        options: Solver, method, bundle options, detection threads. The data set's priors
            are added to the bundle's (`with_dataset_priors`).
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
    prepared, offset = prepared_at_time_offset(dataset, prepared)
    cal = calibrate_prepared(prepared, with_dataset_priors(options, dataset))
    if offset is None:
        return cal
    covariance = with_offset_covariance(cal.covariance, offset)
    return replace(cal, time_offset=offset, covariance=covariance)


def with_dataset_priors(options: CalibrationOptions, dataset: Dataset) -> CalibrationOptions:
    """The options with the data set's priors added; the options' own win on the same name."""
    if not dataset.priors:
        return options
    priors = merge_priors(dataset.priors, options.bundle.priors)
    return replace(options, bundle=replace(options.bundle, priors=priors))


__all__ = ["calibrate_dataset", "calibrate_prepared", "with_dataset_priors"]
