"""How to calibrate: the solver, the closed-form method, the bundle options, the frame rule.

`require_frames` (from `handeye.solvers.chain`) is the one frame-count rule.

`CalibrationOptions` is the one value every front end builds (CLI flags, Viam attributes, ROS
parameters, the Python facade; `handeye.io.options` converts their millimetres and degrees)
and `handeye.calibration.calibrate_dataset` takes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from handeye.choices import DEFAULT_SOLVER, Method, Solver
from handeye.errors import InvalidInputError, NotEnoughFramesError
from handeye.solvers.bundle import BundleOptions
from handeye.solvers.chain import MIN_FRAMES, require_frames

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
        workers: Detection threads (`handeye evaluate` also fits its folds in this many
            processes).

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
            raise InvalidInputError(msg, field="method")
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
