"""Read-only array copies for frozen values (STYLE §5: arrays in results are read-only)."""

from __future__ import annotations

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


__all__ = ["checked_values", "readonly"]
