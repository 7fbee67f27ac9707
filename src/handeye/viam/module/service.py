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
    AdapterConfig,
    CameraCalibrationConfig,
    CharucoConfig,
    ChessboardConfig,
)
from handeye.viam.module.hand_eye import HandEyeLogic
from handeye.viam.module.hand_eye_config import HandEyeConfig
from handeye.viam.module.tracker import CharucoLogic, TrackerLogic

FAMILY = ModelFamily("handeye", "calibration")
"""Namespace `handeye`, family `calibration`."""


class Configured:
    """`new` and `validate_config` of a model whose attributes `SETTINGS` parses.

    SDK 0.85's `EasyResource.new` no longer configures: `new` builds the resource and
    `configure`s it with the parsed attributes (the module calls it for every configuration).
    """

    SETTINGS: ClassVar[type[AdapterConfig]]
    """Parses the model's attributes; the behaviour class provides `configure(settings, deps)`."""

    @classmethod
    def new(cls, config: ComponentConfig, dependencies: Mapping[ResourceName, ResourceBase]) -> Any:
        """Build a configured resource."""
        resource: Any = cls(config.name)  # type: ignore[call-arg]  # the SDK resource's __init__
        resource.configure(cls.SETTINGS.from_struct(config.attributes), dependencies)
        return resource

    @classmethod
    def validate_config(cls, config: ComponentConfig) -> tuple[Sequence[str], Sequence[str]]:
        """Check the attributes; return `(required, optional)` dependencies."""
        return cls.SETTINGS.from_struct(config.attributes).dependencies()


class ChessboardTracker(Configured, TrackerLogic, PoseTracker, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Pose tracker of a chessboard: bodies `corner_0 .. corner_{n-1}`, board pose at corner_0."""

    MODEL: ClassVar[Model] = Model(FAMILY, "chessboard")
    SETTINGS = ChessboardConfig


class CharucoTracker(Configured, CharucoLogic, PoseTracker, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Pose tracker of a ChArUco board (partial views allowed; bodies `corner_<id>`)."""

    MODEL: ClassVar[Model] = Model(FAMILY, "charuco")
    SETTINGS = CharucoConfig


class HandEyeCalibration(Configured, HandEyeLogic, Generic, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Hand-eye calibration service (eye-in-hand and eye-to-hand)."""

    MODEL: ClassVar[Model] = Model(FAMILY, "hand_eye_calibration")
    SETTINGS = HandEyeConfig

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


class CameraCalibration(Configured, Generic, EasyResource):  # type: ignore[misc, no-untyped-call]  # SDK: EasyResource is untyped, API is Final in the API class
    """Camera intrinsics from base64 chessboard images (`calibrate_camera`)."""

    MODEL: ClassVar[Model] = Model(FAMILY, "camera_calibration")
    SETTINGS = CameraCalibrationConfig
    settings: CameraCalibrationConfig

    def configure(self, settings: Any, dependencies: Mapping[Any, Any]) -> None:
        """Take the parsed attributes (no dependencies)."""
        self.settings = settings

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
    "Configured",
    "HandEyeCalibration",
]
