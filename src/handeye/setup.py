"""The two hand-eye configurations."""

from __future__ import annotations

from enum import Enum

from handeye.errors import InvalidInputError


class Setup(str, Enum):
    """Where the camera is.

    EYE_IN_HAND: camera on the flange, target fixed in the world; solves `flange_T_camera`
    (and `base_T_target`). EYE_TO_HAND: camera fixed, target on the flange; solves
    `base_T_camera` (and `flange_T_target`).
    """

    EYE_IN_HAND = "eye-in-hand"
    EYE_TO_HAND = "eye-to-hand"

    @classmethod
    def parse(cls, value: str | Setup, *, where: str = "setup") -> Setup:
        """Parse a setup name, naming `where` in the error."""
        if isinstance(value, Setup):
            return value
        try:
            return cls(str(value))
        except ValueError:
            msg = f"{where}: expected 'eye-in-hand' or 'eye-to-hand', got {value!r}"
            raise InvalidInputError(msg) from None

    def require(self, given: Setup, *, where: str, because: str) -> None:
        """Raise unless `given` is this setup: `where: setup: expected <this> (because), got ...`.

        Args:
            given: The setup found in the input.
            where: What holds `given` (a file, a session, a data set).
            because: Why this setup is expected (e.g. "as the result was solved").
        """
        if given is not self:
            msg = f"{where}: setup: expected {self.value} ({because}), got {given.value}"
            raise InvalidInputError(msg)

    @property
    def mount_name(self) -> str:
        """Name of the solved camera mount: `flange_T_camera` or `base_T_camera`."""
        return "flange_T_camera" if self is Setup.EYE_IN_HAND else "base_T_camera"

    @property
    def target_name(self) -> str:
        """Name of the solved target pose: `base_T_target` or `flange_T_target`."""
        return "base_T_target" if self is Setup.EYE_IN_HAND else "flange_T_target"


__all__ = ["Setup"]
