"""Attribute parsing shared by `validate_config` and the constructors: the base, trackers, camcal.

Each model's attributes are parsed once into a frozen `AdapterConfig` (`from_struct`); the
messages keep the viam-labs/opencv module's wording (so existing tooling recognises them)
and add what was expected and what was given. Units follow the attribute names: `*_mm`
millimetres, `*_deg` degrees, `*_seconds` seconds, joint positions in radians. The hand-eye
service's attributes are parsed in `handeye.viam.module.hand_eye_config`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from viam.utils import struct_to_dict

from handeye._arrays import checked_mapping
from handeye.camera import CameraModel
from handeye.errors import ConfigError, HandEyeError
from handeye.targets import Charuco, Chessboard, Target
from handeye.units import m_from_mm
from handeye.viam.convert import KEYS_DIST, KEYS_K, dist_from_opencv5
from handeye.viam.module._attrs import (
    as_config_error,
    boolean,
    count_pair,
    integer,
    is_number,
    missing,
    number,
    string,
)

C = TypeVar("C", bound="AdapterConfig")

DEFAULT_CHARUCO_DICTIONARY = "DICT_4X4_50"
"""The reference module's ChArUco default (handeye's own default differs)."""


# ---- the base ------------------------------------------------------------------------------


class AdapterConfig(ABC):
    """A model's parsed attributes (frozen); built once, used by validation and construction."""

    @classmethod
    @abstractmethod
    def from_attributes(cls: type[C], attributes: Mapping[str, Any]) -> C:
        """Parse and validate plain attributes (as `struct_to_dict` returns them).

        Raises:
            ConfigError: Naming the attribute, what was expected and what was given.
        """

    @classmethod
    def from_struct(cls: type[C], attributes: Any) -> C:
        """Parse `config.attributes` (a protobuf Struct) or an equivalent mapping.

        Raises:
            ConfigError: Naming the attribute, what was expected and what was given.
        """
        is_struct = hasattr(attributes, "DESCRIPTOR") and hasattr(attributes, "fields")
        attrs = struct_to_dict(attributes) if is_struct else attributes
        return cls.from_attributes(
            dict(checked_mapping(attrs, where="attributes", error=ConfigError))
        )

    @abstractmethod
    def dependencies(self) -> tuple[list[str], list[str]]:
        """Return `(required, optional)` dependency names, as `validate_config` does."""


# ---- trackers ------------------------------------------------------------------------------


def _intrinsics_block(
    block: Mapping[str, Any], name: str, keys: Sequence[str], unit: str
) -> Mapping[str, Any]:
    """One of `camera_intrinsics.K` / `.dist`, every key a number (the reference messages)."""
    values = block.get(name)
    names = "{" + ", ".join(keys) + "}"
    if not isinstance(values, Mapping):
        msg = f"Missing required {name} for camera intrinsics. Expected {names}{unit}, got {values!r}."
        raise ConfigError(msg)
    for key in keys:
        if values.get(key) is None:
            msg = (
                f"Missing required key {key} for {name} camera intrinsics. Expected a "
                f"number{unit}, got none."
            )
            raise ConfigError(msg)
        if not is_number(values[key]):
            msg = f"'camera_intrinsics.{name}.{key}' must be a number{unit}, got {values[key]!r}"
            raise ConfigError(msg)
    return values


