"""Helpers shared by the target types: argument validation and image conversion."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from handeye._types import Image, IntArray
from handeye.errors import InvalidInputError

MAX_SIZE_M = 1.0
"""Largest square, marker or tag side accepted (metres); larger values are usually millimetres."""

MAX_GRID_COUNT = 1000
"""Largest number of squares, corners or tags along one side."""


def check_count_pair(value: Any, *, name: str, minimum: int) -> tuple[int, int]:
    """Validate a `(cols, rows)` pair of integers >= `minimum`."""
    try:
        cols, rows = value
    except (TypeError, ValueError):
        msg = f"{name}: expected a pair [cols, rows] of integers >= {minimum}, got {value!r}"
        raise InvalidInputError(msg) from None
    out = []
    for v in (cols, rows):
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            else:
                msg = (
                    f"{name}: expected a pair [cols, rows] of integers >= {minimum}, got {value!r}"
                )
                raise InvalidInputError(msg)
        if not minimum <= int(v) <= MAX_GRID_COUNT:
            msg = (
                f"{name}: expected a pair [cols, rows] of integers in {minimum}..{MAX_GRID_COUNT}, "
                f"got {list(value)!r}"
            )
            raise InvalidInputError(msg)
        out.append(int(v))
    return out[0], out[1]


def check_length_m(value: Any, *, name: str, allow_zero: bool = False) -> float:
    """Validate a length in metres: finite, positive (or zero), at most MAX_SIZE_M."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        msg = f"{name}: expected a length in metres (a number), got {value!r}"
        raise InvalidInputError(msg)
    v = float(value)
    low_ok = v >= 0.0 if allow_zero else v > 0.0
    if not math.isfinite(v) or not low_ok:
        bound = ">= 0" if allow_zero else "> 0"
        msg = f"{name}: expected a finite length {bound} m, got {value!r}"
        raise InvalidInputError(msg)
    if v > MAX_SIZE_M:
        msg = (
            f"{name}: expected metres (<= {MAX_SIZE_M:g} m), got {v:g}; "
            f"{v:g} mm is {v / 1000.0:g} m"
        )
        raise InvalidInputError(msg)
    return v


def check_ids(ids: Any, n: int) -> IntArray:
    """Validate corner ids (integers in 0 .. n - 1) and return them as int64, shape (N,)."""
    arr = np.asarray(ids)
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if not np.issubdtype(arr.dtype, np.integer):
        if np.issubdtype(arr.dtype, np.floating) and np.all(np.isfinite(arr)):
            if not np.all(arr == np.round(arr)):
                msg = f"corner ids: expected integers, got {arr.reshape(-1)[:5].tolist()}"
                raise InvalidInputError(msg)
        else:
            msg = f"corner ids: expected integers, got dtype {arr.dtype}"
            raise InvalidInputError(msg)
    out = arr.reshape(-1).astype(np.int64)
    bad = out[(out < 0) | (out >= n)]
    if bad.size:
        msg = f"corner ids: expected integers in 0..{n - 1}, got {bad[:5].tolist()}"
        raise InvalidInputError(msg)
    return out


def to_gray(image: Any) -> Image:
    """Return an 8-bit single-channel view or copy of a grey, BGR/RGB or BGRA image.

    Raises:
        InvalidInputError: If the array is not an 8-bit image of shape (H, W), (H, W, 1),
            (H, W, 3) or (H, W, 4).
    """
    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        msg = f"image: expected dtype uint8, got {arr.dtype}"
        raise InvalidInputError(msg)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim == 2:
        gray = arr
    elif arr.ndim == 3 and arr.shape[2] == 3:
        gray = cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_BGR2GRAY)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        gray = cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_BGRA2GRAY)
    else:
        msg = f"image: expected shape (H, W), (H, W, 3) or (H, W, 4), got {arr.shape}"
        raise InvalidInputError(msg)
    if gray.shape[0] < 8 or gray.shape[1] < 8:
        msg = f"image: expected at least 8x8 pixels, got {gray.shape[1]}x{gray.shape[0]}"
        raise InvalidInputError(msg)
    return np.ascontiguousarray(gray)


def fmt_m(value_m: float) -> str:
    """Format a length in metres compactly and exactly enough to round-trip (e.g. 0.025)."""
    return f"{value_m:.9g}"


__all__ = [
    "MAX_GRID_COUNT",
    "MAX_SIZE_M",
    "check_count_pair",
    "check_ids",
    "check_length_m",
    "fmt_m",
    "to_gray",
]
