"""Priors on single pose parameters of the solve: `base_T_target.translation_z = 0.012 +- 0.0005`.

A prior is a Gaussian term on one parameter of the mount or the target pose, in the frame of
that transform's parent. It fixes what the robot's motions leave undetermined (a SCARA arm's
rotations about one axis leave one translation along it open, `handeye.solvers.motion`) and
pulls, with its weight, where the data determine the parameter too. The bundle adjustment adds
it to its cost (`handeye.solvers.bundle`), so the reported standard deviations include it.

Conventions:
    Names are `<transform>.translation_x|y|z` or `<transform>.rotation_x|y|z`, transforms
    `flange_T_camera`, `base_T_target` (eye-in-hand) and `base_T_camera`, `flange_T_target`
    (eye-to-hand). `translation_k` is component k of the translation (metres, parent frame);
    `rotation_k` is component k of the rotation vector (axis times angle, radians, parent
    frame). The global parameter index of a name is that of the bundle's perturbation vector:
    mount `(w, v)` 0-5, target pose `(w, v)` 6-11.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from handeye.choices import Setup
from handeye.errors import InvalidInputError
from handeye.units import deg_from_rad, rad_from_deg

TRANSFORMS: dict[Setup, tuple[str, str]] = {
    Setup.EYE_IN_HAND: ("flange_T_camera", "base_T_target"),
    Setup.EYE_TO_HAND: ("base_T_camera", "flange_T_target"),
}
"""The (mount, target pose) transform names of each setup."""

QUANTITIES = ("rotation", "translation")
"""The two kinds of pose parameter, in the order of the perturbation vector `(w, v)`."""

AXES = ("x", "y", "z")

MAX_PRIOR_TRANSLATION_M = 10.0
"""A mount or target translation beyond this is not a robot cell's: the value is in millimetres."""
"""Axis suffixes of the parameter names."""


def _all_transforms() -> tuple[str, ...]:
    return tuple(name for pair in TRANSFORMS.values() for name in pair)


def parameter_names(setup: Setup) -> tuple[str, ...]:
    """Every parameter name of a setup, in global index order (mount first)."""
    return tuple(
        f"{transform}.{quantity}_{axis}"
        for transform in TRANSFORMS[setup]
        for quantity in QUANTITIES
        for axis in AXES
    )


def check_parameter_name(name: object, *, where: str = "parameter") -> str:
    """Refuse a name that is not `<transform>.translation|rotation_x|y|z`.

    Raises:
        InvalidInputError: Naming `where`, the expected form and what was given.
    """
    transform, _, rest = str(name).partition(".")
    quantity, _, axis = rest.rpartition("_")
    if (
        not isinstance(name, str)
        or transform not in _all_transforms()
        or quantity not in QUANTITIES
        or axis not in AXES
    ):
        msg = (
            f"{where}: expected <transform>.translation_x|y|z or <transform>.rotation_x|y|z "
            f"with transform one of {', '.join(_all_transforms())}, got {name!r}"
        )
        raise InvalidInputError(msg)
    return name


def parameter_index(setup: Setup, name: str, *, where: str = "parameter") -> int:
    """The global parameter index of a name (module docstring) in a setup.

    Raises:
        InvalidInputError: If the name is malformed or names a transform of the other setup.
    """
    check_parameter_name(name, where=where)
    names = parameter_names(setup)
    if name not in names:
        transform = name.partition(".")[0]
        msg = (
            f"{where}: {transform} is not solved in a {setup.value} calibration (it solves "
            f"{' and '.join(TRANSFORMS[setup])}), got {name!r}"
        )
        raise InvalidInputError(msg)
    return names.index(name)


def is_rotation(name: str) -> bool:
    """Whether a (valid) parameter name is a rotation component."""
    return name.partition(".")[2].startswith("rotation")


@dataclass(frozen=True, slots=True, kw_only=True)
class ParameterPrior:
    """A Gaussian prior on one pose parameter (module docstring).

    Attributes:
        parameter: The parameter's name, e.g. `base_T_target.translation_z`.
        value: Its prior mean: metres for translations, radians for rotations.
        std: Its standard deviation (> 0), same unit.

    Raises:
        InvalidInputError: If the name is malformed, the value is not finite or the standard
            deviation is missing, not finite or not positive.
    """

    parameter: str
    value: float
    std: float

    def __post_init__(self) -> None:
        check_parameter_name(self.parameter, where="prior parameter")
        for field_name in ("value", "std"):
            raw = getattr(self, field_name)
            if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
                msg = f"prior {self.parameter}: expected a finite {field_name}, got {raw!r}"
                raise InvalidInputError(msg)
            object.__setattr__(self, field_name, float(raw))
        if self.std <= 0.0:
            msg = f"prior {self.parameter}: expected std > 0, got {self.std!r}"
            raise InvalidInputError(msg)
        if not self.is_rotation:
            for field_name in ("value", "std"):
                value = getattr(self, field_name)
                if abs(value) > MAX_PRIOR_TRANSLATION_M:
                    msg = (
                        f"prior {self.parameter}: expected a {field_name} in metres (at most "
                        f"{MAX_PRIOR_TRANSLATION_M:g} m for a camera or target in a robot cell), "
                        f"got {value:g} m; if that is millimetres, it is {value / 1000.0:g} m"
                    )
                    raise InvalidInputError(msg, field=f"prior {self.parameter}")

    @property
    def is_rotation(self) -> bool:
        """Whether the prior is on a rotation component (radians)."""
        return is_rotation(self.parameter)


