"""Value types of the bundle adjustment: noise levels, options, robot models, frames, result.

All are frozen values (STYLE §5); the solver's stages (`handeye.solvers.bundle`) produce them.

Conventions:
    Noise levels are standard deviations per coordinate (pixels) or per axis (radians, metres);
    robot noise acts in the flange frame. Covariances are of `(w, v)` with
    `X_true = (Exp(w) R^, t^ + v)`, `w` in radians about the parent frame's axes, `v` in metres.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from handeye._arrays import readonly
from handeye._types import Mat6, Vec3
from handeye.camera import CameraModel
from handeye.choices import KinematicsMode, Setup
from handeye.data.priors import ParameterPrior, check_unique
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.kinematics.corrections import KinematicSet, RobotCalibration
from handeye.solvers.bundle._correlated import CorrelatedNoise
from handeye.solvers.bundle._lm import Weights
from handeye.solvers.bundle._model import N_INTRINSICS
from handeye.solvers.bundle._scale import ScaleEvidence
from handeye.solvers.motion import MotionClass

NOISE_FIELDS = (
    "pixel_noise_px",
    "robot_trans_noise_m",
    "robot_rot_noise_rad",
    "pose_trans_noise_m",
    "pose_rot_noise_rad",
)
"""The noise levels of the model (fields of `NoiseLevels`, options of `BundleOptions`)."""

PIXEL_NOISE_FLOOR_PX = 1e-4
"""Smallest pixel noise used in the weights (noise-free data; keeps the pixel and robot
information within ~1e10 of each other so that the Schur complement stays accurate)."""

POSE_NOISE_FLOOR_RAD = 1e-10
"""Smallest rotation noise of pose-only observations used in the weights."""

POSE_NOISE_FLOOR_M = 1e-10
"""Smallest translation noise of pose-only observations used in the weights."""

TARGET_SCALE_STD = 0.002
"""Default prior standard deviation of a target's size relative to its nominal size: a
printed target is known to about 0.2 % (printer and paper scale); a measured or certified
one is given as 0 (exact) or with its own figure."""

ROBOT_EXACT_TRANS_M = 1e-7
"""Robot translation noise at or below this counts as exact (0.1 micrometre)."""

ROBOT_EXACT_ROT_RAD = 1e-8
"""Robot rotation noise at or below this counts as exact."""


@dataclass(frozen=True, slots=True, kw_only=True)
class NoiseLevels:
    """Standard deviations of the bundle's noise model (per coordinate or axis).

    Attributes:
        pixel_noise_px: Corner detection noise, pixels per coordinate.
        robot_trans_noise_m: Robot flange translation noise per axis (flange frame), metres;
            0 means the robot translation is treated as exact.
        robot_rot_noise_rad: Robot flange rotation noise per axis (flange frame), radians;
            0 means exact.
        pose_trans_noise_m: Translation noise of pose-only observations (`camera_T_target`
            expressed in the target frame), metres per axis.
        pose_rot_noise_rad: Rotation noise of pose-only observations, radians per axis.
    """

    pixel_noise_px: float = 0.5
    robot_trans_noise_m: float = 0.0
    robot_rot_noise_rad: float = 0.0
    pose_trans_noise_m: float = 1e-3
    pose_rot_noise_rad: float = 1e-3

    def __post_init__(self) -> None:
        for name in NOISE_FIELDS:
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                msg = f"noise levels: expected {name} finite and >= 0, got {value!r}"
                raise InvalidInputError(msg)
            object.__setattr__(self, name, value)

    @property
    def robot_exact(self) -> bool:
        """True when both robot noise levels are zero."""
        return self.robot_trans_noise_m == 0.0 and self.robot_rot_noise_rad == 0.0

    def weights(self, huber_k: float) -> Weights:
        """The normal equations' view of these levels (floors applied)."""
        r = self.robot_rot_noise_rad if self.robot_rot_noise_rad > ROBOT_EXACT_ROT_RAD else 0.0
        t = self.robot_trans_noise_m if self.robot_trans_noise_m > ROBOT_EXACT_TRANS_M else 0.0
        return Weights(
            pixel_sigma_px=max(self.pixel_noise_px, PIXEL_NOISE_FLOOR_PX),
            huber_k=huber_k,
            pose_sigma_rad=max(self.pose_rot_noise_rad, POSE_NOISE_FLOOR_RAD),
            pose_sigma_m=max(self.pose_trans_noise_m, POSE_NOISE_FLOOR_M),
            robot_sigma=(r, r, r, t, t, t),
        )

    def replace(self, **changes: float) -> NoiseLevels:
        """Return a copy with some levels changed."""
        return dataclasses.replace(self, **changes)


