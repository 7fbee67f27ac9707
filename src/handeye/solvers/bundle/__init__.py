"""Hand-eye bundle adjustment with pixel noise and robot-pose noise (`solve_bundle`).

Modules: `_model` (measurement model, `_so3` helpers), `_lm` (normal equations, Schur
complement, Levenberg-Marquardt), `_noise` (variance components), `_robust` (frame tests),
`_selection` (robot-noise model), `_correlated` (robot error shared by nearby poses),
`_honesty` (covariance inflation), `_gauge` (what one-axis
or translation-only motions leave open, and the gauge that holds it), `_types` (values),
`_problem` / `_stages` / `_finish` (the stages), `_solve` (the driver), `_predict` (the model
at given poses, for `handeye.quality`).

Model:
    One chain for both setups, `Y = G_i X C_i` with `C_i = camera_T_target[i]`:
    eye-in-hand `G_i = base_T_flange[i]`, `X = flange_T_camera`, `Y = base_T_target`;
    eye-to-hand `G_i = inv(base_T_flange[i])`, `X = base_T_camera`, `Y = flange_T_target`.

    The measured flange pose `M_i` is corrected in the flange frame, `base_T_flange_i =
    M_i (Exp(d_r), d_t)`, with prior `d_i = (d_r, d_t) ~ N(0, diag(s_r^2 I3, s_t^2 I3))`.
    Corner j of frame i is observed at `u_ij = project(K, dist, C_i(X, Y, d_i) P_j) + e`,
    `e ~ N(0, s_px^2 I2)`, with a Huber loss on each corner's residual norm (threshold
    `huber_k s_px`, applied by iterative re-weighting). Pose-only frames (`camera_T_target`
    given without corners) contribute `log(C~_i^-1 C_i(X, Y, d_i))` with their own rotation and
    translation noise. The estimate is the MAP over X (6), Y (6), every d_i (6) and optionally
    the intrinsics (fx, fy, cx, cy, k1, k2, p1, p2, k3):

        min  sum_ij rho(|u_ij - u^_ij|) / s_px^2 + sum_i |pose res_i|^2_W + sum_i d_i^T P d_i
         + sum_k (p_k(X, Y) - m_k)^2 / s_k^2,

    the last sum over the priors on single mount or target-pose parameters
    (`BundleOptions.priors`, `handeye.data.priors`) and the gauges of the directions the
    motions leave open (`._gauge`).

    Solver: Levenberg-Marquardt on the manifold (`X <- (Exp(w) R_X, t_X + v)`) with analytic
    Jacobians and a Schur complement eliminating each frame's 6x6 correction block
    (`._model`, `._lm`); cost linear in frames.

Stages of `solve_bundle`:
    1. Start: a warm-up fit from the given X, Y with the robot exact (unless its noise is
       given) and a pixel scale matching the residuals; per-frame free fits (each frame's own
       best correction, the PnP floor) give a robust pixel noise (median over frames) and an
       upper-biased robot noise.
    2. Screening: robust robot noise levels from the free corrections (`robust_robot_sigma`,
       a median equation with 50 % breakdown), alternated with the fit, pixel noise fixed.
    3. Outlier frames (`._robust`): the worst frame failing the robot-pose or
       pixel test is rejected, then stages 2-3 repeat, within the caps; a last check follows
       stage 4.
    4. Plain variance components (`._noise`) on the kept frames, started from the
       screening estimates; optional intrinsics (fx, fy, cx, cy, k1,
       k2, p1, p2, k3 as global parameters), kept only if the views determine them (focal and
       principal-point standard deviations) and - when the robot model is cross-validated -
       only if they predict held-out corners clearly better than the given intrinsics.
    5. Robot-noise model choice (`._selection`): internal K-fold
       cross-validation over candidate models (the VCE estimate, deflated x0.1, inflated x3,
       an isotropic variant with rotation and translation noise matched at the target
       distance, and the exact robot, which must gain more because it pushes a systematic
       kinematic error wholly into the mount). Each is
       fitted on all frames with its own re-estimated pixel noise; each fold's training fit is
       then one exact Gauss-Newton step on the reduced system without the held-out frames'
       terms, and the held-out corners are predicted through their measured robot poses. The
       VCE estimate stays unless another candidate predicts clearly better: by
       `SELECTION_MIN_GAIN` of its mean squared error and by more than `SELECTION_Z` standard
       errors of the paired per-frame differences. Random robot noise (the VCE model is then
       right) gives a few per cent at most; systematic errors of real robots tens of per cent,
       in favour of trusting the robot more (the deflated model).
    6. Covariance of the fitted model: the mount block of the inverse reduced information
       matrix (Y, d and intrinsics marginalised by the Schur complement), with the estimated
       noise levels and robot priors. Without a kinematic model it is the covariance under a
       Gaussian-process prior on the robot corrections whose variances and length scales the
       data's restricted likelihood chose (an arm's error shared by nearby poses, including
       the part that looks like a mount offset; `._correlated`). Its rotation / translation
       blocks are scaled up when a frame-level jackknife shows the frames disagreeing more
       than that model predicts (`._honesty`).

Conventions:
    Covariances are of the perturbation `X_true = (Exp(w) R^, t^ + v)`: `w` in radians about the
    parent frame's axes (flange for eye-in-hand, base for eye-to-hand), `v` in metres; order
    (w, v). `std_rot_rad`, `std_trans_m` are the square roots of the diagonal.
"""

from handeye.solvers.bundle._correlated import CorrelatedNoise
from handeye.solvers.bundle._honesty import JACKKNIFE_MIN_RATIO, MIN_JACKKNIFE_FRAMES
from handeye.solvers.bundle._predict import ChainAt, mount_covariance_from_information
from handeye.solvers.bundle._scale import ScaleEvidence
from handeye.solvers.bundle._solve import solve_bundle
from handeye.solvers.bundle._types import (
    TARGET_SCALE_STD,
    BundleOptions,
    BundleResult,
    FrameEvidence,
    FrameReason,
    KinematicCandidate,
    KinematicSelection,
    ModelCandidate,
    ModelSelection,
    NoiseLevels,
    RobotModel,
    Unobservable,
)
from handeye.solvers.pnp import pnp_pose

__all__ = [
    "JACKKNIFE_MIN_RATIO",
    "MIN_JACKKNIFE_FRAMES",
    "TARGET_SCALE_STD",
    "BundleOptions",
    "BundleResult",
    "ChainAt",
    "CorrelatedNoise",
    "FrameEvidence",
    "FrameReason",
    "KinematicCandidate",
    "KinematicSelection",
    "ModelCandidate",
    "ModelSelection",
    "NoiseLevels",
    "RobotModel",
    "ScaleEvidence",
    "Unobservable",
    "mount_covariance_from_information",
    "pnp_pose",
    "solve_bundle",
]
