"""Errors the module returns over gRPC: the message, without the SDK's decorations.

viam-sdk 0.85.1 turns an exception of a `DoCommand`, `AddResource` or `ReconfigureResource`
into `"<Class> - <message> - file_name='/abs/path.py' func_name=... line_num=..."`, and one of
`validate_config` into `"<class 'type'>: <message>"`. A `GRPCError` passes through unchanged,
so the module raises one itself: the message stands alone (STYLE section 7), with a status
that says what kind of failure it is, and a fix written for the CLI (`--solver bundle`) in the
attribute syntax (`reply.attribute_syntax`).

| raised                                  | status                | message              |
|-----------------------------------------|-----------------------|----------------------|
| `ConfigError`, `InvalidInputError`      | `INVALID_ARGUMENT`    | the text             |
| another `HandEyeError`                  | `FAILED_PRECONDITION` | the text             |
| any other exception (a lost arm, a bug) | `UNKNOWN`             | `<Class>: <text>`    |

`NotImplementedError` (`move_arm`) is one of the others: the SDK's Python client turns an
`UNIMPLEMENTED` status into a `NotImplementedError` without the message.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Coroutine
from typing import Any, ParamSpec, TypeVar

from grpclib import GRPCError, Status

from handeye.errors import ConfigError, HandEyeError, InvalidInputError
from handeye.viam.module.reply import attribute_syntax

P = ParamSpec("P")
R = TypeVar("R")


def grpc_error(err: BaseException) -> GRPCError:
    """The `GRPCError` the module answers `err` with (see the module docstring)."""
    if isinstance(err, GRPCError):
        return err
    text = attribute_syntax(str(err))
    if isinstance(err, ConfigError | InvalidInputError):
        return GRPCError(Status.INVALID_ARGUMENT, text)
    if isinstance(err, HandEyeError):
        return GRPCError(Status.FAILED_PRECONDITION, text)
    return GRPCError(
        Status.UNKNOWN, f"{type(err).__name__}: {text}" if text else type(err).__name__
    )


def clean_errors(
    method: Callable[P, Coroutine[Any, Any, R]],
) -> Callable[P, Coroutine[Any, Any, R]]:
    """Decorate an async SDK entry point so that it raises `grpc_error(err)` instead of `err`."""

    @functools.wraps(method)
    async def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return await method(*args, **kwargs)
        except GRPCError:
            raise
        except Exception as err:
            raise grpc_error(err) from err

    return wrapper


__all__ = ["clean_errors", "grpc_error"]
