"""`python -m handeye.viam SOCKET_PATH [--log-level=debug]`: the module viam-server starts."""

from __future__ import annotations

import asyncio
import logging

from viam import logging as viam_logging
from viam.module.module import Module

import handeye.viam.module.service  # noqa: F401 - registers the models with the SDK


def main() -> None:
    """Serve the registered models on the socket viam-server passes."""
    core = logging.getLogger("handeye")
    viam_logging.addHandlers(core)
    core.setLevel(logging.INFO)
    asyncio.run(Module.run_from_registry())  # type: ignore[no-untyped-call]  # SDK method lacks annotations


if __name__ == "__main__":
    main()
