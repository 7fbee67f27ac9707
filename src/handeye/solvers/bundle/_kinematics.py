"""Kinematic calibration inside the bundle: which DH corrections to estimate, by held-out frames.

With joint positions and the arm's model (`ModelData.kin`), the measured flange pose of frame
i becomes `FK(q_i; nominal + delta) T_i` (`._model.measured`) and the corrections `delta`
join the global parameters with a weak zero-mean prior (`._lm.global_prior`). Candidate sets
(`handeye.kinematics.corrections.KinematicSet`): none, the joint zeros, every DH entry; each
restricted to the entries the frames identify (`identifiable`: the first link's pre-joint and
the last link's post-joint entries trade exactly against the target pose and the mount, and
parallel axes against each other).

Choice (`choose_kinematics`, right after the robust start, so that the outlier tests and the
noise levels already see the calibrated arm): every candidate is fitted on all frames with its
own variance components, then scored by the internal K-fold cross-validation of
`._selection.cv_scores` (held-out corners predicted through the joints and the corrected
model). A set qualifies when it predicts clearly better than the nominal kinematics, by
`SELECTION_MIN_GAIN` of the mean squared error and either `SELECTION_Z` standard errors of the
paired per-frame differences or a sign statistic above `SELECTION_Z` (most frames better: one
frame far off in every model inflates the standard error, and leaving a real kinematic error
unmodelled gives an error bar several times too small), or a gain of `STRONG_GAIN` alone;
of the qualified sets the one that predicts held-out corners best is chosen (a smaller one
within a margin of it had been preferred: on UR10e eye-to-hand cells at 0.2 px the joint zeros
then stood for a DH error and left the mount 5 of its sigma off). Random robot noise leaves the corrections at zero
and gives no gain; a kinematic error of 0.1 mm / 0.01 deg per entry gives 15-95 %.

A smaller set than the whole DH table is then tested against it (`_hausman`): if the smaller
model were right, both mounts would estimate the same mount and their difference would have
the covariance of the larger minus that of the smaller (Hausman's specification test). A
difference beyond `HAUSMAN_ALPHA` rejects the smaller model and the DH table is estimated: at
0.2 px a DH error of 0.2 mm / 0.02 deg per entry often fails the held-out tests while the joint
zeros alone put the mount 4-5 sigma off.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
from scipy.stats import chi2

from handeye._types import FloatArray
from handeye.choices import KinematicsMode
from handeye.errors import SolverError
from handeye.kinematics.corrections import KinematicSet, candidate_parameters, identifiable
from handeye.solvers.bundle._lm import covariance_blocks
from handeye.solvers.bundle._noise import NoiseFit, iterate_variance_components, linearize_fit
from handeye.solvers.bundle._problem import Progress
from handeye.solvers.bundle._selection import (
    MIN_CV_FRAMES,
    SELECTION_MIN_GAIN,
    SELECTION_Z,
    cv_scores,
    fold_assignment,
)
from handeye.solvers.bundle._so3 import so3_log
from handeye.solvers.bundle._types import KinematicCandidate, KinematicSelection

logger = logging.getLogger(__name__)

STRONG_GAIN = 0.25
"""A set whose held-out MSE gain reaches this qualifies without the significance tests. On 16
simulated cells without kinematic error (UR5e eye-in-hand, Panda eye-to-hand, 20 poses) the
largest gain of any set was 6 % and the DH set's was always negative; with the default DH
error, gains of 50-90 % failed both tests on a few seeds (the per-frame differences are
heavy-tailed), and nominal kinematics then reported a 1-sigma 4-12x too small."""

HAUSMAN_ALPHA = 0.05
"""Significance level of the test of a smaller kinematic set's mount against the DH table's
(`_hausman`); a smaller set is rejected at most this often when it is the right one."""

MIN_REDUNDANCY_PER_PARAMETER = 2.0
"""A set is tried only with at least this many robot-pose constraints (6 per frame, less the
mount's and the target's 12) per kinematic entry."""


def _fitted(fit: NoiseFit, free: tuple[int, ...], progress: Progress) -> NoiseFit:
    """A candidate's fit on the current frames from the current fit, its noise levels re-estimated."""
    options = progress.problem.options
    start = dataclasses.replace(fit, state=fit.state.with_kinematics(free))
    return iterate_variance_components(
        start,
        robust=True,
        max_vce=options.max_vce_iterations,
        max_iterations=options.max_iterations,
    )