def prior_keys(rotation: bool) -> tuple[str, str]:
    """The value and std keys of a prior's document: degrees for rotations, else metres."""
    return ("value_deg", "std_deg") if rotation else ("value_m", "std_m")


def prior_from_dict(data: object, *, where: str = "priors[0]") -> ParameterPrior:
    """Parse `{"parameter": ..., "value_m": ..., "std_m": ...}` (rotations `value_deg`, `std_deg`).

    Raises:
        InvalidInputError: Naming `where` and the key: unknown parameter, a missing, non-finite
            or non-positive std, a value in the other unit, unknown keys.
    """
    if not isinstance(data, Mapping):
        msg = f"{where}: expected an object with parameter, value and std, got {data!r}"
        raise InvalidInputError(msg)
    name = check_parameter_name(data.get("parameter"), where=f"{where}.parameter")
    rotation = is_rotation(name)
    value_key, std_key = prior_keys(rotation)
    allowed = {"parameter", value_key, std_key}
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        msg = (
            f"{where}: expected keys parameter, {value_key}, {std_key} for {name} "
            f"({'degrees' if rotation else 'metres'}), got unknown {', '.join(unknown)}"
        )
        raise InvalidInputError(msg)
    for key in (value_key, std_key):
        raw = data.get(key)
        if raw is None:
            msg = f"{where}.{key}: missing; expected a number for the prior on {name}"
            raise InvalidInputError(msg)
        if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
            msg = f"{where}.{key}: expected a finite number, got {raw!r}"
            raise InvalidInputError(msg)
    value, std = float(data[value_key]), float(data[std_key])
    if std <= 0.0:
        msg = f"{where}.{std_key}: expected > 0, got {std!r}"
        raise InvalidInputError(msg)
    if rotation:
        value, std = rad_from_deg(value), rad_from_deg(std)
    return ParameterPrior(parameter=name, value=value, std=std)


def prior_to_dict(prior: ParameterPrior) -> dict[str, Any]:
    """The data set / result form of a prior (metres, or degrees for rotations)."""
    value_key, std_key = prior_keys(prior.is_rotation)
    if prior.is_rotation:
        return {
            "parameter": prior.parameter,
            value_key: deg_from_rad(prior.value),
            std_key: deg_from_rad(prior.std),
        }
    return {"parameter": prior.parameter, value_key: prior.value, std_key: prior.std}


def _entry_from_dict(entry: object, where: str) -> ParameterPrior:
    return prior_from_dict(entry, where=where)


def priors_from_dicts(
    values: object,
    *,
    where: str = "priors",
    read_entry: Callable[[object, str], ParameterPrior] = _entry_from_dict,
) -> tuple[ParameterPrior, ...]:
    """Priors from a list of objects (the data set's `priors`).

    Args:
        values: The list (None: no priors).
        where: Names the list in errors; entry `i` is `where[i]`.
        read_entry: Reads one entry, given it and its name (default: `prior_from_dict`).

    Raises:
        InvalidInputError: For a malformed entry or two priors on one parameter.
    """
    if values is None:
        return ()
    if isinstance(values, str | Mapping) or not isinstance(values, Sequence):
        msg = f"{where}: expected a list of priors, got {values!r}"
        raise InvalidInputError(msg)
    out = tuple(read_entry(v, f"{where}[{i}]") for i, v in enumerate(values))
    check_unique(out, where=where)
    return out


def merge_priors(
    base: tuple[ParameterPrior, ...], override: tuple[ParameterPrior, ...]
) -> tuple[ParameterPrior, ...]:
    """`base` with every prior of the same name replaced by `override`'s, the rest appended."""
    names = {p.parameter for p in override}
    return (*(p for p in base if p.parameter not in names), *override)


def check_unique(priors: tuple[ParameterPrior, ...], *, where: str = "priors") -> None:
    """Refuse two priors on the same parameter.

    Raises:
        InvalidInputError: Naming the repeated parameter.
    """
    seen: set[str] = set()
    for p in priors:
        if p.parameter in seen:
            msg = f"{where}: expected one prior per parameter, got {p.parameter} twice"
            raise InvalidInputError(msg)
        seen.add(p.parameter)


__all__ = [
    "AXES",
    "QUANTITIES",
    "TRANSFORMS",
    "ParameterPrior",
    "check_parameter_name",
    "check_unique",
    "is_rotation",
    "merge_priors",
    "parameter_index",
    "parameter_names",
    "prior_from_dict",
    "prior_keys",
    "prior_to_dict",
    "priors_from_dicts",
]
