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


__all__ = ["readonly"]