def _candidate_sets(progress: Progress) -> list[tuple[KinematicSet, tuple[int, ...]]]:
    data = progress.fit.data
    kin = data.kin
    if kin is None:
        return []
    requested = progress.problem.options.kinematics
    kinds = (
        [KinematicSet.JOINT_OFFSETS, KinematicSet.DH]
        if requested is KinematicsMode.AUTO
        else [KinematicSet(requested.value)]
    )
    budget = (6 * data.n_frames - 12) / MIN_REDUNDANCY_PER_PARAMETER
    out: list[tuple[KinematicSet, tuple[int, ...]]] = []
    for kind in kinds:
        if kind is KinematicSet.NONE:
            continue
        free = identifiable(kin.arm, list(kin.joints), candidate_parameters(kind, kin.arm.n_joints))
        if not free or (out and free == out[-1][1]):
            continue
        if requested is KinematicsMode.AUTO and len(free) > budget:
            logger.info(
                "kinematics: %s (%d entries) not tried with %d frames",
                kind.value,
                len(free),
                data.n_frames,
            )
            continue
        out.append((kind, free))
    return out


def _paired(mse: FloatArray, base: FloatArray) -> tuple[float, float, float]:
    """Mean and standard error of the per-frame MSE difference `mse - base`, and the sign z.

    The sign statistic `(better - worse) / sqrt(n)` counts the frames the candidate predicts
    better; it does not let one frame far off in both models (a candidate outlier) hide a gain
    every other frame shows, as it does to the standard error.
    """
    diff = mse - base
    se = float(np.std(diff, ddof=1) / math.sqrt(len(diff))) if len(diff) > 1 else 0.0
    sign = (int(np.sum(diff < 0.0)) - int(np.sum(diff > 0.0))) / math.sqrt(max(len(diff), 1))
    return float(np.mean(diff)), se, sign


def _mount_covariance(fit: NoiseFit) -> FloatArray:
    _, _, neq = linearize_fit(fit)
    s_inv, _, _ = covariance_blocks(neq)
    return np.asarray(s_inv[:6, :6])


def _hausman(small: NoiseFit, large: NoiseFit) -> tuple[float, int]:
    """Hausman's statistic of the smaller model's mount against the larger's, and its dof.

    `d = mount_small - mount_large` (rotation left-perturbed, translation added, as the bundle
    steps); `H = d' (C_large - C_small)^+ d` over the directions where the larger model is the
    less precise (where the noise models make it the more precise, the difference says
    nothing). Under the smaller model H is chi-square with that many degrees of freedom.
    """
    d = np.concatenate(
        [so3_log(small.state.x_R @ large.state.x_R.T), small.state.x_t - large.state.x_t]
    )
    diff = _mount_covariance(large) - _mount_covariance(small)
    values, vectors = np.linalg.eigh(0.5 * (diff + diff.T))
    keep = values > 1e-9 * float(np.max(np.abs(values)))
    if not np.any(keep):
        return 0.0, 0
    projected = vectors[:, keep].T @ d
    return float(np.sum(projected**2 / values[keep])), int(np.sum(keep))


def _tested_against_dh(
    chosen: KinematicSet,
    current: NoiseFit,
    large: tuple[KinematicSet, NoiseFit] | None,
    reason: str,
) -> tuple[KinematicSet, NoiseFit, str]:
    """The choice, or the DH table when the chosen smaller set's mount fails `_hausman`."""
    if large is None or chosen is large[0]:
        return chosen, current, reason
    kind, fit = large
    try:
        statistic, dof = _hausman(current, fit)
    except SolverError:
        return chosen, current, reason
    if dof == 0:
        return chosen, current, reason
    p_value = float(chi2.sf(statistic, dof))
    if p_value >= HAUSMAN_ALPHA:
        return chosen, current, reason
    why = (
        f"{kind.value}: {chosen.value}'s mount differs from the DH table's by more than their "
        f"error bars allow (Hausman p = {p_value:.2g}), a kinematic error it does not model"
    )
    return kind, fit, why


