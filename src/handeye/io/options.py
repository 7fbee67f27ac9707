"""Calibration options at the edges: one parser for CLI flags, Viam attributes and ROS parameters.

Every front end accepts the same option names, in the units a person types:

| key                 | unit / values                      | becomes                                |
|---------------------|------------------------------------|----------------------------------------|
| `solver`            | bundle, opencv, robot-world, ...   | `CalibrationOptions.solver`            |
| `method`            | TSAI ... LI, CALIB_* names, `all`  | `CalibrationOptions.method`            |
| `robot_noise_mm`    | mm per axis (None: estimated)      | `BundleOptions.robot_trans_noise_m`    |
| `robot_noise_deg`   | degrees per axis (None: estimated) | `BundleOptions.robot_rot_noise_rad`    |
| `pixel_noise_px`    | pixels (None: estimated)           | `BundleOptions.pixel_noise_px`         |
| `refine_intrinsics` | bool                               | `BundleOptions.refine_intrinsics`      |
| `keep_outliers`     | bool                               | `not BundleOptions.reject_outliers`    |
| `kinematics`        | auto, none, joint-offsets, dh      | `BundleOptions.kinematics`             |
| `target_scale_pct`  | % of the target's size, 1 sigma    | `BundleOptions.target_scale_std`       |
|                     | (None: 0.2, a printed target; 0:   |                                        |
|                     | exact)                             |                                        |
| `priors`            | `NAME=VALUE+-STD` strings or       | `BundleOptions.priors`                 |
|                     | `{"parameter", "value_m", "std_m"}`|                                        |
| `workers`           | detection threads, fold processes  | `CalibrationOptions.workers`           |

CLI flags are the kebab-case keys (`--robot-noise-mm`); Viam attributes and ROS parameters the
keys themselves (the CLI spells `priors` as the repeatable `--prior NAME=VALUE+-STD`: metres for
translations, degrees for rotations; `handeye.data.priors`). Millimetres and degrees are
converted here and nowhere else; the priors' own degrees in `handeye.data.priors`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from typing import Any

from handeye._arrays import checked_integer
from handeye.calibration import DEFAULT_SOLVER, CalibrationOptions, Solver, parse_method
from handeye.choices import KinematicsMode
from handeye.data.priors import (
    ParameterPrior,
    check_parameter_name,
    is_rotation,
    prior_from_dict,
    prior_keys,
    prior_to_dict,
    priors_from_dicts,
)
from handeye.errors import InvalidInputError
from handeye.solvers.bundle import TARGET_SCALE_STD, BundleOptions
from handeye.units import deg_from_rad, m_from_mm, mm_from_m, rad_from_deg

BUNDLE_KEYS = (
    "robot_noise_mm",
    "robot_noise_deg",
    "pixel_noise_px",
    "refine_intrinsics",
    "keep_outliers",
    "kinematics",
    "target_scale_pct",
    "priors",
)
"""Option keys that set the bundle adjustment."""

KINEMATICS_CHOICES = tuple(m.value for m in KinematicsMode)
"""Values of `kinematics` (`BundleOptions.kinematics`)."""

OPTION_KEYS = ("solver", "method", *BUNDLE_KEYS, "workers")
"""Every option key, in the order of the module docstring's table."""

Namer = Callable[[str], str]


def _plain(key: str) -> str:
    return key


def flag_name(key: str) -> str:
    """The command-line flag of an option key: `robot_noise_mm` -> `--robot-noise-mm`."""
    return "--" + key.replace("_", "-")


def _number(values: Mapping[str, Any], key: str, name: Namer, unit: str) -> float | None:
    value = values.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        msg = f"{name(key)}: expected a number in {unit} (or nothing: estimated), got {value!r}"
        raise InvalidInputError(msg)
    if value < 0 or (key == "pixel_noise_px" and value == 0):
        bound = "> 0" if key == "pixel_noise_px" else ">= 0"
        msg = f"{name(key)}: expected {bound} {unit}, got {value!r}"
        raise InvalidInputError(msg)
    return float(value)


def _flag(values: Mapping[str, Any], key: str, name: Namer) -> bool:
    value = values.get(key, False)
    if value is None:
        return False
    if not isinstance(value, bool):
        msg = f"{name(key)}: expected true or false, got {value!r}"
        raise InvalidInputError(msg)
    return value


def bundle_options_from_values(values: Mapping[str, Any], *, name: Namer = _plain) -> BundleOptions:
    """Bundle options from the edge keys (`BUNDLE_KEYS`; missing keys keep the defaults).

    Raises:
        InvalidInputError: Naming the key (as `name` spells it), the expectation and the value.
    """
    trans_mm = _number(values, "robot_noise_mm", name, "mm")
    rot_deg = _number(values, "robot_noise_deg", name, "degrees")
    return BundleOptions(
        pixel_noise_px=_number(values, "pixel_noise_px", name, "pixels"),
        robot_trans_noise_m=None if trans_mm is None else m_from_mm(trans_mm),
        robot_rot_noise_rad=None if rot_deg is None else rad_from_deg(rot_deg),
        refine_intrinsics=_flag(values, "refine_intrinsics", name),
        reject_outliers=not _flag(values, "keep_outliers", name),
        kinematics=_kinematics(values, name),
        target_scale_std=_scale_std(values, name),
        priors=priors_from_values(values.get("priors"), where=name("prior")),
    )