class RobotModel(str, Enum):
    """How the robot poses' noise is modelled in the fit."""

    EXACT = "exact"
    DEFLATED = "deflated"
    ESTIMATED = "estimated"
    INFLATED = "inflated"
    ISOTROPIC = "isotropic"
    GIVEN = "given"


@dataclass(frozen=True, slots=True, kw_only=True)
class ModelCandidate:
    """One robot-noise model scored by the internal cross-validation.

    Attributes:
        model: Which candidate.
        scale: Its robot sigmas relative to the VCE estimate (0: exact).
        robot_trans_noise_m: Its translation sigma (0: exact).
        robot_rot_noise_rad: Its rotation sigma (0: exact).
        pixel_noise_px: Pixel noise re-estimated under this model.
        heldout_rmse_px: Held-out corner RMS per coordinate, predicted through measured poses.
        diff_vs_estimated_px2: Mean per-frame MSE minus the VCE model's, px^2 (negative: better).
        diff_se_px2: Standard error of that paired difference.
    """

    model: RobotModel
    scale: float
    robot_trans_noise_m: float
    robot_rot_noise_rad: float
    pixel_noise_px: float
    heldout_rmse_px: float
    diff_vs_estimated_px2: float
    diff_se_px2: float


@dataclass(frozen=True, slots=True, kw_only=True)
class ModelSelection:
    """Outcome of the robot-noise model choice.

    Attributes:
        chosen: The model used for the final fit.
        folds: Cross-validation folds (0 when no cross-validation ran).
        candidates: Scores of every candidate.
        reason: One-line explanation.
    """

    chosen: RobotModel
    folds: int
    candidates: tuple[ModelCandidate, ...]
    reason: str


@dataclass(frozen=True, slots=True, kw_only=True)
class KinematicCandidate:
    """One candidate set of kinematic corrections, scored on held-out frames.

    Attributes:
        kind: Which set.
        parameters: The entries it estimates (indices of the full correction vector).
        heldout_rmse_px: Held-out corner RMS per coordinate (NaN: not scored).
        gain: Relative reduction of the held-out MSE against the set before it in the
            choice (0 for the first).
    """

    kind: KinematicSet
    parameters: tuple[int, ...]
    heldout_rmse_px: float
    gain: float


@dataclass(frozen=True, slots=True, kw_only=True)
class KinematicSelection:
    """Outcome of the kinematic-set choice.

    Attributes:
        chosen: The set of the final fit.
        candidates: Every candidate scored.
        folds: Cross-validation folds (0: none ran).
        reason: One-line explanation.
    """

    chosen: KinematicSet
    candidates: tuple[KinematicCandidate, ...]
    folds: int
    reason: str


class FrameReason(str, Enum):
    """Why a frame is (not) used."""

    OK = "ok"
    ROBOT_POSE = "robot-pose-disagrees"
    PIXELS = "pixel-residual"
    NO_CORNERS = "no-corners"
    SUSPECT = "suspect-kept"


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameEvidence:
    """One frame's use and the evidence behind it.

    Attributes:
        index: Frame index in the input.
        used: Whether the frame is in the final fit.
        reason: `ok`, or why it was rejected / is suspect.
        message: One-line explanation.
        correction_trans_m: Norm of the robot translation correction the frame's own
            observations ask for (free fit, X and Y fixed), metres.
        correction_rot_rad: Norm of that rotation correction, radians.
        mahalanobis_sq: Its squared Mahalanobis distance under the noise model (chi-square, 6).
        log_p_value: Natural log of the robot test's p-value.
        rmse_px: Pixel RMS per coordinate under the final fit (with the frame's estimated
            robot correction when used, through the measured pose otherwise); None for pose-only.
        chain_rmse_px: Pixel RMS through the measured robot pose (no correction); None for
            pose-only.
        pnp_rmse_px: Pixel RMS of the frame's own best pose (PnP floor); None for pose-only.
    """

    index: int
    used: bool
    reason: FrameReason
    message: str
    correction_trans_m: float
    correction_rot_rad: float
    mahalanobis_sq: float
    log_p_value: float
    rmse_px: float | None
    chain_rmse_px: float | None
    pnp_rmse_px: float | None


