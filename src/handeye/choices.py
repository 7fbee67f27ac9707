"""Closed choices every layer names: which solver makes the result.

Kept in a module with no heavy imports, so that the command line can list the solvers in its
help without loading OpenCV or SciPy (`handeye --help` starts in a fraction of a second).
"""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING

from handeye.errors import InvalidInputError

if TYPE_CHECKING:
    from handeye.solvers.results import MethodFamily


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
        from handeye.solvers.results import MethodFamily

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

__all__ = ["DEFAULT_SOLVER", "Solver"]
