"""Arms that rotate the flange about one axis or not at all: a SCARA arm and a Cartesian gantry.

Neither fits `ArmModel`'s revolute-only DH chain (each has a prismatic joint), and the
kinematic calibration of `handeye.kinematics.corrections` does not apply to them; their
forward and inverse kinematics are closed forms.

`ScaraModel` (RRPR): joint 1 and 2 revolute about base z (arm #1 and arm #2 in the horizontal
plane), joint 3 prismatic along -z (the shaft moves down from the top of its stroke), joint 4
revolute about the shaft. The flange is the shaft's lower end with its z axis pointing down
(base -z), x along arm #2 at joint 4 = 0:

    x = a1 cos q1 + a2 cos(q1 + q2),  y = a1 sin q1 + a2 sin(q1 + q2),  z = z_top - d3,
    base_R_flange = Rz(q1 + q2 + q4) Rx(pi).

`EPSON_GX4_C351S` is Epson's GX4-C351S table-top SCARA as its manual's work-envelope table
publishes it: arm #1 220 mm, arm #2 130 mm (reach 350 mm), joint #1 motion +-140 deg, joint #2
+-142 deg, joint #3 stroke 150 mm. The height of the shaft's upper limit above the base
mounting surface is this model's choice (0.40 m), not a published figure.

`GantryModel`: three prismatic axes x, y, z in the base frame and a fixed flange rotation (z
down); no rotation axis (a Cartesian robot with a rotating tool is a SCARA-like one-axis class
and can be modelled as `ScaraModel`'s motion class).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handeye._types import FloatArray
from handeye.geometry import Pose
from handeye.kinematics.arm import UnreachablePoseError, UnreachableReason

FLANGE_DOWN = np.diag([1.0, -1.0, -1.0])
"""Flange rotation with z pointing down (base -z): Rx(pi)."""


def _rz(angle_rad: float) -> FloatArray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, slots=True, kw_only=True)
class ScaraModel:
    """An RRPR SCARA arm (module docstring).

    Attributes:
        name: Model name.
        arm1_m: Length of arm #1 (joint 1 to joint 2), metres.
        arm2_m: Length of arm #2 (joint 2 to the shaft), metres.
        stroke_m: Travel of the prismatic joint 3, metres.
        z_top_m: Flange height above the base at the top of the stroke, metres.
        joint1_limit_rad: Joint 1 moves within +- this.
        joint2_limit_rad: Joint 2 moves within +- this.
    """

    name: str
    arm1_m: float
    arm2_m: float
    stroke_m: float
    z_top_m: float
    joint1_limit_rad: float
    joint2_limit_rad: float

    def flange_pose(self, joints: FloatArray) -> Pose:
        """`base_T_flange` at joints (q1 rad, q2 rad, d3 m, q4 rad)."""
        q1, q2, d3, q4 = (float(v) for v in joints)
        x = self.arm1_m * np.cos(q1) + self.arm2_m * np.cos(q1 + q2)
        y = self.arm1_m * np.sin(q1) + self.arm2_m * np.sin(q1 + q2)
        return Pose(_rz(q1 + q2 + q4) @ FLANGE_DOWN, np.array([x, y, self.z_top_m - d3]))

    @property
    def z_range_m(self) -> tuple[float, float]:
        """Lowest and highest flange height, metres."""
        return self.z_top_m - self.stroke_m, self.z_top_m

    def inverse(self, x_m: float, y_m: float, z_m: float, yaw_rad: float = 0.0) -> FloatArray:
        """Joints that put the flange at (x, y, z) with `yaw` (rotation about base z).

        The elbow is chosen within the joint limits (right-handed first).

        Raises:
            UnreachablePoseError: If the point is outside the reach, the stroke or the limits.
        """
        d3 = self.z_top_m - z_m
        r2 = x_m * x_m + y_m * y_m
        c2 = (r2 - self.arm1_m**2 - self.arm2_m**2) / (2.0 * self.arm1_m * self.arm2_m)
        if not (0.0 <= d3 <= self.stroke_m) or abs(c2) > 1.0:
            msg = (
                f"{self.name}: ({x_m:.3f}, {y_m:.3f}, {z_m:.3f}) m is outside the reach "
                f"{abs(self.arm1_m - self.arm2_m):.3f}-{self.arm1_m + self.arm2_m:.3f} m or "
                f"the stroke ({self.z_top_m - self.stroke_m:.3f}-{self.z_top_m:.3f} m high)"
            )
            raise UnreachablePoseError(msg, reason=UnreachableReason.OUT_OF_REACH)
        for sign in (1.0, -1.0):
            q2 = sign * float(np.arccos(c2))
            q1 = float(
                np.arctan2(y_m, x_m)
                - np.arctan2(self.arm2_m * np.sin(q2), self.arm1_m + self.arm2_m * np.cos(q2))
            )
            q1 = float(np.angle(np.exp(1j * q1)))
            if abs(q1) <= self.joint1_limit_rad and abs(q2) <= self.joint2_limit_rad:
                q4 = float(np.angle(np.exp(1j * (yaw_rad - q1 - q2))))
                return np.array([q1, q2, d3, q4])
        msg = f"{self.name}: ({x_m:.3f}, {y_m:.3f}) m needs joints beyond their limits"
        raise UnreachablePoseError(msg, reason=UnreachableReason.JOINT_LIMITS)


EPSON_GX4_C351S = ScaraModel(
    name="epson-gx4-c351s",
    arm1_m=0.220,
    arm2_m=0.130,
    stroke_m=0.150,
    z_top_m=0.40,
    joint1_limit_rad=float(np.deg2rad(140.0)),
    joint2_limit_rad=float(np.deg2rad(142.0)),
)
"""Epson GX4-C351S (module docstring)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class GantryModel:
    """A Cartesian gantry: x, y, z prismatic in the base frame, the flange z pointing down.

    Attributes:
        name: Model name.
        lower_m: Lowest flange position per axis, metres, (3,).
        upper_m: Highest flange position per axis, metres, (3,).
    """

    name: str
    lower_m: tuple[float, float, float]
    upper_m: tuple[float, float, float]

    def flange_pose(self, joints: FloatArray) -> Pose:
        """`base_T_flange` at joints (x, y, z) metres."""
        return Pose(FLANGE_DOWN, np.asarray(joints, dtype=np.float64))

    @property
    def z_range_m(self) -> tuple[float, float]:
        """Lowest and highest flange height, metres."""
        return self.lower_m[2], self.upper_m[2]

    def inverse(self, x_m: float, y_m: float, z_m: float, yaw_rad: float = 0.0) -> FloatArray:
        """Joints that put the flange at (x, y, z) (`yaw_rad` must be 0: the tool cannot turn).

        Raises:
            UnreachablePoseError: If the point is outside the axes' travel, or `yaw_rad` != 0.
        """
        if yaw_rad != 0.0:
            msg = f"{self.name}: the flange cannot rotate (got yaw {yaw_rad:.3f} rad)"
            raise UnreachablePoseError(msg, reason=UnreachableReason.NO_SOLUTION)
        point = np.array([x_m, y_m, z_m])
        if np.any(point < np.array(self.lower_m)) or np.any(point > np.array(self.upper_m)):
            msg = f"{self.name}: {np.round(point, 3).tolist()} m is outside the travel"
            raise UnreachablePoseError(msg, reason=UnreachableReason.OUT_OF_REACH)
        return point


DESKTOP_GANTRY = GantryModel(name="gantry", lower_m=(0.0, -0.25, 0.20), upper_m=(0.50, 0.25, 0.45))
"""A desktop Cartesian gantry, 500 x 500 x 250 mm travel (this project's own example)."""


__all__ = ["DESKTOP_GANTRY", "EPSON_GX4_C351S", "FLANGE_DOWN", "GantryModel", "ScaraModel"]
