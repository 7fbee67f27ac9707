"""Drive `python -m handeye.viam` as viam-server does (shared by the module-protocol tests).

`module_and_parent` starts the simulated parent and the module and sends Ready;
`add_tracker` adds the module's chessboard tracker (proxied back by the parent, as the server
does); `hand_eye_config` is the hand-eye service's ComponentConfig; `hand_eye_client` adds
the service and returns the SDK's generic-service client.

`StreamOrder` checks what viam-server checks of the module's connection (RFC 9113 section
5.1.1): every stream the module opens on a connection to the parent has a higher ID than the
ones before it. `cpu_load` keeps the machine's cores busy with spinning processes.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any

from h2.connection import H2Connection
from viam.proto.module import ModuleServiceStub
from viam.services.generic import GenericClient

from helpers.viam_parent import (
    ModuleProcess,
    ModuleTrackerProxy,
    ReadyRequest,
    SimParent,
    ValidateConfigRequest,
    add_request,
)
from helpers.viam_sim import (
    MOTION,
    TRACKER,
    SimCell,
    component_config,
    hand_eye_attributes,
    tracker_attributes,
)

TRACKER_API = "rdk:component:pose_tracker"
GENERIC_API = "rdk:service:generic"
HAND_EYE = "hand-eye"
DEPS = [
    "rdk:component:arm/arm",
    f"rdk:component:pose_tracker/{TRACKER}",
    f"rdk:service:motion/{MOTION}",
]
MODELS = [
    "handeye:calibration:camera_calibration",
    "handeye:calibration:charuco",
    "handeye:calibration:chessboard",
    "handeye:calibration:hand_eye_calibration",
]


@contextlib.asynccontextmanager
async def module_and_parent(
    cell: SimCell, *, extra_env: dict[str, str] | None = None
) -> AsyncIterator[tuple[SimParent, ModuleProcess, ModuleServiceStub, Path]]:
    """Start the parent and the module, send Ready; stop both afterwards."""
    # Unix socket paths are limited to ~100 characters: keep them short.
    folder = Path(tempfile.mkdtemp(prefix="he-", dir="/tmp"))
    parent = SimParent([cell.arm, cell.camera, cell.motion], folder / "parent.sock")
    await parent.start()
    module = ModuleProcess(folder / "module.sock", data_dir=folder / "data", extra_env=extra_env)
    try:
        stub = await module.connect()
        ready = await stub.Ready(ReadyRequest(parent_address=str(parent.path)))
        assert ready.ready
        assert sorted(m for handler in ready.handlermap.handlers for m in handler.models) == MODELS
        yield parent, module, stub, folder / "data"
    except BaseException:
        sys.stderr.write(f"--- module output ---\n{module.close()}\n")
        raise
    finally:
        module.close()
        await parent.stop()
        shutil.rmtree(folder, ignore_errors=True)


async def add_tracker(parent: SimParent, module: ModuleProcess, stub: ModuleServiceStub) -> None:
    config = component_config(
        TRACKER, TRACKER_API, "handeye:calibration:chessboard", tracker_attributes()
    )
    validated = await stub.ValidateConfig(ValidateConfigRequest(config=config))
    assert list(validated.dependencies) == ["cam"]
    await stub.AddResource(add_request(config, ["rdk:component:camera/cam"]))
    assert module.channel is not None
    parent.add(ModuleTrackerProxy(TRACKER, module.channel))


def hand_eye_config(cell: SimCell, **attrs: Any) -> Any:
    """The service's ComponentConfig: `hand_eye_attributes` with `attrs` (None drops a key)."""
    attributes = {k: v for k, v in hand_eye_attributes(cell, **attrs).items() if v is not None}
    return component_config(
        HAND_EYE, GENERIC_API, "handeye:calibration:hand_eye_calibration", attributes
    )


async def hand_eye_client(
    parent: SimParent, module: ModuleProcess, stub: ModuleServiceStub, cell: SimCell, **attrs: Any
) -> GenericClient:
    """Add the tracker and the hand-eye service configured with `attrs`; its client."""
    await add_tracker(parent, module, stub)
    deps = DEPS if attrs.get("motion") else DEPS[:2]
    await stub.AddResource(add_request(hand_eye_config(cell, **attrs), deps))
    assert module.channel is not None
    return GenericClient(HAND_EYE, module.channel)


class StreamOrder:
    """Record every stream a client opens on the parent's HTTP/2 connections.

    `violations` lists `(stream_id, highest_before)` for each stream whose ID was not higher
    than one already opened on its connection (the parent then closes the connection).
    """

    def __init__(self) -> None:
        self.opened = 0
        self.violations: list[tuple[int, int]] = []

    @contextlib.contextmanager
    def watching(self) -> Iterator[StreamOrder]:
        """Watch the server-side connections of this process while the block runs."""
        original = H2Connection._begin_new_stream
        order = self

        def begin(conn: H2Connection, stream_id: int, allowed_ids: Any) -> Any:
            if not conn.config.client_side and not conn._stream_id_is_outbound(stream_id):
                order.opened += 1
                if stream_id <= conn.highest_inbound_stream_id:
                    order.violations.append((stream_id, conn.highest_inbound_stream_id))
            return original(conn, stream_id, allowed_ids)

        H2Connection._begin_new_stream = begin  # type: ignore[method-assign]
        try:
            yield self
        finally:
            H2Connection._begin_new_stream = original  # type: ignore[method-assign]


@contextlib.contextmanager
def cpu_load(n_processes: int | None = None) -> Iterator[None]:
    """Keep `n_processes` (default: one per core) busy-looping processes running."""
    count = n_processes or os.cpu_count() or 2
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()


__all__ = [
    "DEPS",
    "GENERIC_API",
    "HAND_EYE",
    "TRACKER",
    "TRACKER_API",
    "StreamOrder",
    "add_tracker",
    "cpu_load",
    "hand_eye_client",
    "hand_eye_config",
    "module_and_parent",
]
