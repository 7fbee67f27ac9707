"""Closed-form method names and the two result types (STYLE §5).

`EyeInHandResult` and `EyeToHandResult` are separate types; both expose `setup`, `mount` (the
solved camera pose) and `target_pose` so generic code need not branch on the setup.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, TypeAlias

from handeye.choices import Method, MethodFamily, Setup
from handeye.geometry import Pose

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
    "make_result",
]
