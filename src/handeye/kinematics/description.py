"""The arm named by a data set: a built-in model or a DH table (`"robot"` in `handeye.dataset/1`).

```
"robot": {"model": "ur5e"}
"robot": {"dh": [[a_m, alpha_rad, d_m, theta_offset_rad], ...],
          "convention": "standard" | "modified", "flange": 4x4 (optional)}
```

Conventions:
    Each DH row is (a, alpha, d, theta offset) in metres and radians, in the convention named
    (`handeye.kinematics.arm`: standard `Rz(theta) Tz(d) Tx(a) Rx(alpha)`, modified
    `Rx(alpha) Tx(a) Rz(theta) Tz(d)`); `flange` is the fixed transform after the last joint
    frame (identity when omitted). A DH table's joints are limited to +-2 pi.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from handeye.errors import InvalidInputError, prefixed_errors
from handeye.geometry import Pose
from handeye.kinematics.arm import ArmModel, DHConvention
from handeye.kinematics.models import arm_model

DH_JOINT_LIMIT_RAD = 2.0 * math.pi
"""Joint limit (both signs) of an arm given by its DH table."""

_KEYS = ("model", "dh", "convention", "flange")


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotDescription:
    """The arm of a data set: a built-in model name or a DH table.

    Attributes:
        model: A built-in model name (`handeye.kinematics.ArmName`), or None with `dh`.
            A model's `flange` replaces the model's own flange transform.
        dh: Rows (a_m, alpha_rad, d_m, theta_offset_rad), or None with `model`.
        convention: The DH convention of `dh`.
        flange: Fixed transform after the last joint frame (None: identity or the model's).
    """

    model: str | None = None
    dh: tuple[tuple[float, float, float, float], ...] | None = None
    convention: DHConvention = DHConvention.STANDARD
    flange: Pose | None = None

    def __post_init__(self) -> None:
        if (self.model is None) == (self.dh is None):
            msg = "robot: expected exactly one of 'model' or 'dh'"
            raise InvalidInputError(msg)
        if self.model is not None:
            arm_model(self.model)  # validates the name
        if self.dh is not None:
            rows = tuple(tuple(float(v) for v in row) for row in self.dh)
            if not rows or any(len(r) != 4 or not all(map(math.isfinite, r)) for r in rows):
                msg = (
                    "robot.dh: expected rows of 4 finite numbers [a_m, alpha_rad, d_m, "
                    f"theta_offset_rad], got {self.dh!r:.80}"
                )
                raise InvalidInputError(msg)
            object.__setattr__(self, "dh", rows)
        object.__setattr__(self, "convention", DHConvention(self.convention))

    @classmethod
    def of_model(cls, model: str | None) -> RobotDescription | None:
        """The built-in arm `model` (None when no model is named)."""
        return None if model is None else cls(model=model)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.arm().n_joints

    def arm(self) -> ArmModel:
        """The nominal kinematic model (what the controller computes `base_T_flange` with)."""
        if self.model is not None:
            model = arm_model(self.model)
            return model if self.flange is None else _with_flange(model, self.flange)
        rows = np.asarray(self.dh, dtype=np.float64)
        n = len(rows)
        return ArmModel(
            name="dh",
            convention=self.convention,
            a_m=rows[:, 0],
            alpha_rad=rows[:, 1],
            d_m=rows[:, 2],
            theta_offset_rad=rows[:, 3],
            joint_lower_rad=np.full(n, -DH_JOINT_LIMIT_RAD),
            joint_upper_rad=np.full(n, DH_JOINT_LIMIT_RAD),
            home_rad=np.zeros(n),
            flange=self.flange if self.flange is not None else Pose.identity(),
        )

    def as_dict(self) -> dict[str, Any]:
        """The data set's `robot` object."""
        out: dict[str, Any] = {}
        if self.model is not None:
            out["model"] = self.model
        else:
            out["dh"] = [list(r) for r in self.dh or ()]
            out["convention"] = self.convention.value
        if self.flange is not None:
            out["flange"] = self.flange.as_matrix().tolist()
        return out


def _with_flange(model: ArmModel, flange: Pose) -> ArmModel:
    return dataclasses.replace(model, flange=flange)


def robot_from_dict(data: Any, *, where: str = "robot") -> RobotDescription:
    """Parse the data set's `robot` object.

    Raises:
        InvalidInputError: Naming the field, the expectation and the value.
    """
    if not isinstance(data, Mapping):
        msg = f"{where}: expected an object with 'model' or 'dh', got {data!r:.60}"
        raise InvalidInputError(msg)
    unknown = [k for k in data if k not in _KEYS]
    if unknown:
        msg = f"{where}: unknown keys {unknown}; expected some of {list(_KEYS)}"
        raise InvalidInputError(msg)
    convention = data.get("convention", DHConvention.STANDARD.value)
    if convention not in [c.value for c in DHConvention]:
        msg = f"{where}.convention: expected 'standard' or 'modified', got {convention!r}"
        raise InvalidInputError(msg)
    model = data.get("model")
    flange = None
    if data.get("flange") is not None:
        try:
            flange = Pose.from_matrix(np.asarray(data["flange"], dtype=np.float64))
        except (InvalidInputError, ValueError, TypeError) as err:
            msg = f"{where}.flange: expected a 4x4 rigid transform in metres ({err})"
            raise InvalidInputError(msg) from None
    with prefixed_errors(where, catch=(TypeError, ValueError)):
        return RobotDescription(
            model=model, dh=data.get("dh"), convention=DHConvention(convention), flange=flange
        )


__all__ = ["DH_JOINT_LIMIT_RAD", "RobotDescription", "robot_from_dict"]
