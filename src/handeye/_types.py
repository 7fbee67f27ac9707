"""Array aliases used in signatures (shapes in the comments)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Mat3 = NDArray[np.float64]  # (3, 3)
Mat4 = NDArray[np.float64]  # (4, 4)
Mat6 = NDArray[np.float64]  # (6, 6)
Vec3 = NDArray[np.float64]  # (3,)
Vector = NDArray[np.float64]  # (N,)
Points2 = NDArray[np.float64]  # (N, 2)
Points3 = NDArray[np.float64]  # (N, 3)
Image = NDArray[np.uint8]  # (H, W) or (H, W, 3)

__all__ = [
    "FloatArray",
    "Image",
    "IntArray",
    "Mat3",
    "Mat4",
    "Mat6",
    "Points2",
    "Points3",
    "Vec3",
    "Vector",
]
