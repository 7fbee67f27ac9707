"""Noise models of the simulator: robot repeatability and kinematic error, image sensor.

Conventions:
    Repeatability perturbs the true flange pose of each move in the flange frame:
    `true = FK_true(q) @ Pose.from_rotvec(N(0, rot_sigma), N(0, trans_sigma))` (the
    synthetic scenes' convention). The kinematic error is drawn once per robot: every DH
    length and angle (joint zeros included) gets a Gaussian offset, so the controller's nominal
    model is wrong in a configuration-dependent way. Image noise acts on grey levels 0..255.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, fields

from handeye.errors import InvalidInputError

UR_REPEATABILITY_M = 3e-5
"""Pose repeatability Universal Robots specify for the e-Series UR5e (+-0.03 mm)."""


def _check_non_negative(noise: object, owner: str, names: Iterable[str]) -> None:
    """Refuse a field of `noise` named in `names` that is negative or not finite."""
    for name in names:
        value = getattr(noise, name)
        if not math.isfinite(value) or value < 0.0:
            msg = f"{owner}.{name}: expected a finite value >= 0, got {value!r}"
            raise InvalidInputError(msg)


@dataclass(frozen=True, slots=True, kw_only=True)
class RobotNoise:
    """How the simulated robot differs from its nominal model.

    Attributes:
        repeatability_trans_sigma_m: Per-move random flange translation, metres (per axis).
            The default, a third of UR_REPEATABILITY_M, makes the spec a 3-sigma bound.
        repeatability_rot_sigma_rad: Per-move random flange rotation, radians (per axis).
        dh_length_sigma_m: Fixed error of each DH length (a, d), metres, drawn once.
        dh_angle_sigma_rad: Fixed error of each DH angle (alpha, joint zero), radians, drawn once.
        encoder_sigma_rad: Random error of each reported joint angle per move, radians.
    """

    repeatability_trans_sigma_m: float = UR_REPEATABILITY_M / 3.0
    repeatability_rot_sigma_rad: float = 2e-5
    dh_length_sigma_m: float = 1e-4
    dh_angle_sigma_rad: float = 1.75e-4
    encoder_sigma_rad: float = 0.0

    def __post_init__(self) -> None:
        _check_non_negative(self, "robot_noise", (f.name for f in fields(self)))

    @classmethod
    def none(cls) -> RobotNoise:
        """A perfect robot: measured and true flange poses agree."""
        return cls(
            repeatability_trans_sigma_m=0.0,
            repeatability_rot_sigma_rad=0.0,
            dh_length_sigma_m=0.0,
            dh_angle_sigma_rad=0.0,
            encoder_sigma_rad=0.0,
        )

    @property
    def has_kinematic_error(self) -> bool:
        """True when the DH parameters are perturbed."""
        return self.dh_length_sigma_m > 0.0 or self.dh_angle_sigma_rad > 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class ImageNoise:
    """Optics and sensor effects applied to a rendered image (grey levels 0..255).

    Attributes:
        blur_sigma_px: Gaussian optical blur, pixels (0 = sharp).
        read_noise_std: Signal-independent sensor noise, grey levels.
        shot_noise_gain: Photon noise variance per grey level (variance = gain * level).
        exposure: Multiplies every intensity before noise (1 = nominal).
        vignetting: Relative intensity loss at the image corners (0 = none, 0.3 = 30 %),
            falling off with the squared distance from the principal point.
    """

    blur_sigma_px: float = 0.0
    read_noise_std: float = 0.0
    shot_noise_gain: float = 0.0
    exposure: float = 1.0
    vignetting: float = 0.0

    def __post_init__(self) -> None:
        _check_non_negative(
            self, "image_noise", ("blur_sigma_px", "read_noise_std", "shot_noise_gain", "exposure")
        )
        if not math.isfinite(self.vignetting) or not 0.0 <= self.vignetting < 1.0:
            msg = f"image_noise.vignetting: expected a value in [0, 1), got {self.vignetting!r}"
            raise InvalidInputError(msg)

    @classmethod
    def realistic(cls) -> ImageNoise:
        """A typical industrial camera: slight blur, noise and vignetting."""
        return cls(blur_sigma_px=0.7, read_noise_std=2.0, shot_noise_gain=0.05, vignetting=0.2)

    @property
    def is_noisy(self) -> bool:
        """True when random sensor noise is added (the render needs its rng)."""
        return self.read_noise_std > 0.0 or self.shot_noise_gain > 0.0


__all__ = ["UR_REPEATABILITY_M", "ImageNoise", "RobotNoise"]
