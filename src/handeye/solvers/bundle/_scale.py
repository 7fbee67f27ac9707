"""The camera's and the target's share of the error bar: given intrinsics and the target's size.

Both are held at their given values by the fit; both are known only so well:

- **Intrinsics** calibrated from images (`BundleOptions.intrinsics_covariance`, the image-only
  calibration's full covariance) move the mount by `G dtheta` when they are off by `dtheta`,
  `G = -S_aa^-1 S_at` from the reduced information with the intrinsics added as parameters
  (`S_aa` is the fit's own). Their covariance `Sigma` adds `G Sigma G^T` (`intrinsics_term`):
  the covariance of the two-step estimate (intrinsics first, the hand-eye fit with them fixed),
  up to the correlation of both steps' pixel noise.
- **The target's size** is known to `BundleOptions.target_scale_std` (a printed target: its
  printer's scale). Robot motion measures it where the robot's metres are the better scale:
  the corners' data-only estimate `s_d +- sd_d` (the scale's reduced information and gradient
  at the fit, the prior left out). Two hypotheses are compared on the data, "the nominal
  size" and "another size": the nominal one is rejected when `|s_d - 1| > SCALE_FINDING_Z sd_d`
  (a likelihood-ratio test at 0.3 %). Rejected, the final fit estimates the scale under its
  prior (the noise levels and robot model as chosen at the nominal size, `._finish`), and
  its uncertainty is in `S^-1` (a finding states the measured size). Kept, the fit uses
  the nominal size and its uncertainty enters like the intrinsics': `g var g^T`, with `var`
  the posterior's mean square distance from the nominal size, `sd_p^2 + (s_p - 1)^2`. Where
  nothing but the prior fixes the scale (motions too small to measure it), that is the
  prior's variance. (With the arm's lengths calibrated, their common scale has its own prior,
  `handeye.kinematics.corrections.ARM_SCALE_STD`, so the robot's metres still measure it.)
- **A conflict**: the data's size further from the nominal one than the target's tolerance
  allows (`|s_d - 1| > SCALE_FINDING_Z sqrt(sd_d^2 + prior^2)`) is as well explained by a
  robot whose metres are off (link lengths) as by a target far outside its tolerance; which
  one the data cannot say. The estimated scale then carries its distance from the nominal
  size in its variance, `sd^2 + (s - 1)^2`: the mount's translation is known only to that.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from handeye._types import FloatArray
from handeye.errors import SolverError
from handeye.solvers.bundle._lm import Weights, normal_equations, reduced_system, solve_spd
from handeye.solvers.bundle._model import ModelState, intrinsics_vector, linearize

if TYPE_CHECKING:
    from handeye.solvers.bundle._noise import NoiseFit

logger = logging.getLogger(__name__)

SCALE_FINDING_Z = 3.0
"""Standard deviations of the data's scale estimate from the nominal size that reject it (a
two-sided likelihood-ratio test of 'the nominal size' at 0.3 %)."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class ScaleEvidence:
    """What the corners and the robot's motion say about the target's size.

    Attributes:
        measured: The data's estimate of the size over the nominal size (without the prior;
            NaN where the data do not determine it).
        measured_std: Its standard deviation (inf where not determined).
        prior_std: The nominal size's relative standard deviation.
        used: The scale the mount was solved with (1: the nominal size).
        used_std: The uncertainty of `used` that is in the covariance.
        term: What the nominal size's uncertainty adds to the global covariance (None when
            the scale was estimated: it is then in `S^-1`).
    """

    measured: float
    measured_std: float
    prior_std: float
    used: float
    used_std: float
    term: FloatArray | None = None

    @property
    def rejects_nominal(self) -> bool:
        """Whether the data reject the nominal size (`SCALE_FINDING_Z`)."""
        return bool(
            math.isfinite(self.measured)
            and abs(self.measured - 1.0) > SCALE_FINDING_Z * self.measured_std
        )

    @property
    def finding(self) -> str:
        """What to tell the user when the nominal size is rejected ("" otherwise)."""
        if not self.rejects_nominal:
            return ""
        off = self.measured - 1.0
        said = (
            f"target scale: robot motion measures the target {100 * abs(off):.2f} % "
            f"{'larger' if off > 0 else 'smaller'} than its nominal size ({self.measured:.4f} "
            f"+- {self.measured_std:.4f}, {abs(off) / self.measured_std:.1f} standard "
            f"deviations; nominal size known to {100 * self.prior_std:g} %)"
        )
        if self.conflicts_prior:
            return (
                f"{said}: more than a printed target is off, so the robot's lengths may be "
                "instead; the fit estimates the size and the mount's error bar holds the whole "
                "difference (measure the target; check the robot's calibration)"
            )
        return (
            f"{said}: the fit estimates the size (correct the target's size in the data set "
            "to the measured one)"
        )

    @property
    def conflicts_prior(self) -> bool:
        """Whether the data's size is outside the nominal size's tolerance (module doc)."""
        return bool(
            math.isfinite(self.measured)
            and abs(self.measured - 1.0)
            > SCALE_FINDING_Z * math.hypot(self.measured_std, self.prior_std)
        )

    def estimated(self, value: float, variance: float) -> ScaleEvidence:
        """The evidence with the fit's own estimate of the scale (its `S^-1` variance).

        In a conflict (`conflicts_prior`) the variance also holds `(value - 1)^2`.
        """
        if self.conflicts_prior:
            variance = variance + (value - 1.0) ** 2
        return dataclasses.replace(
            self, used=float(value), used_std=math.sqrt(max(variance, 0.0)), term=None
        )

    def as_dict(self) -> dict[str, float | None]:
        """`{"measured", "measured_std", "prior_std", "used", "used_std"}` (None: undetermined)."""
        finite = math.isfinite(self.measured)
        return {
            "measured": self.measured if finite else None,
            "measured_std": self.measured_std if finite else None,
            "prior_std": self.prior_std,
            "used": self.used,
            "used_std": self.used_std,
        }


