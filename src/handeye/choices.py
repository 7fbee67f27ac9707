"""Closed choices every layer names: setup, solver, closed-form method, frame kind.

"The reference module" in the docs is the public viam-labs/opencv Viam module, whose
attributes, commands and `hybrid` / `reprojection` refinement handeye's Viam service keeps.

Kept in a module with no heavy imports, so that the command line can list the solvers in its
help without loading OpenCV or SciPy (`handeye --help` starts in a fraction of a second).
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from typing import TypeVar

from handeye.errors import InvalidInputError

_Choice = TypeVar("_Choice", bound=Enum)


def _member(
    cls: type[_Choice],
    value: object,
    *,
    where: str,
    expected: str,
    key: Callable[[str], str] = str,
) -> _Choice:
    """`value` if already a member, else `cls(key(str(value)))`, or an error naming `where`.

    The error names `where`, the `expected` text and the given `value`.
    """
    if isinstance(value, cls):
        return value
    try:
        return cls(key(str(value)))
    except ValueError:
        msg = f"{where}: expected {expected}, got {value!r}"
        raise InvalidInputError(msg, field=where) from None


class Solver(str, Enum):
    """Which estimate becomes the result.

    OPENCV / ROBOT_WORLD: a closed-form method. HYBRID / REPROJECTION: the reference module's corner
    reprojection refinement with the robot poses taken as exact. BUNDLE: the maximum-likelihood
    bundle adjustment with pixel and robot-pose noise, outlier frames and a covariance.
    """

    OPENCV = "opencv"
    ROBOT_WORLD = "robot-world"
    HYBRID = "hybrid"
    REPROJECTION = "reprojection"
    BUNDLE = "bundle"

    @property
    def refines(self) -> bool:
        """True for the solvers that refine a closed-form start."""
        return self in (Solver.HYBRID, Solver.REPROJECTION, Solver.BUNDLE)

    @property
    def needs_corners(self) -> bool:
        """True for the solvers that need corners in every frame (not tracked poses)."""
        return self in (Solver.HYBRID, Solver.REPROJECTION)

    @property
    def family(self) -> MethodFamily | None:
        """The closed-form family whose result this solver returns (None: a refining solver)."""
        if self is Solver.OPENCV:
            return MethodFamily.HAND_EYE
        if self is Solver.ROBOT_WORLD:
            return MethodFamily.ROBOT_WORLD
        return None

    @classmethod
    def parse(cls, value: str | Solver, *, where: str = "solver") -> Solver:
        """Parse a solver name, naming `where` in the error."""
        expected = f"one of {', '.join(cls.names())}"
        return _member(cls, value, where=where, expected=expected, key=str.lower)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every solver name, the default first."""
        return (DEFAULT_SOLVER.value, *(s.value for s in cls if s is not DEFAULT_SOLVER))


DEFAULT_SOLVER = Solver.BUNDLE
"""The solver `handeye solve DATASET` runs with no flags."""


class Setup(str, Enum):
    """Where the camera is.

    EYE_IN_HAND: camera on the flange, target fixed in the world; solves `flange_T_camera`
    (and `base_T_target`). EYE_TO_HAND: camera fixed, target on the flange; solves
    `base_T_camera` (and `flange_T_target`).
    """

    EYE_IN_HAND = "eye-in-hand"
    EYE_TO_HAND = "eye-to-hand"

    @classmethod
    def parse(cls, value: str | Setup, *, where: str = "setup") -> Setup:
        """Parse a setup name, naming `where` in the error."""
        return _member(cls, value, where=where, expected="'eye-in-hand' or 'eye-to-hand'")

    def require(self, given: Setup, *, where: str, because: str) -> None:
        """Raise unless `given` is this setup: `where: setup: expected <this> (because), got ...`.

        Args:
            given: The setup found in the input.
            where: What holds `given` (a file, a session, a data set).
            because: Why this setup is expected (e.g. "as the result was solved").
        """
        if given is not self:
            msg = f"{where}: setup: expected {self.value} ({because}), got {given.value}"
            raise InvalidInputError(msg)

    @property
    def mount_name(self) -> str:
        """Name of the solved camera mount: `flange_T_camera` or `base_T_camera`."""
        return "flange_T_camera" if self is Setup.EYE_IN_HAND else "base_T_camera"

    @property
    def target_name(self) -> str:
        """Name of the solved target pose: `base_T_target` or `flange_T_target`."""
        return "base_T_target" if self is Setup.EYE_IN_HAND else "flange_T_target"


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
        import cv2  # here, so that `handeye --help` loads no OpenCV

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
        valid = ", ".join(m.value for m in cls)
        expected = f"one of {valid} (or OpenCV CALIB_* names)"
        return _member(cls, name, where=where, expected=expected, key=_method_key)


def _method_key(name: str) -> str:
    """`name` upper-cased, without an OpenCV `CALIB_*` prefix (`calib_hand_eye_park` -> `PARK`)."""
    key = name.strip().upper()
    for prefix in _OPENCV_PREFIX.values():
        if key.startswith(prefix):
            return key[len(prefix) :]
    return key


class KinematicsMode(str, Enum):
    """Which kinematic corrections the bundle may estimate from recorded joints.

    AUTO: the set the held-out frames support (none, the joint offsets or the whole DH table);
    the others ask for that set (NONE: the nominal kinematics, no calibration).
    """

    AUTO = "auto"
    NONE = "none"
    JOINT_OFFSETS = "joint-offsets"
    DH = "dh"

    @classmethod
    def parse(cls, value: str | KinematicsMode, *, where: str = "kinematics") -> KinematicsMode:
        """Parse a kinematics mode, naming `where` in the error."""
        expected = f"one of {', '.join(m.value for m in cls)}"
        return _member(cls, value, where=where, expected=expected)


class FrameKind(str, Enum):
    """What a frame carries besides the robot pose."""

    IMAGE = "image"
    CORNERS = "corners"
    POSE = "pose"


__all__ = [
    "DEFAULT_SOLVER",
    "FrameKind",
    "KinematicsMode",
    "Method",
    "MethodFamily",
    "Setup",
    "Solver",
]
