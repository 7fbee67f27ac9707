"""The doctor's vocabulary: verdict levels, stable finding codes, findings.

Low in the core so that every stage can report a finding: the pipeline (a wrong board layout,
found while detecting) as well as the doctor (`handeye.calibration.doctor`, everything else).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from handeye.errors import InputMistakeError


class Level(str, Enum):
    """How sure the tool is that the result can be used: GOOD < CHECK < FAIL."""

    GOOD = "GOOD"
    CHECK = "CHECK"
    FAIL = "FAIL"

    @property
    def rank(self) -> int:
        """0, 1, 2 for GOOD, CHECK, FAIL."""
        return ("GOOD", "CHECK", "FAIL").index(self.value)


class Code(str, Enum):
    """Stable codes of the doctor's findings (module docstring)."""

    TARGET_SCALE = "target_scale"
    POSES_INVERTED = "poses_inverted"
    ROTATION_TRANSPOSED = "rotation_transposed"
    QUATERNION_ORDER = "quaternion_order"
    CAMERA_POSES_INVERTED = "camera_poses_inverted"
    UNITS_MILLIMETRES_AS_METRES = "units_mm_as_m"
    UNITS_METRES_AS_MILLIMETRES = "units_m_as_mm"
    SETUP_SWAPPED = "setup_swapped"
    PAIRING_SHIFTED = "pairing_shifted"
    PAIRING_SWAPPED = "pairing_swapped"
    DUPLICATE_FRAMES = "duplicate_frames"
    PATTERN_SIZE = "pattern_size"
    UNEXPLAINED_FIT = "unexplained_fit"
    TARGET_DICTIONARY = "target_dictionary"


@dataclass(frozen=True, slots=True, kw_only=True)
class Finding:
    """One thing the doctor found.

    Attributes:
        code: Stable code.
        level: CHECK or FAIL.
        message: What the data show, with the numbers.
        fix: What to change (the field or flag).
        frames: Data set indices of the frames concerned.
    """

    code: Code
    level: Level
    message: str
    fix: str
    frames: tuple[int, ...] = ()


def input_mistake(code: Code, message: str, *, fix: str) -> InputMistakeError:
    """The error for one FAIL finding: its message, and the finding for the doctor's report."""
    finding = Finding(code=code, level=Level.FAIL, message=message, fix=fix)
    return InputMistakeError(message, findings=(finding,))


def worst_level(findings: Sequence[Finding]) -> Level:
    """The highest level among findings (GOOD when there are none)."""
    return max((f.level for f in findings), key=lambda lv: lv.rank, default=Level.GOOD)


__all__ = ["Code", "Finding", "Level", "input_mistake", "worst_level"]