def _intrinsics(attrs: Mapping[str, Any]) -> tuple[float, ...] | None:
    """`camera_intrinsics` -> (fx, fy, cx, cy, k1, k2, p1, p2, k3), validated."""
    block = attrs.get("camera_intrinsics")
    if block is None:
        return None
    if not isinstance(block, Mapping):
        msg = (
            "'camera_intrinsics' must be a dict with K {fx, fy, cx, cy} and dist "
            f"{{k1, k2, k3, p1, p2}}, got {block!r}"
        )
        raise ConfigError(msg)
    k = _intrinsics_block(block, "K", KEYS_K, " (pixels)")
    for key in ("fx", "fy"):
        if float(k[key]) <= 0.0:
            msg = f"'camera_intrinsics.K.{key}' must be > 0 (pixels), got {k[key]!r}"
            raise ConfigError(msg)
    dist = _intrinsics_block(block, "dist", KEYS_DIST, "")
    return tuple(float(k[key]) for key in KEYS_K) + tuple(
        float(dist[key]) for key in ("k1", "k2", "p1", "p2", "k3")
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackerConfig(AdapterConfig):
    """Attributes shared by the chessboard and ChArUco pose trackers.

    Attributes:
        camera_name: The camera whose images are searched.
        intrinsics: `camera_intrinsics` as (fx, fy, cx, cy, k1, k2, p1, p2, k3), or None to
            ask the camera.
    """

    camera_name: str
    intrinsics: tuple[float, ...] | None

    def target(self) -> Target:
        """The calibration target these attributes describe."""
        raise NotImplementedError

    def camera_model(self, width: int, height: int) -> CameraModel | None:
        """The configured intrinsics at an image size, or None when not configured."""
        if self.intrinsics is None:
            return None
        fx, fy, cx, cy, k1, k2, p1, p2, k3 = self.intrinsics
        return CameraModel.from_focal(
            width, height, fx, fy, cx, cy, dist=dist_from_opencv5(k1, k2, p1, p2, k3)
        )

    def dependencies(self) -> tuple[list[str], list[str]]:
        """The camera is the only dependency."""
        return [self.camera_name], []


@dataclass(frozen=True, slots=True, kw_only=True)
class ChessboardConfig(TrackerConfig):
    """`handeye:calibration:chessboard` attributes.

    Attributes:
        board: The chessboard of `pattern_size` (inner corners, OpenCV's `patternSize`) and
            `square_size_mm` (metres inside).
    """

    board: Chessboard

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> ChessboardConfig:
        """Parse the chessboard tracker's attributes."""
        camera = string(attributes, "camera_name", what="the camera component's name")
        return cls(
            camera_name=camera, intrinsics=_intrinsics(attributes), board=_chessboard(attributes)
        )

    def target(self) -> Chessboard:
        """The chessboard."""
        return self.board


def _chessboard(attributes: Mapping[str, Any]) -> Chessboard:
    pattern = count_pair(
        attributes, "pattern_size", what="inner corners [columns, rows]", minimum=2
    )
    square_mm = number(
        attributes, "square_size_mm", default=None, positive=True, unit="millimetres"
    )
    try:
        return Chessboard(pattern, m_from_mm(square_mm))
    except HandEyeError as err:
        raise as_config_error(err, "pattern_size") from None


@dataclass(frozen=True, slots=True, kw_only=True)
class CharucoConfig(TrackerConfig):
    """`handeye:calibration:charuco` attributes (the reference module's ChArUco names).

    Attributes:
        board: The ChArUco board of `squares_x`, `squares_y`, `square_size_mm`,
            `marker_size_mm` (< `square_size_mm`), `dictionary` and `legacy_pattern` (boards
            made by OpenCV before 4.6, and calib.io); metres inside.
    """

    board: Charuco

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> CharucoConfig:
        """Parse the ChArUco tracker's attributes."""
        camera = string(attributes, "camera_name", what="the camera component's name")
        for name in ("squares_x", "squares_y", "square_size_mm", "marker_size_mm"):
            if attributes.get(name) is None:
                unit = "squares" if name.startswith("squares") else "millimetres"
                raise missing(name, expected=f"a number ({unit})")
        squares_x = integer(attributes, "squares_x", default=None, minimum=2, what="squares")
        squares_y = integer(attributes, "squares_y", default=None, minimum=2, what="squares")
        square_mm = number(attributes, "square_size_mm", default=None, positive=True, unit="mm")
        marker_mm = number(attributes, "marker_size_mm", default=None, positive=True, unit="mm")
        if marker_mm >= square_mm:
            msg = (
                f"marker_size_mm must be smaller than square_size_mm. Expected < {square_mm:g} "
                f"mm, got {marker_mm:g} mm."
            )
            raise ConfigError(msg)
        dictionary = attributes.get("dictionary", DEFAULT_CHARUCO_DICTIONARY)
        if not isinstance(dictionary, str):
            msg = f"Unknown ArUco dictionary {dictionary!r}. Expected a name such as 'DICT_4X4_50'."
            raise ConfigError(msg)
        try:
            board = Charuco(
                (squares_x, squares_y),
                m_from_mm(square_mm),
                m_from_mm(marker_mm),
                dictionary=dictionary,
                legacy_pattern=boolean(attributes, "legacy_pattern", default=False),
            )
        except HandEyeError as err:
            name = "dictionary" if "dictionary" in str(err) else "squares_x"
            raise as_config_error(err, name) from None
        return cls(camera_name=camera, intrinsics=_intrinsics(attributes), board=board)

    def target(self) -> Charuco:
        """The ChArUco board."""
        return self.board


# ---- camera calibration --------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraCalibrationConfig(AdapterConfig):
    """`handeye:calibration:camera_calibration` attributes.

    Attributes:
        board: The chessboard of `pattern_size` and `square_size_mm` (metres inside).
    """

    board: Chessboard

    @classmethod
    def from_attributes(cls, attributes: Mapping[str, Any]) -> CameraCalibrationConfig:
        """Parse the camera calibration service's attributes."""
        return cls(board=_chessboard(attributes))

    def target(self) -> Chessboard:
        """The chessboard."""
        return self.board

    def dependencies(self) -> tuple[list[str], list[str]]:
        """No dependencies."""
        return [], []


__all__ = [
    "DEFAULT_CHARUCO_DICTIONARY",
    "AdapterConfig",
    "CameraCalibrationConfig",
    "CharucoConfig",
    "ChessboardConfig",
    "TrackerConfig",
]
