"""Read-only array copies for frozen values (STYLE §5) and the checks values share (STYLE §7)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray


def readonly(value: Any, dtype: Any = np.float64) -> NDArray[Any]:
    """Return a read-only copy of `value` as an array of `dtype`."""
    array = np.array(value, dtype=dtype, copy=True)
    array.setflags(write=False)
    return array


def checked_values(value: Any, *, size: int | None = None, name: str = "values") -> NDArray[Any]:
    """Return `value` flattened as a read-only float64 array of finite values.

    Raises:
        InvalidInputError: Naming `name`, if it has not `size` values or one is not finite.
    """
    from handeye.errors import InvalidInputError

    arr = np.array(value, dtype=np.float64, copy=True).reshape(-1)
    if size is not None and arr.shape != (size,):
        msg = f"{name}: expected {size} values, got {arr.size}"
        raise InvalidInputError(msg)
    if not np.all(np.isfinite(arr)):
        msg = f"{name}: expected finite values, got {arr.tolist()}"
        raise InvalidInputError(msg)
    arr.setflags(write=False)
    return arr


def checked_mapping(
    value: Any,
    *,
    where: str,
    expected: str = "an object",
    error: type[Exception] | None = None,
) -> Mapping[str, Any]:
    """Return `value` if it is a mapping (a JSON or YAML object).

    Args:
        value: The decoded value.
        where: What it is, named first in the message (e.g. "frame 3", "data set").
        expected: What was expected, in the message (default "an object").
        error: The error type (default `InvalidInputError`; `ConfigError` for attributes).

    Raises:
        InvalidInputError: `{where}: expected {expected}, got {type name}` (or `error`).
    """
    if not isinstance(value, Mapping):
        from handeye.errors import InvalidInputError

        msg = f"{where}: expected {expected}, got {type(value).__name__}"
        raise (error or InvalidInputError)(msg)
    return value


def checked_integer(value: Any, *, where: str, expected: str, minimum: int | None = None) -> int:
    """Return `value` if it is an `int` (not a bool), at least `minimum` when one is given.

    Raises:
        InvalidInputError: `{where}: expected {expected}, got {value!r}`.
    """
    if (
        isinstance(value, bool)
        or not isinstance(value, int)
        or (minimum is not None and value < minimum)
    ):
        from handeye.errors import InvalidInputError

        msg = f"{where}: expected {expected}, got {value!r}"
        raise InvalidInputError(msg)
    return value


__all__ = ["checked_integer", "checked_mapping", "checked_values", "readonly"]
