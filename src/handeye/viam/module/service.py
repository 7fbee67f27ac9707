"""The four Viam models (importing this module registers them with the Viam SDK).

| model                                   | API                          |
|-----------------------------------------|------------------------------|
| `handeye:calibration:chessboard`        | `rdk:component:pose_tracker` |
| `handeye:calibration:charuco`           | `rdk:component:pose_tracker` |
| `handeye:calibration:hand_eye_calibration` | `rdk:service:generic`     |
| `handeye:calibration:camera_calibration`   | `rdk:service:generic`     |

Each class parses its attributes once with its `AdapterConfig` (`validate_config` returns
the dependencies, `new` builds a configured resource: SDK 0.85 no longer calls
`reconfigure`, and a changed configuration makes the module re-create the resource).
Behaviour lives in `tracker`, `hand_eye` and `camcal`.
"""

from __future__ import annotations

import asyncio
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

from viam.components.pose_tracker import PoseTracker
from viam.proto.app.robot import ComponentConfig
from viam.proto.common import ResourceName
from viam.resource.base import ResourceBase
from viam.resource.easy_resource import EasyResource
from viam.resource.types import Model, ModelFamily
from viam.services.generic import Generic

from handeye.files import jsonable
from handeye.viam.module.camcal import calibrate_command
from handeye.viam.module.config import (
    CameraCalibrationConfig,
    CharucoConfig,
    ChessboardConfig,
)
from handeye.viam.module.hand_eye import HandEyeLogic
from handeye.viam.module.hand_eye_config import HandEyeConfig
from handeye.viam.module.tracker import CharucoLogic, TrackerLogic

FAMILY = ModelFamily("handeye", "calibration")
"""Namespace `handeye`, family `calibration`."""


class ChessboardTracker(TrackerLogic, PoseTracker, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Pose tracker of a chessboard: bodies `corner_0 .. corner_{n-1}`, board pose at corner_0."""

    MODEL: ClassVar[Model] = Model(FAMILY, "chessboard")

    @classmethod
    def new(
        cls, config: ComponentConfig, dependencies: Mapping[ResourceName, ResourceBase]
    ) -> ChessboardTracker:
        """Build a configured tracker (the module calls this for every (re)configuration)."""
        self = cls(config.name)
        self.configure(ChessboardConfig.from_struct(config.attributes), dependencies)
        return self

    @classmethod
    def validate_config(cls, config: ComponentConfig) -> tuple[Sequence[str], Sequence[str]]:
        """Check the attributes; the camera is the dependency."""
        return ChessboardConfig.from_struct(config.attributes).dependencies()


class CharucoTracker(CharucoLogic, PoseTracker, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Pose tracker of a ChArUco board (partial views allowed; bodies `corner_<id>`)."""

    MODEL: ClassVar[Model] = Model(FAMILY, "charuco")

    @classmethod
    def new(
        cls, config: ComponentConfig, dependencies: Mapping[ResourceName, ResourceBase]
    ) -> CharucoTracker:
        """Build a configured tracker."""
        self = cls(config.name)
        self.configure(CharucoConfig.from_struct(config.attributes), dependencies)
        return self

    @classmethod
    def validate_config(cls, config: ComponentConfig) -> tuple[Sequence[str], Sequence[str]]:
        """Check the attributes; the camera is the dependency."""
        return CharucoConfig.from_struct(config.attributes).dependencies()


class HandEyeCalibration(HandEyeLogic, Generic, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Hand-eye calibration service (eye-in-hand and eye-to-hand)."""

    MODEL: ClassVar[Model] = Model(FAMILY, "hand_eye_calibration")

    @classmethod
    def new(
        cls, config: ComponentConfig, dependencies: Mapping[ResourceName, ResourceBase]
    ) -> HandEyeCalibration:
        """Build a configured service."""
        self = cls(config.name)
        self.configure(HandEyeConfig.from_struct(config.attributes), dependencies)
        return self

    @classmethod
    def validate_config(cls, config: ComponentConfig) -> tuple[Sequence[str], Sequence[str]]:
        """Check the attributes; arm and pose tracker required, motion optional."""
        return HandEyeConfig.from_struct(config.attributes).dependencies()

    async def do_command(
        self,
        command: Mapping[str, Any],
        *,
        timeout: float | None = None,
        **kwargs: Any,
    ) -> Mapping[str, Any]:
        """Run one of the service's commands (see `handeye.viam.module.hand_eye`)."""
        return await self.handle(command)

    async def get_status(self, *, timeout: float | None = None, **kwargs: Any) -> Mapping[str, Any]:
        """Progress of the running (or last) calibration."""
        return self.status_reply()

    async def close(self) -> None:
        """Stop a running calibration at its next robot or camera call."""
        self.cancel()


class CameraCalibration(Generic, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Camera intrinsics from base64 chessboard images (`calibrate_camera`)."""

    MODEL: ClassVar[Model] = Model(FAMILY, "camera_calibration")
    settings: CameraCalibrationConfig

    @classmethod
    def new(
        cls, config: ComponentConfig, dependencies: Mapping[ResourceName, ResourceBase]
    ) -> CameraCalibration:
        """Build a configured service."""
        self = cls(config.name)
        self.settings = CameraCalibrationConfig.from_struct(config.attributes)
        return self

    @classmethod
    def validate_config(cls, config: ComponentConfig) -> tuple[Sequence[str], Sequence[str]]:
        """Check the attributes; no dependencies."""
        return CameraCalibrationConfig.from_struct(config.attributes).dependencies()

    async def do_command(
        self,
        command: Mapping[str, Any],
        *,
        timeout: float | None = None,
        **kwargs: Any,
    ) -> Mapping[str, Any]:
        """`{"calibrate_camera": {"images": [base64, ...]}}`; other commands are not supported.

        Raises:
            NotImplementedError: For any other command.
        """
        if "calibrate_camera" in command:
            reply = await asyncio.to_thread(
                calibrate_command, command["calibrate_camera"], self.settings.target(), self.logger
            )
            return jsonable(reply)  # type: ignore[no-any-return]
        msg = f"command not supported: {list(command)}; expected 'calibrate_camera'"
        raise NotImplementedError(msg)


MODELS = (ChessboardTracker, CharucoTracker, HandEyeCalibration, CameraCalibration)
"""Every model of the module."""

__all__ = [
    "FAMILY",
    "MODELS",
    "CameraCalibration",
    "CharucoTracker",
    "ChessboardTracker",
    "HandEyeCalibration",
]