def choose_kinematics(progress: Progress) -> Progress:
    """Estimate the kinematic corrections the held-out frames support (module docstring)."""
    sets = _candidate_sets(progress)
    if not sets:
        return progress
    fit = progress.fit
    pix = fit.data.pixel_frames
    requested = progress.problem.options.kinematics
    auto = requested is KinematicsMode.AUTO
    if not auto or len(pix) < MIN_CV_FRAMES:
        kind, free = sets[0] if auto else sets[-1]
        chosen_fit = _fitted(fit, free, progress)
        why = (
            f"{kind.value} requested"
            if not auto
            else f"too few corner frames to cross-validate ({len(pix)} < {MIN_CV_FRAMES})"
        )
        selection = KinematicSelection(
            chosen=kind,
            candidates=(
                KinematicCandidate(
                    kind=kind, parameters=free, heldout_rmse_px=float("nan"), gain=0.0
                ),
            ),
            folds=0,
            reason=why,
        )
        return dataclasses.replace(progress, fit=chosen_fit, kinematics=selection)
    fold_of, folds = fold_assignment(fit.data, progress.problem.options.cv_folds)
    base_fit = _fitted(fit, (), progress)
    base_mse = cv_scores(base_fit, fold_of, folds)[pix]
    base = float(np.mean(base_mse))
    candidates = [
        KinematicCandidate(
            kind=KinematicSet.NONE,
            parameters=(),
            heldout_rmse_px=math.sqrt(base),
            gain=0.0,
        )
    ]
    fits: list[tuple[NoiseFit, float]] = []  # (fit, held-out MSE) of the qualified sets
    spent = base_fit.iterations - fit.iterations
    largest: tuple[KinematicSet, NoiseFit] | None = None
    for kind, free in sets:
        try:
            trial = _fitted(fit, free, progress)
            mse = cv_scores(trial, fold_of, folds)[pix]
        except SolverError as err:
            logger.info("kinematics: %s failed: %s", kind.value, err)
            continue
        if kind is KinematicSet.DH:
            largest = (kind, trial)
        spent += trial.iterations - fit.iterations
        diff, se, sign = _paired(mse, base_mse)
        gain = -diff / base if base > 0.0 else 0.0
        candidates.append(
            KinematicCandidate(
                kind=kind,
                parameters=free,
                heldout_rmse_px=float(np.sqrt(np.mean(mse))),
                gain=gain,
            )
        )
        significant = -diff > SELECTION_Z * se or sign > SELECTION_Z
        if gain >= STRONG_GAIN or (gain >= SELECTION_MIN_GAIN and significant):
            fits.append((trial, float(np.mean(mse))))
    chosen, current = KinematicSet.NONE, base_fit
    reason = "no kinematic correction predicts held-out corners clearly better"
    if fits:
        # The qualified set that predicts held-out corners best: a smaller set that predicts
        # worse leaves part of a real kinematic error unmodelled, and its error bar too small.
        pick = min(range(len(fits)), key=lambda i: fits[i][1])
        current = fits[pick][0]
        entry = next(c for c in candidates if c.parameters == current.state.kin_free)
        chosen = entry.kind
        reason = (
            f"{chosen.value} ({len(entry.parameters)} entries) predicts held-out corners "
            f"{100 * entry.gain:.0f} % better (MSE) than the nominal kinematics"
        )
    chosen, current, reason = _tested_against_dh(chosen, current, largest, reason)
    logger.info("kinematics: %s (%s)", chosen.value, reason)
    selection = KinematicSelection(
        chosen=chosen, candidates=tuple(candidates), folds=folds, reason=reason
    )
    current = dataclasses.replace(current, iterations=fit.iterations + spent)
    return dataclasses.replace(progress, fit=current, kinematics=selection)


def rechoose_kinematics(progress: Progress) -> tuple[Progress, bool]:
    """Choose the kinematic set again when outlier frames were rejected since the first choice.

    The first choice ran on every frame: one frame whose robot reading belongs to another
    instant than its image can make every set predict held-out frames alike, so that the nominal
    kinematics stay (on simulated UR5e cells, a frame 0.002 rad off in its joints did on three
    of four seeds, leaving the mount 0.14-0.57 mm off against 0.06-0.11 mm when calibrated).

    Returns:
        (the progress, whether the choice ran again).
    """
    if progress.kinematics is None or not progress.rejected:
        return progress, False
    return choose_kinematics(progress), True


__all__ = ["MIN_REDUNDANCY_PER_PARAMETER", "choose_kinematics", "rechoose_kinematics"]
