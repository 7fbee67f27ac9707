"""Closed-form method names and the two result types (STYLE §5).

`EyeInHandResult` and `EyeToHandResult` are separate types; both expose `setup`, `mount` (the
solved camera pose) and `target_pose` so generic code need not branch on the setup.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import ClassVar, TypeAlias

import cv2

from handeye.errors import InvalidInputError
from handeye.geometry import Pose
from handeye.setup import Setup


class MethodFamily(str, Enum):
    """Which problem a closed-form method solves.

    HAND_EYE: `AX = XB` on relative motions (OpenCV `calibrateHandEye`); the target pose is
    averaged afterwards. ROBOT_WORLD: `AX = ZB` on absolute poses (OpenCV
    `calibrateRobotWorldHandEye`), solving the mount and the target pose together.
    """

    HAND_EYE = "hand-eye"
    ROBOT_WORLD = "robot-world"


_OPENCV_PREFIX = {
    MethodFamily.HAND_EYE: "CALIB_HAND_EYE_",
    MethodFamily.ROBOT_WORLD: "CALIB_ROBOT_WORLD_HAND_EYE_",
}


class Method(str, Enum):
    """Closed-form hand-eye methods (all computed by OpenCV)."""

    TSAI = "TSAI"
    PARK = "PARK"
    HORAUD = "HORAUD"
    ANDREFF = "ANDREFF"
    DANIILIDIS = "DANIILIDIS"
    SHAH = "SHAH"
    LI = "LI"

    @property
    def family(self) -> MethodFamily:
        """`hand-eye` for the five `calibrateHandEye` methods, `robot-world` for SHAH and LI."""
        if self in (Method.SHAH, Method.LI):
            return MethodFamily.ROBOT_WORLD
        return MethodFamily.HAND_EYE

    @property
    def opencv_name(self) -> str:
        """OpenCV constant name, e.g. `CALIB_HAND_EYE_TSAI`."""
        return _OPENCV_PREFIX[self.family] + self.value

    @property
    def opencv_flag(self) -> int:
        """OpenCV constant value (pass it as `method=`, never positionally)."""
        return int(getattr(cv2, self.opencv_name))

    @classmethod
    def parse(cls, name: str | Method, *, where: str = "method") -> Method:
        """Parse a method name, case-insensitively; OpenCV constant names are accepted too.

        Args:
            name: `"park"`, `"PARK"`, `"CALIB_HAND_EYE_PARK"`, `"CALIB_ROBOT_WORLD_HAND_EYE_SHAH"`
                or a `Method`.
            where: Field name used in the error message.

        Raises:
            InvalidInputError: If the name is unknown; the message lists the valid names.
        """
        if isinstance(name, Method):
            return name
        key = str(name).strip().upper()
        for prefix in _OPENCV_PREFIX.values():
            if key.startswith(prefix):
                key = key[len(prefix) :]
                break
        try:
            return cls(key)
        except ValueError:
            valid = ", ".join(m.value for m in cls)
            msg = f"{where}: expected one of {valid} (or OpenCV CALIB_* names), got {name!r}"
            raise InvalidInputError(msg) from None


HAND_EYE_METHODS = tuple(m for m in Method if m.family is MethodFamily.HAND_EYE)
ROBOT_WORLD_METHODS = tuple(m for m in Method if m.family is MethodFamily.ROBOT_WORLD)


@dataclass(frozen=True, slots=True, kw_only=True)
class _ClosedFormResult:
    """What both result types carry; `setup` names the fields holding the mount and target.

    Attributes:
        method: The method that produced it.
        n_frames: Number of frames used.
        warnings: Recoverable numerical concerns (also logged).
    """

    setup: ClassVar[Setup]
    method: Method
    n_frames: int
    warnings: tuple[str, ...] = ()

    @property
    def mount(self) -> Pose:
        """The solved camera pose, `flange_T_camera` or `base_T_camera` (`setup.mount_name`)."""
        pose: Pose = getattr(self, self.setup.mount_name)
        return pose

    @property
    def target_pose(self) -> Pose:
        """The solved target pose, `base_T_target` or `flange_T_target` (`setup.target_name`)."""
        pose: Pose = getattr(self, self.setup.target_name)
        return pose


@dataclass(frozen=True, slots=True, kw_only=True)
class EyeInHandResult(_ClosedFormResult):
    """Eye-in-hand closed-form result: the camera on the flange, the target fixed in the base.

    Attributes:
        flange_T_camera: Pose of the camera in the flange frame.
        base_T_target: Pose of the target in the base frame.
    """

    setup: ClassVar[Setup] = Setup.EYE_IN_HAND
    flange_T_camera: Pose
    base_T_target: Pose


@dataclass(frozen=True, slots=True, kw_only=True)
class EyeToHandResult(_ClosedFormResult):
    """Eye-to-hand closed-form result: the camera fixed in the base, the target on the flange.

    Attributes:
        base_T_camera: Pose of the camera in the base frame.
        flange_T_target: Pose of the target in the flange frame.
    """

    setup: ClassVar[Setup] = Setup.EYE_TO_HAND
    base_T_camera: Pose
    flange_T_target: Pose


HandEyeResult: TypeAlias = EyeInHandResult | EyeToHandResult
"""Either result type (both expose `setup`, `mount`, `target_pose`, `method`, `warnings`)."""


def make_result(
    setup: Setup,
    *,
    mount: Pose,
    target_pose: Pose,
    method: Method,
    n_frames: int,
    warnings: tuple[str, ...] = (),
) -> HandEyeResult:
    """Wrap a chain solution `(X, Y)` in the result type of the setup."""
    if setup is Setup.EYE_IN_HAND:
        return EyeInHandResult(
            flange_T_camera=mount,
            base_T_target=target_pose,
            method=method,
            n_frames=n_frames,
            warnings=warnings,
        )
    return EyeToHandResult(
        base_T_camera=mount,
        flange_T_target=target_pose,
        method=method,
        n_frames=n_frames,
        warnings=warnings,
    )


__all__ = [
    "HAND_EYE_METHODS",
    "ROBOT_WORLD_METHODS",
    "EyeInHandResult",
    "EyeToHandResult",
    "HandEyeResult",
    "Method",
    "MethodFamily",
    "make_result",
]
