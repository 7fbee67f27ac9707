"""An in-test stand-in for viam-server: serves simulated resources and drives a module.

`SimParent` serves resources with the SDK's gRPC services on a unix socket (what the module
dials back after `Ready`), records the module's log lines, and can proxy resources that live
in the module (as viam-server does, so that a module's service can depend on a component of
the same module). `ModuleProcess` starts `python -m handeye.viam SOCKET` and talks to it with
the SDK's `ModuleService` stub.
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from grpclib.client import Channel
from grpclib.reflection.service import ServerReflection
from grpclib.server import Server as GRPCServer
from grpclib.server import Stream
from viam.components.pose_tracker import PoseTracker, PoseTrackerClient
from viam.proto.module import (
    AddResourceRequest,
    ModuleServiceStub,
    ReadyRequest,
    ReconfigureResourceRequest,
    RemoveResourceRequest,
    ValidateConfigRequest,
)
from viam.proto.robot import LogRequest, LogResponse
from viam.resource.manager import ResourceManager
from viam.resource.registry import Registry
from viam.resource.rpc_service_base import ResourceRPCServiceBase
from viam.robot.service import RobotService
from viam.rpc.server import _patch_mappings

REPO = Path(__file__).resolve().parents[2]


class _LoggingRobotService(RobotService):
    """The SDK's robot service plus `Log` (viam-server collects module logs this way)."""

    def __init__(self, manager: ResourceManager, logs: list[str]) -> None:
        super().__init__(manager=manager)
        self.logs = logs

    async def Log(self, stream: Stream[LogRequest, LogResponse]) -> None:
        request = await stream.recv_message()
        assert request is not None
        self.logs.extend(f"{e.level} {e.logger_name}: {e.message}" for e in request.logs)
        await stream.send_message(LogResponse())


class SimParent:
    """Serve `resources` on a unix socket at `path` with the SDK's services."""

    def __init__(self, resources: Sequence[Any], path: Path) -> None:
        self.path = path
        self.logs: list[str] = []
        self.manager = ResourceManager(list(resources))
        services: list[Any] = [_LoggingRobotService(self.manager, self.logs)]
        for registration in Registry.REGISTERED_APIS().values():
            if issubclass(registration.rpc_service, ResourceRPCServiceBase):
                services.append(registration.rpc_service(manager=self.manager))
        services = _patch_mappings(ServerReflection.extend(services))
        self._server = GRPCServer(services)

    def add(self, resource: Any) -> None:
        """Serve one more resource (e.g. a client proxying a module's resource)."""
        self.manager.register(resource)

    async def start(self) -> None:
        await self._server.start(path=str(self.path))

    async def stop(self) -> None:
        self._server.close()
        await self._server.wait_closed()


class ModuleProcess:
    """`python -m handeye.viam SOCKET` as viam-server runs it, plus a ModuleService stub."""

    def __init__(self, socket: Path, *, data_dir: Path, extra_env: dict[str, str] | None = None):
        self.socket = socket
        env = dict(os.environ)
        env["VIAM_MODULE_DATA"] = str(data_dir)
        env["VIAM_MODULE_NAME"] = "handeye-test"
        env["PYTHONPATH"] = str(REPO / "src")
        env["PYTHONFAULTHANDLER"] = "1"  # a crash leaves its traceback in the output
        env.update(extra_env or {})
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 - open while the module runs; close() closes it
        self.process = subprocess.Popen(
            [sys.executable, "-m", "handeye.viam", str(socket), "--log-level=info"],
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )
        self.channel: Channel | None = None
        self._closed_output: str | None = None

    async def connect(self, timeout_s: float = 30.0) -> ModuleServiceStub:
        """Wait for the socket, then return a stub."""
        deadline = asyncio.get_running_loop().time() + timeout_s
        while not self.socket.exists():
            if self.process.poll() is not None:
                msg = f"module exited with {self.process.returncode}: {self.output()}"
                raise RuntimeError(msg)
            if asyncio.get_running_loop().time() > deadline:
                msg = f"module socket {self.socket} did not appear: {self.output()}"
                raise TimeoutError(msg)
            await asyncio.sleep(0.05)
        self.channel = Channel(path=str(self.socket))
        return ModuleServiceStub(self.channel)

    def output(self) -> str:
        self._log.seek(0)
        text = self._log.read().decode(errors="replace")[-4000:]
        code = self.process.poll()
        return text if code is None else f"{text}\n(module exited with status {code})"

    def close(self) -> str:
        """Stop the module (once); return the tail of its output."""
        if self._closed_output is not None:
            return self._closed_output
        if self.channel is not None:
            self.channel.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        out = self.output()
        self._log.close()
        self._closed_output = out
        return out


class ModuleTrackerProxy(PoseTracker):
    """A pose tracker that lives in the module, served by the parent (viam-server does this).

    The SDK's clients expect their own metadata type, so calls are forwarded without the
    server stream's metadata.
    """

    def __init__(self, name: str, channel: Channel) -> None:
        super().__init__(name)
        self.client = PoseTrackerClient(name, channel)

    async def get_poses(
        self, body_names: list[str], *, extra: Any = None, timeout: Any = None, **kwargs: Any
    ) -> Any:
        return await self.client.get_poses(body_names, extra=extra, timeout=timeout)

    async def do_command(self, command: Any, *, timeout: Any = None, **kwargs: Any) -> Any:
        return await self.client.do_command(command, timeout=timeout)


def add_request(config: Any, dependencies: Sequence[str]) -> AddResourceRequest:
    return AddResourceRequest(config=config, dependencies=list(dependencies))


__all__ = [
    "AddResourceRequest",
    "ModuleProcess",
    "ModuleTrackerProxy",
    "ReadyRequest",
    "ReconfigureResourceRequest",
    "RemoveResourceRequest",
    "SimParent",
    "ValidateConfigRequest",
    "add_request",
]
