"""Errors the module returns over gRPC: the message, without the SDK's decorations.

viam-sdk 0.85.1 answers an exception of any call to the module (`DoCommand`, `GetPoses`,
`AddResource`, ...) with `"<Class> - <message> - file_name='/abs/path.py' func_name=...
line_num=..."` (`viam.rpc.server._grpc_error_wrapper`, which wraps every handler of the
module's server), and one of `validate_config` with `"<class 'type'>: <message>"`.
`answer_clean_errors()` (called once by `python -m handeye.viam`, before the module builds
its server) makes the SDK wrap the handlers with `clean_errors` instead, and
`host.HandEyeModule.validate_config` answers with `grpc_error`: the message stands alone
(STYLE section 7), with a status that says what kind of failure it is, and a fix written for
the CLI (`--solver bundle`) in the attribute syntax (`reply.attribute_syntax`). In process
(the resources' own methods) the errors stay what they are.

| raised                                  | status                | message              |
|-----------------------------------------|-----------------------|----------------------|
| a `GRPCError`, a viam `ViamGRPCError`   | its own               | its own              |
| `ConfigError`, `InvalidInputError`      | `INVALID_ARGUMENT`    | the text             |
| another `HandEyeError`                  | `FAILED_PRECONDITION` | the text             |
| any other exception (a lost arm, a bug) | `UNKNOWN`             | `<Class>: <text>`    |

A `NotImplementedError` of `do_command` (`move_arm`) never gets here: the SDK's services
answer it as `UNIMPLEMENTED` themselves, and the SDK's client raises `NotImplementedError`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Coroutine
from typing import Any, ParamSpec, TypeVar

from grpclib import GRPCError, Status
from viam.errors import ViamGRPCError
from viam.rpc import server as sdk_server

from handeye.errors import ConfigError, HandEyeError, InvalidInputError
from handeye.viam.module.reply import attribute_syntax

P = ParamSpec("P")
R = TypeVar("R")


def grpc_error(err: BaseException) -> GRPCError:
    """The `GRPCError` the module answers `err` with (see the module docstring)."""
    if isinstance(err, GRPCError):
        return err
    if isinstance(err, ViamGRPCError):
        return err.grpc_error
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
    """Wrap an async gRPC handler so that it raises `grpc_error(err)` instead of `err`."""

    @functools.wraps(method)
    async def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return await method(*args, **kwargs)
        except GRPCError:
            raise
        except Exception as err:
            raise grpc_error(err) from err

    return wrapper


def answer_clean_errors() -> bool:
    """Make the SDK wrap the handlers of the servers it builds from now on with `clean_errors`.

    Returns:
        True if installed (False: this SDK has no wrapper to replace).
    """
    if not hasattr(sdk_server, "_grpc_error_wrapper"):
        return False
    sdk_server._grpc_error_wrapper = clean_errors  # type: ignore[assignment]  # SDK private, untyped
    return True


__all__ = ["answer_clean_errors", "clean_errors", "grpc_error"]