@dataclass(frozen=True, slots=True, kw_only=True)
class BundleOptions:
    """Options of `solve_bundle` (noise levels None: estimated from the data).

    Attributes:
        pixel_noise_px: Corner noise per coordinate, pixels.
        robot_trans_noise_m: Robot translation noise per axis, metres (0: exact).
        robot_rot_noise_rad: Robot rotation noise per axis, radians (0: exact).
        pose_trans_noise_m: Translation noise of pose-only observations, metres.
        pose_rot_noise_rad: Rotation noise of pose-only observations, radians.
        huber_k: Huber threshold in units of the pixel noise (inf: plain least squares).
        reject_outliers: Test and reject inconsistent frames.
        select_robot_model: Choose the robot-noise model by internal cross-validation.
        cv_folds: Folds of that cross-validation.
        refine_intrinsics: Also estimate fx, fy, cx, cy, k1, k2, p1, p2, k3 (when the views
            determine them).
        intrinsics_std: Standard deviations of the given fx, fy, cx, cy (pixels) when they come
            from an image-only calibration of the same views; refined values further from
            them than `INTRINSICS_MAX_SHIFT_SIGMA` of these are refused. None: not checked.
        intrinsics_covariance: Covariance (9, 9) of the given camera's fx, fy, cx, cy, k1, k2,
            p1, p2, k3 (pixels; zero where a parameter was held fixed) when it comes from an
            image-only calibration. When the intrinsics are not refined, their uncertainty is
            propagated into the mount covariance. None: the given camera is taken as exact.
        target_scale_std: Prior standard deviation of the target's size relative to its
            nominal size. With corner frames, the final fit estimates the scale under this
            prior and its uncertainty is in the mount covariance. 0: the nominal size is exact.
        kinematics: With joint positions and an arm model: AUTO (the kinematic corrections
            the held-out frames support, `._kinematics`), or the set to estimate
            (`handeye.choices.KinematicsMode`; a string is parsed).
        max_iterations: Levenberg-Marquardt iterations per fit.
        max_vce_iterations: Variance-component iterations per stage.
        priors: Gaussian priors on single mount or target-pose parameters
            (`handeye.data.priors`), at most one per parameter.
    """

    pixel_noise_px: float | None = None
    robot_trans_noise_m: float | None = None
    robot_rot_noise_rad: float | None = None
    pose_trans_noise_m: float | None = None
    pose_rot_noise_rad: float | None = None
    huber_k: float = 1.345
    reject_outliers: bool = True
    select_robot_model: bool = True
    cv_folds: int = 5
    refine_intrinsics: bool = False
    intrinsics_std: tuple[float, float, float, float] | None = None
    intrinsics_covariance: tuple[tuple[float, ...], ...] | None = None
    target_scale_std: float = TARGET_SCALE_STD
    kinematics: KinematicsMode = KinematicsMode.AUTO
    max_iterations: int = 100
    max_vce_iterations: int = 40
    priors: tuple[ParameterPrior, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "priors", tuple(self.priors))
        if not all(isinstance(p, ParameterPrior) for p in self.priors):
            msg = "bundle options: expected priors to be ParameterPrior values"
            raise InvalidInputError(msg)
        check_unique(self.priors, where="bundle options: priors")
        for name in NOISE_FIELDS:
            value = getattr(self, name)
            if value is not None and (not math.isfinite(float(value)) or float(value) < 0.0):
                msg = f"bundle options: expected {name} None or finite >= 0, got {value!r}"
                raise InvalidInputError(msg)
        if self.pixel_noise_px is not None and self.pixel_noise_px <= 0.0:
            msg = (
                f"bundle options: expected pixel_noise_px > 0 or None, got {self.pixel_noise_px!r}"
            )
            raise InvalidInputError(msg)
        if not (self.huber_k > 0.0):
            msg = f"bundle options: expected huber_k > 0 (inf for none), got {self.huber_k!r}"
            raise InvalidInputError(msg)
        if self.cv_folds < 2:
            msg = f"bundle options: expected cv_folds >= 2, got {self.cv_folds}"
            raise InvalidInputError(msg)
        std = self.intrinsics_std
        if std is not None and (
            len(std) != 4 or not all(math.isfinite(float(v)) and float(v) >= 0.0 for v in std)
        ):
            msg = (
                "bundle options: expected intrinsics_std None or 4 finite values >= 0 "
                f"(fx, fy, cx, cy), got {std!r}"
            )
            raise InvalidInputError(msg)
        self._check_scale_and_intrinsics()
        object.__setattr__(
            self,
            "kinematics",
            KinematicsMode.parse(self.kinematics, where="bundle options: kinematics"),
        )
        if self.max_iterations < 1 or self.max_vce_iterations < 1:
            msg = (
                f"bundle options: expected max_iterations and max_vce_iterations >= 1, got "
                f"{self.max_iterations} and {self.max_vce_iterations}"
            )
            raise InvalidInputError(msg)

    def _check_scale_and_intrinsics(self) -> None:
        value = self.target_scale_std
        if not (math.isfinite(float(value)) and 0.0 <= float(value) < 1.0):
            msg = f"bundle options: expected target_scale_std in [0, 1), got {value!r}"
            raise InvalidInputError(msg)
        cov = self.intrinsics_covariance
        if cov is None:
            return
        matrix = np.asarray(cov, dtype=np.float64)
        if (
            matrix.shape != (N_INTRINSICS, N_INTRINSICS)
            or not np.all(np.isfinite(matrix))
            or not np.allclose(matrix, matrix.T, rtol=1e-9, atol=0.0)
            or np.linalg.eigvalsh(matrix).min() < -1e-9 * max(float(np.abs(matrix).max()), 1e-300)
        ):
            msg = (
                "bundle options: expected intrinsics_covariance None or a symmetric positive "
                f"semi-definite {N_INTRINSICS}x{N_INTRINSICS} matrix (fx, fy, cx, cy, k1, k2, "
                f"p1, p2, k3), got shape {matrix.shape}"
            )
            raise InvalidInputError(msg)
        object.__setattr__(
            self, "intrinsics_covariance", tuple(tuple(float(v) for v in row) for row in matrix)
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class Unobservable:
    """A mount or target-pose parameter the data do not determine (and no prior fixes).

    Attributes:
        parameter: Its name (`handeye.data.priors`), e.g. `flange_T_camera.translation_z`.
        why: Which motion leaves it open and what moves with it, in plain words.
        fix: What to measure and the exact `--prior ...` to pass.
        moves_with: The other parameters that move with it along the open direction.
        value: The value it was held at (metres or radians): the start's, by a gauge.
    """

    parameter: str
    why: str
    fix: str
    moves_with: tuple[str, ...] = ()
    value: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class BundleResult:
    """Result of `solve_bundle` (module docstring for conventions).

    Attributes:
        setup: Eye-in-hand (`mount = flange_T_camera`, `target_pose = base_T_target`) or
            eye-to-hand (`mount = base_T_camera`, `target_pose = flange_T_target`).
        mount: The solved camera pose X.
        target_pose: The solved target pose Y.
        covariance: 6x6 covariance of the mount, (w rad, v m).
        target_covariance: 6x6 covariance of the target pose, same convention.
        std_rot_rad: Rotation standard deviation per axis of the mount, (3,).
        std_trans_m: Translation standard deviation per axis of the mount, (3,); NaN for a
            parameter in `unobservable` (held by a gauge, not measured; `covariance` then has
            the gauge's ~0 variance there).
        noise: Noise levels of the final fit.
        noise_estimated: Names of the `NoiseLevels` fields estimated from the data.
        robot_model: The robot-noise model of the final fit.
        model_selection: Evidence of that choice (None when the robot noise was given).
        frames: Status of every input frame.
        robot_corrections: Estimated correction of every frame's flange pose (flange frame,
            identity for unused frames).
        rmse_px: Pixel RMS per coordinate over the used frames' corners (0 without corners).
        iterations: Levenberg-Marquardt iterations over all stages.
        success: Whether the final fit converged.
        message: The final fit's stopping reason.
        warnings: Degraded-result notes (also logged).
        camera: The camera model used (refined when `intrinsics_refined`).
        intrinsics_refined: Whether the intrinsics were estimated.
        covariance_inflation: Factors (rotation, translation) by which the frame jackknife
            scaled the model-based mount variances (`handeye.solvers.bundle._honesty`; 1: none).
        jackknife_ratio: The frame jackknife's variance over the model's (rotation,
            translation) before the threshold that makes it an inflation (NaN: no jackknife).
        robot_error_field: The robot error shared by nearby poses, as the data's likelihood
            estimated it (`._correlated`; in the covariance); None where a kinematic model
            was fitted, the robot is exact or there were too few frames.
        robot_calibration: The estimated kinematic corrections (None: no joints, or none
            chosen).
        target_scale: What the corners and the robot's motion say about the target's size
            and what the fit used (`._scale.ScaleEvidence`; its uncertainty is in
            `covariance`); None without corners or with the size given as exact.
        shared_covariance: The part of `covariance` from errors every frame shares (the
            target's size, the given intrinsics): it does not shrink with more frames, and the
            frame jackknife does not scale it.
        camera_share: The fraction of the mount's rotation and translation variance that the
            given intrinsics' uncertainty contributes (`BundleOptions.intrinsics_covariance`;
            0: none given, or the intrinsics refined).
        kinematics: Evidence of the kinematic-set choice (None: no joints and arm model).
        heldout_rmse_px: Held-out corner RMS of the chosen robot-noise model in the internal
            cross-validation (NaN: none ran).
        expected_heldout_rmse_px: What the fitted noise model and covariance predict for it
            (`._finish.expected_heldout_rmse_px`); far below `heldout_rmse_px`, the frames
            disagree by more than the error bar allows (an error the model cannot see).
        motion_class: What the robot's rotations determine (`handeye.solvers.motion`).
        unobservable: The parameters the data leave open, each held by a gauge.
        priors: The priors the fit used.
    """

    setup: Setup
    mount: Pose
    target_pose: Pose
    covariance: Mat6
    target_covariance: Mat6
    std_rot_rad: Vec3
    std_trans_m: Vec3
    noise: NoiseLevels
    noise_estimated: tuple[str, ...]
    robot_model: RobotModel
    model_selection: ModelSelection | None
    frames: tuple[FrameEvidence, ...]
    robot_corrections: tuple[Pose, ...]
    rmse_px: float
    iterations: int
    success: bool
    message: str
    warnings: tuple[str, ...] = ()
    camera: CameraModel = field(
        default_factory=lambda: CameraModel.from_focal(1, 1, 1.0, 1.0, 0.0, 0.0)
    )
    intrinsics_refined: bool = False
    covariance_inflation: tuple[float, float] = (1.0, 1.0)
    jackknife_ratio: tuple[float, float] = (math.nan, math.nan)
    robot_error_field: CorrelatedNoise | None = None
    robot_calibration: RobotCalibration | None = None
    target_scale: ScaleEvidence | None = None
    shared_covariance: Mat6 = field(default_factory=lambda: np.zeros((6, 6)))
    camera_share: tuple[float, float] = (0.0, 0.0)
    kinematics: KinematicSelection | None = None
    heldout_rmse_px: float = float("nan")
    expected_heldout_rmse_px: float = float("nan")
    motion_class: MotionClass = MotionClass.SIX_DOF
    unobservable: tuple[Unobservable, ...] = ()
    priors: tuple[ParameterPrior, ...] = ()

    def __post_init__(self) -> None:
        for name in (
            "covariance",
            "target_covariance",
            "std_rot_rad",
            "std_trans_m",
            "shared_covariance",
        ):
            object.__setattr__(self, name, readonly(getattr(self, name)))

    @property
    def per_frame_rmse_px(self) -> tuple[float | None, ...]:
        """Pixel RMS per coordinate of every input frame under the final fit."""
        return tuple(f.rmse_px for f in self.frames)

    @property
    def used_frames(self) -> tuple[int, ...]:
        """Indices of the frames in the final fit."""
        return tuple(f.index for f in self.frames if f.used)

    @property
    def rejected_frames(self) -> tuple[int, ...]:
        """Indices of the frames left out."""
        return tuple(f.index for f in self.frames if not f.used)
