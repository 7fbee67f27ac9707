"""Whether a calibration predicts what it did not see: held-out folds, cross-validation, verify.

- `folds.py`: the fold assignment and the one held-out loop both use;
- `crossval.py`: `cross_validate`, candidates scored on held-out frames (`handeye evaluate`);
- `verify.py`: `verify_heldout` and `verify_result`, predictions with a symptom table
  (`handeye verify`).
"""

from handeye.validation.crossval import (
    CANDIDATES,
    CLASSIC_CANDIDATES,
    DEFAULT_CANDIDATE,
    FORMAT_TAG,
    CrossValidation,
    SolverScore,
    candidate_options,
    cross_validate,
)
from handeye.validation.folds import fold_assignment
from handeye.validation.verify import (
    DEFAULT_FOLDS,
    FramePrediction,
    Symptom,
    Verification,
    verify_heldout,
    verify_result,
)

__all__ = [
    "CANDIDATES",
    "CLASSIC_CANDIDATES",
    "DEFAULT_CANDIDATE",
    "DEFAULT_FOLDS",
    "FORMAT_TAG",
    "CrossValidation",
    "FramePrediction",
    "SolverScore",
    "Symptom",
    "Verification",
    "candidate_options",
    "cross_validate",
    "fold_assignment",
    "verify_heldout",
    "verify_result",
]
