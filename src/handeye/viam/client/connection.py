"""The workstation's connection to a Viam machine: address and API key, `RobotClient`.

Address and key come from `VIAM_MACHINE_ADDRESS`, `VIAM_MACHINE_API_KEY_ID`,
`VIAM_MACHINE_API_KEY`, or a `.env` file; the key is never printed, logged or stored. Used by
`handeye calibrate --viam`, `handeye touch-test` and `handeye capture-intrinsics`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from handeye.errors import ConfigError

ENV_ADDRESS = "VIAM_MACHINE_ADDRESS"
ENV_KEY_ID = "VIAM_MACHINE_API_KEY_ID"
ENV_KEY = "VIAM_MACHINE_API_KEY"
ENV_FILE = ".env"
LOCAL_PREFIXES = ("localhost", "127.", "0.0.0.0", "[::1]")
"""Addresses dialled directly (no WebRTC), like a module's parent."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Connection:
    """Where and how to connect (the key is kept out of repr)."""

    address: str
    api_key_id: str | None
    api_key: str | None

    def __repr__(self) -> str:
        key = "set" if self.api_key else "none"
        return (
            f"Connection(address={self.address!r}, api_key_id={self.api_key_id!r}, api_key={key})"
        )

    @property
    def is_local(self) -> bool:
        """A unix socket or a loopback address: dialled directly, without WebRTC."""
        return Path(self.address).is_socket() or self.address.startswith(LOCAL_PREFIXES)


def read_env_file(path: Path) -> dict[str, str]:
    """`KEY=VALUE` lines of a `.env` file (comments, `export` and quotes allowed)."""
    values: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        text = line.strip()
        if not text or text.startswith("#") or "=" not in text:
            continue
        key, _, value = text.removeprefix("export ").partition("=")
        value = value.strip()
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":
            value = value[1:-1]
        values[key.strip()] = value
    return values


def connection_from_env(*, search: Iterable[Path] = ()) -> Connection:
    """The machine address and API key from the environment, else the first `.env` found.

    Args:
        search: Folders whose `.env` is read (in order) for variables the environment lacks.

    Raises:
        ConfigError: If no address is set (the message names the variables, never values).
    """
    found: dict[str, str] = {}
    for folder in search:
        candidate = Path(folder) / ENV_FILE
        if candidate.is_file():
            for key, value in read_env_file(candidate).items():
                found.setdefault(key, value)
    values = {k: os.environ.get(k) or found.get(k) for k in (ENV_ADDRESS, ENV_KEY_ID, ENV_KEY)}
    if not values[ENV_ADDRESS]:
        msg = (
            f"{ENV_ADDRESS}: expected the machine address in the environment or a {ENV_FILE} "
            f"file (with {ENV_KEY_ID} and {ENV_KEY}), got none"
        )
        raise ConfigError(msg)
    if bool(values[ENV_KEY_ID]) != bool(values[ENV_KEY]):
        msg = f"{ENV_KEY_ID} and {ENV_KEY}: expected both or neither, got only one of them"
        raise ConfigError(msg)
    return Connection(
        address=str(values[ENV_ADDRESS]), api_key_id=values[ENV_KEY_ID], api_key=values[ENV_KEY]
    )


async def connect(connection: Connection) -> Any:
    """Open a `RobotClient` (direct dial for local addresses, else the SDK's default)."""
    from viam.robot.client import RobotClient
    from viam.rpc.dial import Credentials, DialOptions

    # The SDK's loggers print below ERROR to stdout, which carries the commands' results.
    options = RobotClient.Options(log_level=logging.ERROR)
    dial = DialOptions(disable_webrtc=connection.is_local, insecure=connection.is_local)
    if connection.api_key and connection.api_key_id:
        dial.credentials = Credentials(type="api-key", payload=connection.api_key)
        dial.auth_entity = connection.api_key_id
    options.dial_options = dial
    return await RobotClient.at_address(connection.address, options)


__all__ = [
    "ENV_ADDRESS",
    "ENV_FILE",
    "ENV_KEY",
    "ENV_KEY_ID",
    "LOCAL_PREFIXES",
    "Connection",
    "connect",
    "connection_from_env",
    "read_env_file",
]
