"""The folds of a held-out check: which frames each fit leaves out, and the one held-out loop."""

from __future__ import annotations

import numpy as np

from handeye._types import IntArray
from handeye.errors import InvalidInputError


def fold_assignment(n_frames: int, folds: int) -> IntArray:
    """Fold of every frame, `i mod folds`.

    Raises:
        InvalidInputError: If `folds` is not in 2 .. n_frames.
    """
    if not 2 <= folds <= n_frames:
        msg = f"cross-validation: expected 2 <= folds <= {n_frames} frames, got {folds}"
        raise InvalidInputError(msg)
    return np.asarray(np.arange(n_frames) % folds, dtype=np.int64)


__all__ = [
    "fold_assignment",
]