def _augmented(
    fit: NoiseFit, weights: Weights, state: ModelState, block: slice
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Reduced information, right-hand side and gain `G` of the parameters `block` of `state`.

    `state` is the fit's with `block` added as parameters; `G = -S_aa^-1 S_ab` over the
    others `a` (the fit's own parameters, in their order).
    """
    lin = linearize(fit.data, state)
    reduced, rhs, _, _ = reduced_system(normal_equations(fit.data, state, lin, weights))
    a = np.r_[0 : block.start, block.stop : state.n_global]
    b = np.r_[block]
    gain = -solve_spd(reduced[np.ix_(a, a)], reduced[np.ix_(a, b)])
    return reduced[np.ix_(np.r_[a, b], np.r_[a, b])], rhs[np.r_[a, b]], gain


def intrinsics_term(fit: NoiseFit, weights: Weights, covariance: FloatArray) -> FloatArray:
    """What the given intrinsics' uncertainty adds to the global covariance (module doc).

    Returns:
        (ng, ng), in the fit's global parameter order.

    Raises:
        SolverError: If the reduced system is singular.
    """
    state = fit.state.with_intrinsics(intrinsics_vector(fit.data.camera))
    gain = _augmented(fit, weights, state, state.intrinsics_slice)[2]
    out = gain @ covariance @ gain.T
    return np.asarray(0.5 * (out + out.T))


def camera_term(
    fit: NoiseFit, weights: Weights, covariance: tuple[tuple[float, ...], ...] | None
) -> FloatArray | None:
    """`intrinsics_term` where the intrinsics come with a covariance and are not refined."""
    if covariance is None or fit.state.intrinsics is not None or fit.data.n_corners == 0:
        return None
    if fit.data.camera.dist.size > 5:  # the bundle's intrinsics vector has k1 k2 p1 p2 k3
        logger.info("intrinsics' uncertainty not propagated: more than 5 distortion terms")
        return None
    try:
        return intrinsics_term(fit, weights, np.asarray(covariance, dtype=np.float64))
    except SolverError as err:
        logger.info("intrinsics' uncertainty not propagated: %s", err)
        return None


def measure_scale(fit: NoiseFit) -> ScaleEvidence | None:
    """The data's evidence on the target's size at a fit with the nominal size (module doc).

    None without corners or with the size given as exact (`target_scale_std` 0), or when the
    reduced system is singular (logged).
    """
    prior = fit.data.target_scale_std
    if fit.data.n_corners == 0 or prior <= 0.0 or fit.state.target_scale is not None:
        return None
    weights = fit.levels.weights(fit.huber_k)
    state = fit.state.with_target_scale(1.0)
    try:
        reduced, rhs, gain = _augmented(fit, weights, state, state.scale_slice)
    except SolverError as err:
        logger.info("target scale not measured: %s", err)
        return None
    # The scale's own information (others marginalised) and the data's pull on it; the
    # prior's information is in the last diagonal entry (its gradient is 0 at the nominal size).
    a = slice(0, -1)
    cross = reduced[a, -1]
    info_post = float(reduced[-1, -1] + cross @ gain[:, 0])
    pull = float(rhs[-1] + gain[:, 0] @ rhs[a])
    info_data = info_post - 1.0 / prior**2
    post = 1.0 + pull / info_post
    var = 1.0 / info_post + (post - 1.0) ** 2
    if info_data > 1e-12 / prior**2:
        measured, measured_std = 1.0 + pull / info_data, 1.0 / math.sqrt(info_data)
    else:
        measured, measured_std = math.nan, math.inf
    term = var * (gain @ gain.T)
    logger.info(
        "target scale: data %.5f +- %.5f, posterior %.5f +- %.5f (prior 1 +- %g)",
        measured,
        measured_std,
        post,
        1.0 / math.sqrt(info_post),
        prior,
    )
    return ScaleEvidence(
        measured=measured,
        measured_std=measured_std,
        prior_std=prior,
        used=1.0,
        used_std=math.sqrt(var),
        term=0.5 * (term + term.T),
    )


def scale_term(evidence: ScaleEvidence, estimate: float | None, s_inv: FloatArray) -> FloatArray:
    """What the target's size adds to a fit's global covariance (module doc).

    With the nominal size (`estimate` None): `evidence.term`. With an estimated scale (the last
    parameter of the fit's `S^-1`) in a conflict: its distance from the nominal size as extra
    variance, through the solve's sensitivity to it, `S^-1[:, s] / S^-1[s, s]`
    (`= -S_aa^-1 S_as`); otherwise nothing (it is in `S^-1`).
    """
    if estimate is None:
        return np.zeros_like(s_inv) if evidence.term is None else evidence.term
    if not evidence.conflicts_prior or not s_inv[-1, -1] > 0.0:
        return np.zeros_like(s_inv)
    gain = s_inv[:, -1] / s_inv[-1, -1]
    return np.asarray((estimate - 1.0) ** 2 * np.outer(gain, gain))


def share(part: FloatArray, total: FloatArray) -> tuple[float, float]:
    """The fraction of the mount's rotation and translation variance (traces) in `part`."""
    rot, trans = float(np.trace(total[:3, :3])), float(np.trace(total[3:6, 3:6]))
    return (
        float(np.trace(part[:3, :3])) / rot if rot > 0.0 else 0.0,
        float(np.trace(part[3:6, 3:6])) / trans if trans > 0.0 else 0.0,
    )


__all__ = [
    "SCALE_FINDING_Z",
    "ScaleEvidence",
    "camera_term",
    "intrinsics_term",
    "measure_scale",
    "scale_term",
    "share",
]
