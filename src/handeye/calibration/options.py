"""How to calibrate: the solver, the closed-form method, the bundle options, the frame rule.

`require_frames` (from `handeye.solvers.chain`) is the one frame-count rule.

`CalibrationOptions` is the one value every front end builds (CLI flags, Viam attributes, ROS
parameters, the Python facade; `handeye.io.options` converts their millimetres and degrees)
and `handeye.calibration.calibrate_dataset` takes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from handeye.errors import InvalidInputError, NotEnoughFramesError
from handeye.solvers.bundle import BundleOptions
from handeye.solvers.chain import MIN_FRAMES, require_frames
from handeye.solvers.results import Method, MethodFamily


class Solver(str, Enum):
    """Which estimate becomes the result.

    OPENCV / ROBOT_WORLD: a closed-form method. HYBRID / REPROJECTION: the seed's corner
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
        if isinstance(value, Solver):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            msg = f"{where}: expected one of {', '.join(cls.names())}, got {value!r}"
            raise InvalidInputError(msg) from None

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every solver name, the default first."""
        return (DEFAULT_SOLVER.value, *(s.value for s in cls if s is not DEFAULT_SOLVER))


DEFAULT_SOLVER = Solver.BUNDLE
"""The solver `handeye solve DATASET` runs with no flags."""

ALL_METHODS = "all"
"""The method name that runs every closed-form method and takes the most central one."""


def parse_method(value: str | Method | None, *, where: str = "method") -> Method | None:
    """Parse a closed-form method name; `all` (or None) means every method, the most central."""
    if value is None or (isinstance(value, str) and value.strip().lower() == ALL_METHODS):
        return None
    return Method.parse(value, where=where)


@dataclass(frozen=True, slots=True, kw_only=True)
class CalibrationOptions:
    """How to calibrate (every front end builds one of these).

    Attributes:
        solver: Which estimate becomes the result.
        method: The closed-form method. With `opencv` / `robot-world` it is the result; with a
            refining solver it is the start. None: every method of the family runs and the one
            closest to their consensus is taken.
        bundle: Noise levels and switches of the bundle adjustment (`solver` bundle).
        workers: Detection threads.

    Raises:
        InvalidInputError: If the method belongs to the other closed-form family than the
            solver, or `workers` < 1.
    """

    solver: Solver = DEFAULT_SOLVER
    method: Method | None = None
    bundle: BundleOptions = field(default_factory=BundleOptions)
    workers: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "solver", Solver.parse(self.solver))
        object.__setattr__(self, "method", parse_method(self.method))
        family = self.solver.family
        if self.method is not None and family is not None and self.method.family is not family:
            msg = (
                f"method: {self.method.value} is a {self.method.family.value} method, but solver "
                f"{self.solver.value} takes {family.value} methods (or 'all')"
            )
            raise InvalidInputError(msg)
        if not isinstance(self.bundle, BundleOptions):
            msg = f"bundle: expected BundleOptions, got {type(self.bundle).__name__}"
            raise InvalidInputError(msg)
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            msg = f"workers: expected an integer >= 1, got {self.workers!r}"
            raise InvalidInputError(msg)

    @property
    def method_name(self) -> str:
        """The method as the user gives it: a method name or `all`."""
        return ALL_METHODS if self.method is None else self.method.value


DEFAULT_OPTIONS = CalibrationOptions()
"""What `handeye solve DATASET` runs with no flags."""


__all__ = [
    "ALL_METHODS",
    "DEFAULT_OPTIONS",
    "DEFAULT_SOLVER",
    "MIN_FRAMES",
    "CalibrationOptions",
    "NotEnoughFramesError",
    "Solver",
    "parse_method",
    "require_frames",
]
