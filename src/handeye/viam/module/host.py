"""The SDK's `Module` with the module's work-arounds for viam-sdk 0.85.1 (`python -m handeye.viam`).

- `start` records the module's main loop, from which every log record is sent to the parent
  (`handeye.viam.module.logs`: the SDK's own log thread races the module's calls on the
  parent connection, and the parent closes it);
- `validate_config` answers with the validator's own message (`handeye.viam.module.errors`,
  which also cleans the errors of every other call): no `<class 'type'>: ` prefix.
"""

from __future__ import annotations

import asyncio

from viam.module.module import Module
from viam.proto.module import ValidateConfigRequest, ValidateConfigResponse
from viam.resource.registry import Registry
from viam.resource.types import API, Model

from handeye.viam.module.errors import grpc_error
from handeye.viam.module.logs import set_module_loop


class HandEyeModule(Module):  # type: ignore[misc]  # the SDK's Module is untyped
    """`Module` that logs from its own loop and answers `validate_config` cleanly."""

    async def start(self) -> None:
        """Record the running loop as the module's, then serve (the SDK's `start`)."""
        set_module_loop(asyncio.get_running_loop())
        await super().start()  # type: ignore[no-untyped-call]  # the SDK's Module is untyped

    async def validate_config(self, request: ValidateConfigRequest) -> ValidateConfigResponse:
        """Run the model's validator; its error's message is the reply's.

        Raises:
            GRPCError: `INVALID_ARGUMENT` with the validator's message.
        """
        config = request.config
        validator = Registry.lookup_validator(
            API.from_string(config.api), Model.from_string(config.model)
        )
        try:
            required, optional = validator(config)
        except Exception as err:
            raise grpc_error(err) from err
        return ValidateConfigResponse(dependencies=required, optional_dependencies=optional)


__all__ = ["HandEyeModule"]
