"""Names a package imports on first use (PEP 562), and the old import paths of moved modules.

`lazy_attribute` serves a package `__getattr__`, to keep start-up light. `MOVED` maps the
module paths of the layout before 2026-12 to the modules that now hold their names: importing
an old path still works for one release (with a `DeprecationWarning` naming the new one), through
the finder `handeye/__init__.py` installs.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import types
import warnings
from collections.abc import Mapping, Sequence
from types import MappingProxyType


def lazy_attribute(package: str, modules: Mapping[str, str], name: str) -> object:
    """`name` from the module `modules[name]` names, imported now (for a package `__getattr__`).

    Raises:
        AttributeError: If `name` is not one of the package's lazy names.
    """
    if name in modules:
        return getattr(importlib.import_module(modules[name]), name)
    msg = f"module {package!r} has no attribute {name!r}"
    raise AttributeError(msg)


MOVED: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "handeye.setup": ("handeye.choices",),
        "handeye.diagnosis": ("handeye.findings",),
        "handeye.intrinsics": ("handeye.camera.intrinsics",),
        "handeye.streams": ("handeye.data.streams",),
        "handeye.dataset": (
            "handeye.data",
            "handeye.data.dataset",
            "handeye.data.codec",
            "handeye.data.folder",
            "handeye.choices",
        ),
        "handeye.pipeline": ("handeye.calibration.prepare",),
        "handeye.evaluation": ("handeye.validation.crossval", "handeye.validation.folds"),
        "handeye.verification": ("handeye.validation.verify",),
        "handeye.calibration.time_offset": (
            "handeye.solvers.time_offset",
            "handeye.calibration.prepare",
        ),
        "handeye.solvers.priors": ("handeye.data.priors", "handeye.io.options"),
        "handeye.kinematics.calibration": ("handeye.kinematics.corrections",),
        "handeye.io.export": ("handeye.io.exporters.urdf", "handeye.io.results"),
        "handeye.io.export_ros": ("handeye.io.exporters.ros", "handeye.io.importers.moveit"),
        "handeye.io.export_kinematics": ("handeye.io.exporters.kinematics",),
        "handeye.io.import_common": ("handeye.io.importers.common",),
        "handeye.io.import_industrial": ("handeye.io.importers.industrial",),
        "handeye.io.import_npz": ("handeye.io.importers.npz",),
        "handeye.io.import_rwhe": ("handeye.io.importers.rwhe",),
        "handeye.io.import_tabb": ("handeye.io.importers.tabb",),
        "handeye.io.streams": ("handeye.io.importers.streams",),
        "handeye.ros.node": ("handeye.cli.ros_capture",),
    }
)
"""Old module path -> the modules that now hold its public names, searched in order."""


def _forwarding_module(name: str, targets: Sequence[str]) -> types.ModuleType:
    """A module whose attributes are looked up in `targets` (imported on first use)."""
    module = types.ModuleType(name, f"Moved: use {' / '.join(targets)}.")

    def forward(attribute: str) -> object:
        for target in targets:
            found = importlib.import_module(target)
            if hasattr(found, attribute):
                return getattr(found, attribute)
        msg = f"module {name!r} (moved to {', '.join(targets)}) has no attribute {attribute!r}"
        raise AttributeError(msg)

    module.__getattr__ = forward  # type: ignore[method-assign]  # PEP 562 on a module object
    module.__all__ = sorted(  # type: ignore[attr-defined]
        {n for t in targets for n in getattr(importlib.import_module(t), "__all__", ())}
    )
    return module


class _MovedLoader(importlib.abc.Loader):
    def __init__(self, targets: Sequence[str]) -> None:
        self.targets = tuple(targets)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        warnings.warn(
            f"{spec.name} has moved to {' / '.join(self.targets)}; the old path goes in the "
            "next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return _forwarding_module(spec.name, self.targets)

    def exec_module(self, module: types.ModuleType) -> None:
        return None


class MovedModules(importlib.abc.MetaPathFinder):
    """Finds the old paths in `MOVED` (after every other finder has not found a file)."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        """A spec for an old module path, None for every other name."""
        targets = MOVED.get(fullname)
        if targets is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _MovedLoader(targets))


__all__ = ["MOVED", "MovedModules", "lazy_attribute"]
