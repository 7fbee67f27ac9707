"""Module logs reach the parent from the module's own event loop (a viam-sdk 0.85 work-around).

viam-sdk 0.85.1 forwards every resource-logger record to the parent (`RobotService/Log`) from
a private event loop in its own thread, over the parent connection that the module's main
loop uses for its arm, camera and motion calls. grpclib's HTTP/2 connection is not
thread-safe: two threads opening streams on it can write a higher stream ID before a lower
one, and the parent (viam-server, RFC 9113 section 5.1.1) then closes the connection; the
module's next call fails with "StreamTerminatedError - Connection lost".

`forward_logs_on_module_loop()` (called once by `python -m handeye.viam`, before the module
connects to its parent) makes the SDK build `LoopModuleHandler` instead of its handler: the
same log entries, sent by a task on the module's main loop. `HandEyeModule.start` records
that loop (`set_module_loop`); a handler made before, or in a process without the module,
uses the loop that was running when it was made. Records from any thread (e.g. a
`run_calibration` worker) are handed to that loop with `call_soon_threadsafe`, so no two
calls to the parent ever race. Without either loop the SDK's own behaviour is kept.
"""

from __future__ import annotations

import asyncio
import logging
from datetime import datetime
from typing import Any

from viam import logging as viam_logging

_SDK_HANDLER: Any = getattr(viam_logging, "_ModuleHandler", None)
"""The SDK's module log handler class (None if a later SDK drops it: nothing to patch)."""

_MODULE_LOOP: list[asyncio.AbstractEventLoop] = []
"""The module's main loop, once `set_module_loop` recorded it (a one-element list)."""

Entry = tuple[str, str, datetime, str, str]


def set_module_loop(loop: asyncio.AbstractEventLoop) -> None:
    """Record the loop that owns the module's connection to its parent."""
    _MODULE_LOOP[:] = [loop]


def _entry(record: logging.LogRecord) -> Entry:
    """The SDK's log entry fields: (logger name, level, time, message, stack)."""
    name = record.name.replace(".", "/")
    message = f"{record.filename}:{record.lineno}\t{record.getMessage()}"
    stack = (
        f"exc_info: {record.exc_info}, exc_text: {record.exc_text}, stack_info: {record.stack_info}"
    )
    return name, record.levelname, datetime.fromtimestamp(record.created), message, stack


if _SDK_HANDLER is not None:

    class LoopModuleHandler(_SDK_HANDLER):  # type: ignore[misc, valid-type]  # SDK class, untyped
        """The SDK's module handler, sending each record from the module's main loop."""

        def __init__(self, parent: Any) -> None:
            super().__init__(parent)
            try:
                self._made_on: asyncio.AbstractEventLoop | None = asyncio.get_running_loop()
            except RuntimeError:
                self._made_on = None
            self._tasks: set[asyncio.Task[None]] = set()

        def emit(self, record: logging.LogRecord) -> None:
            loop = _MODULE_LOOP[0] if _MODULE_LOOP else self._made_on
            if loop is None:
                super().emit(record)
                return
            fields = _entry(record)
            try:
                loop.call_soon_threadsafe(self._start, fields)
            except RuntimeError:  # the loop is closed: the module is shutting down
                self._logger.log(record.levelno, fields[3])

        def _start(self, fields: Entry) -> None:
            task = asyncio.ensure_future(self._send(fields))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

        async def _send(self, fields: Entry) -> None:
            try:
                await self._parent.log(*fields)
            except Exception as err:  # the parent went away: log locally, never raise
                self._logger.warning("log to parent failed (%s): %s", err, fields[3])


def forward_logs_on_module_loop() -> bool:
    """Make the SDK's module log handlers send from the module's main loop.

    Returns:
        True if installed (False: this SDK has no module handler to replace).
    """
    if _SDK_HANDLER is None:
        return False
    viam_logging._ModuleHandler = LoopModuleHandler  # type: ignore[attr-defined, misc]  # SDK private
    return True


__all__ = ["forward_logs_on_module_loop", "set_module_loop"]
