"""A stopping rule for capture sessions: stop once the data set kept so far is good enough.

The engine (`handeye.session.engine`) asks its `StopRule` after every kept frame whether the
session may stop; the rule looks at the session folder (a valid data set at every moment) and
answers with a `GoalCheck`. The engine records the rule (`session.json` `stop_when`) and its
last answer (`goal_check`) and stops with status `goal-reached` when the answer says so.

The rule that ships is `handeye.calibration.stopping.SigmaStopRule` (the predicted 1-sigma of
the mount against `--until-sigma-mm` / `--until-sigma-deg`); the engine knows only this
protocol, so the capture layer does not depend on the solvers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Protocol

from handeye.errors import InvalidInputError


@dataclass(frozen=True, slots=True, kw_only=True)
class GoalCheck:
    """One answer of a stopping rule.

    Attributes:
        n_frames: Frames of the data set the answer is about.
        reached: True when the session may stop.
        summary: One line for people (what was measured against what was asked).
        values: The measured numbers, JSON-able (recorded in `session.json`).
    """

    n_frames: int
    reached: bool
    summary: str
    values: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", MappingProxyType(dict(self.values)))

    def as_dict(self) -> dict[str, Any]:
        """The `goal_check` block of `session.json`."""
        return {
            "n_frames": self.n_frames,
            "reached": self.reached,
            "summary": self.summary,
            **dict(self.values),
        }

    @classmethod
    def from_dict(cls, data: Any, *, where: str) -> GoalCheck:
        """Read a `goal_check` block.

        Raises:
            InvalidInputError: Naming the field when the block is malformed.
        """
        if not isinstance(data, Mapping):
            msg = f"{where}: expected an object, got {type(data).__name__}"
            raise InvalidInputError(msg)
        n, reached = data.get("n_frames"), data.get("reached")
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            msg = f"{where}: n_frames: expected an integer >= 0, got {n!r}"
            raise InvalidInputError(msg)
        if not isinstance(reached, bool):
            msg = f"{where}: reached: expected true or false, got {reached!r}"
            raise InvalidInputError(msg)
        values = {k: v for k, v in data.items() if k not in ("n_frames", "reached", "summary")}
        return cls(n_frames=n, reached=reached, summary=str(data.get("summary", "")), values=values)


class StopRule(Protocol):
    """What the engine asks after each kept frame."""

    @property
    def min_frames(self) -> int:
        """Frames below which the rule is not asked (it cannot judge fewer)."""
        ...

    def as_dict(self) -> dict[str, Any]:
        """The rule's settings, JSON-able (the `stop_when` block of `session.json`)."""
        ...

    def check(self, folder: Path) -> GoalCheck:
        """Judge the data set in the session folder as it is now."""
        ...


__all__ = [
    "GoalCheck",
    "StopRule",
]
