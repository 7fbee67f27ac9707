"""Names a package imports on first use (PEP 562 module `__getattr__`), to keep start-up light."""

from __future__ import annotations

import importlib
from collections.abc import Mapping


def lazy_attribute(package: str, modules: Mapping[str, str], name: str) -> object:
    """`name` from the module `modules[name]` names, imported now (for a package `__getattr__`).

    Raises:
        AttributeError: If `name` is not one of the package's lazy names.
    """
    if name in modules:
        return getattr(importlib.import_module(modules[name]), name)
    msg = f"module {package!r} has no attribute {name!r}"
    raise AttributeError(msg)


__all__ = ["lazy_attribute"]