def _scale_std(values: Mapping[str, Any], name: Namer) -> float:
    pct = _number(values, "target_scale_pct", name, "% of the target's size")
    if pct is None:
        return TARGET_SCALE_STD
    if pct >= 100.0:
        msg = f"{name('target_scale_pct')}: expected a percentage below 100, got {pct!r}"
        raise InvalidInputError(msg)
    return pct / 100.0


def _kinematics(values: Mapping[str, Any], name: Namer) -> KinematicsMode:
    value = values.get("kinematics")
    if value is None:
        return KinematicsMode.AUTO
    return KinematicsMode.parse(value, where=name("kinematics"))


def options_from_values(
    values: Mapping[str, Any],
    *,
    name: Namer = _plain,
    default_solver: Solver = DEFAULT_SOLVER,
) -> CalibrationOptions:
    """Calibration options from the edge keys (`OPTION_KEYS`; unknown keys are ignored).

    Args:
        values: Flag values (`vars(args)`), Viam attributes or ROS parameters.
        name: How the front end spells a key in its messages (`flag_name` for the CLI).
        default_solver: The solver when `solver` is missing or None.

    Raises:
        InvalidInputError: Naming the key, the expectation and the value.
    """
    solver_value = values.get("solver")
    solver = (
        default_solver if solver_value is None else Solver.parse(solver_value, where=name("solver"))
    )
    workers = checked_integer(
        values.get("workers", 2), where=name("workers"), expected="an integer >= 1", minimum=1
    )
    try:
        return CalibrationOptions(
            solver=solver,
            method=parse_method(values.get("method"), where=name("method")),
            bundle=bundle_options_from_values(values, name=name),
            workers=workers,
        )
    except InvalidInputError as err:
        if err.field == "method":  # the options' own check, named as the edge names it
            msg = f"{name('method')}{str(err).removeprefix('method')}"
            raise InvalidInputError(msg, field=name("method")) from None
        raise


def options_to_values(options: CalibrationOptions) -> dict[str, Any]:
    """The edge keys of options (mm, degrees): what a result or a session records."""
    bundle = options.bundle
    return {
        "solver": options.solver.value,
        "method": options.method_name,
        "robot_noise_mm": None
        if bundle.robot_trans_noise_m is None
        else mm_from_m(bundle.robot_trans_noise_m),
        "robot_noise_deg": None
        if bundle.robot_rot_noise_rad is None
        else deg_from_rad(bundle.robot_rot_noise_rad),
        "pixel_noise_px": bundle.pixel_noise_px,
        "refine_intrinsics": bundle.refine_intrinsics,
        "keep_outliers": not bundle.reject_outliers,
        "kinematics": bundle.kinematics.value,
        "target_scale_pct": 100.0 * bundle.target_scale_std,
        "priors": [prior_to_dict(p) for p in bundle.priors],
        "workers": options.workers,
    }


_TEXT = re.compile(r"^\s*([A-Za-z_.]+)\s*=\s*([^+]*?)\s*\+-\s*(.*?)\s*$")


def prior_from_text(text: str, *, where: str = "--prior") -> ParameterPrior:
    """Parse `NAME=VALUE+-STD` (metres for translations, degrees for rotations).

    Raises:
        InvalidInputError: Naming `where`, the expected form and what was given.
    """
    match = _TEXT.match(str(text))
    if match is None:
        msg = (
            f"{where}: expected NAME=VALUE+-STD (e.g. base_T_target.translation_z=0.012+-0.0005, "
            f"metres; degrees for rotations), got {text!r}"
        )
        raise InvalidInputError(msg)
    name, value_text, std_text = match.groups()
    name = check_parameter_name(name, where=where)
    numbers = []
    for part, label in ((value_text, "VALUE"), (std_text, "STD")):
        try:
            numbers.append(float(part))
        except ValueError:
            msg = f"{where}: expected a number for {label} in {text!r}, got {part!r}"
            raise InvalidInputError(msg) from None
    value_key, std_key = prior_keys(is_rotation(name))
    return prior_from_dict(
        {"parameter": name, value_key: numbers[0], std_key: numbers[1]}, where=where
    )


def _prior_from_entry(entry: object, where: str) -> ParameterPrior:
    if isinstance(entry, str):
        return prior_from_text(entry, where=where)
    return prior_from_dict(entry, where=where)


def priors_from_values(values: object, *, where: str = "priors") -> tuple[ParameterPrior, ...]:
    """Priors from a list of objects (data set form) or `NAME=VALUE+-STD` strings (CLI form).

    Raises:
        InvalidInputError: For a malformed entry or two priors on one parameter.
    """
    return priors_from_dicts(values, where=where, read_entry=_prior_from_entry)


__all__ = [
    "BUNDLE_KEYS",
    "KINEMATICS_CHOICES",
    "OPTION_KEYS",
    "bundle_options_from_values",
    "flag_name",
    "options_from_values",
    "options_to_values",
    "prior_from_text",
    "priors_from_values",
]
