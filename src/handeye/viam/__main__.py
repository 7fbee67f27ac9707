"""`python -m handeye.viam SOCKET_PATH [--log-level=debug]`: the module viam-server starts."""

from __future__ import annotations

import asyncio
import logging

from viam import logging as viam_logging

import handeye.viam.module.service  # noqa: F401 - registers the models with the SDK
from handeye.viam.module.errors import answer_clean_errors
from handeye.viam.module.host import HandEyeModule
from handeye.viam.module.logs import forward_logs_on_module_loop


def main() -> None:
    """Serve the registered models on the socket viam-server passes."""
    core = logging.getLogger("handeye")
    viam_logging.addHandlers(core)
    core.setLevel(logging.INFO)
    forward_logs_on_module_loop()  # before the module connects to its parent
    answer_clean_errors()  # before the module builds its server
    asyncio.run(HandEyeModule.run_from_registry())  # type: ignore[no-untyped-call]  # SDK method lacks annotations


if __name__ == "__main__":
    main()
