"""Options and result of the bundle adjustment (`handeye.solvers.bundle.solve_bundle`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from handeye._arrays import readonly
from handeye._types import Mat6, Vec3
from handeye.camera import CameraModel
from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.setup import Setup
from handeye.solvers._selection import ModelSelection, RobotModel
from handeye.solvers.noise import NoiseLevels
from handeye.solvers.robust import FrameStatus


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
        max_iterations: Levenberg-Marquardt iterations per fit.
        max_vce_iterations: Variance-component iterations per stage.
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
    max_iterations: int = 100
    max_vce_iterations: int = 40

    def __post_init__(self) -> None:
        for name in (
            "pixel_noise_px",
            "robot_trans_noise_m",
            "robot_rot_noise_rad",
            "pose_trans_noise_m",
            "pose_rot_noise_rad",
        ):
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
        if self.max_iterations < 1 or self.max_vce_iterations < 1:
            msg = (
                f"bundle options: expected max_iterations and max_vce_iterations >= 1, got "
                f"{self.max_iterations} and {self.max_vce_iterations}"
            )
            raise InvalidInputError(msg)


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
        std_trans_m: Translation standard deviation per axis of the mount, (3,).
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
            scaled the model-based mount variances (`handeye.solvers._honesty`; 1: none).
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
    frames: tuple[FrameStatus, ...]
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

    def __post_init__(self) -> None:
        for name in ("covariance", "target_covariance", "std_rot_rad", "std_trans_m"):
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


__all__ = ["BundleOptions", "BundleResult"]
