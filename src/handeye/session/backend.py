"""A capture backend: a cell the engine runs on and can re-create from its session's meta.

The simulator (`handeye.sim.backend.SimBackend`), a Viam machine
(`handeye.viam.client.backend.ViamBackend`) and ROS (`handeye.ros.capture.RosBackend`) each
bundle a robot, an observer, a plan and the settings of their cell. `start_capture` and
`resume_capture` run the engine on one; `handeye calibrate` re-creates the backend a session
folder names (`meta["backend"]`) to resume it, whichever front end wrote the folder.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any, Protocol

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.kinematics import RobotDescription
from handeye.session.devices import Robot
from handeye.session.engine import SessionCallback, SessionResult, resume_session, run_session
from handeye.session.goal import StopRule
from handeye.session.observers import Observer
from handeye.session.plan import PlanEntry
from handeye.session.state import CaptureSettings, read_state


class Backend(Protocol):
    """What the engine needs from a cell, and what re-creates it (`meta`)."""

    @property
    def robot(self) -> Robot:
        """The arm."""
        ...

    @property
    def observer(self) -> Observer:
        """Images checked for the target, or a pose tracker."""
        ...

    @property
    def setup(self) -> Setup:
        """Eye-in-hand or eye-to-hand."""
        ...

    @property
    def robot_description(self) -> RobotDescription | None:
        """The arm's kinematics when known (stored as the data set's `robot`)."""
        ...

    @property
    def settings(self) -> CaptureSettings:
        """Settling and camera retries."""
        ...

    @property
    def replays_plan(self) -> bool:
        """True when `plan` gives the same entries on every call (False: made as it goes)."""
        ...

    def plan(self, *, max_attempts: int | None) -> Iterable[PlanEntry]:
        """The plan (from its start when `replays_plan`)."""
        ...

    def meta(self) -> dict[str, Any]:
        """JSON block for `session.json`: `{"backend": NAME, ...}` that re-creates the backend."""
        ...

    def dataset_meta(self) -> dict[str, Any]:
        """JSON block merged into the data set's `meta`."""
        ...

    def describe(self) -> str:
        """One line about the cell (no secrets)."""
        ...

    def close(self) -> None:
        """Release the connection (if any)."""
        ...


def start_capture(
    backend: Backend,
    folder: Path | str,
    *,
    n_poses: int | None,
    max_attempts: int | None,
    progress: SessionCallback | None = None,
    meta: Mapping[str, Any] | None = None,
    sleep: Callable[[float], None] = time.sleep,
    stop_rule: StopRule | None = None,
    plan: Iterable[PlanEntry] | None = None,
) -> SessionResult:
    """Run a new session on a backend into `folder` (`meta` adds to the backend's own).

    `plan` replaces the backend's own (an adaptive plan, `handeye.planning.adaptive`).
    """
    return run_session(
        backend.robot,
        backend.observer,
        backend.plan(max_attempts=max_attempts) if plan is None else plan,
        setup=backend.setup,
        folder=folder,
        n_poses=n_poses,
        max_attempts=max_attempts,
        settings=backend.settings,
        robot_description=backend.robot_description,
        progress=progress,
        sleep=sleep,
        meta={**backend.meta(), **(meta or {})},
        dataset_meta=backend.dataset_meta(),
        stop_rule=stop_rule,
    )


def resume_capture(
    backend: Backend,
    folder: Path | str,
    *,
    n_poses: int | None = None,
    max_attempts: int | None = None,
    progress: SessionCallback | None = None,
    sleep: Callable[[float], None] = time.sleep,
    stop_rule: StopRule | None = None,
    plan: Iterable[PlanEntry] | None = None,
) -> SessionResult:
    """Continue the session in `folder` on a backend (limits None: as stored).

    `plan` replaces the backend's own; it is made as it goes (only the entries still to try).
    """
    stored = read_state(folder).max_attempts
    own = plan is None
    return resume_session(
        folder,
        backend.robot,
        backend.observer,
        backend.plan(max_attempts=stored if max_attempts is None else max_attempts)
        if plan is None
        else plan,
        replay=backend.replays_plan and own,
        n_poses=n_poses,
        max_attempts=max_attempts,
        progress=progress,
        sleep=sleep,
        stop_rule=stop_rule,
    )


BACKENDS: Mapping[str, str] = MappingProxyType(
    {
        "sim": "handeye.sim.backend:SimBackend",
        "viam": "handeye.viam.client.backend:ViamBackend",
        "ros": "handeye.ros.capture:RosBackend",
    }
)
"""Backend name (`meta.backend` in `session.json`) -> `module:Class` with a `from_meta(meta, *,
where)` constructor. Names, not imports: the session layer loads no front end until a session
asks for it.

Optional backend members the command uses when present: `default_n_poses` /
`default_max_attempts`, `solver` / `method` (preferences for the solve).
"""


def backend_from_meta(meta: Mapping[str, Any], *, where: str) -> Backend:
    """Re-create the backend a session's meta names (`meta["backend"]`).

    Raises:
        InvalidInputError: If the backend name is unknown.
    """
    name = meta.get("backend")
    if name not in BACKENDS:
        known = ", ".join(sorted(BACKENDS))
        msg = f"{where}: meta.backend: expected one of {known}, got {name!r}"
        raise InvalidInputError(msg)
    module, _, cls = BACKENDS[str(name)].partition(":")
    backend: Backend = getattr(importlib.import_module(module), cls).from_meta(meta, where=where)
    return backend


__all__ = [
    "BACKENDS",
    "Backend",
    "resume_capture",
    "start_capture",
]
