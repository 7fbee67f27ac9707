"""Readers of Viam attribute values with the module's messages (expected versus given)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from handeye.errors import ConfigError, HandEyeError


def missing(name: str, *, expected: str) -> ConfigError:
    return ConfigError(f"Missing required {name} attribute. Expected {expected}, got none.")


def string(attrs: Mapping[str, Any], name: str, *, what: str) -> str:
    value = attrs.get(name)
    if value is None:
        raise missing(name, expected=what)
    if not isinstance(value, str) or not value.strip():
        msg = f"'{name}' must be a non-empty string ({what}), got {value!r}"
        raise ConfigError(msg)
    return value


def optional_string(attrs: Mapping[str, Any], name: str, *, what: str) -> str | None:
    value = attrs.get(name)
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip():
        msg = f"'{name}' must be a non-empty string ({what}), got {value!r}"
        raise ConfigError(msg)
    return value


def is_number(value: Any) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, int | float)
        and math.isfinite(float(value))
    )


def number(
    attrs: Mapping[str, Any],
    name: str,
    *,
    default: float | None,
    minimum: float | None = None,
    positive: bool = False,
    unit: str,
) -> float:
    value = attrs.get(name, default)
    if value is None:
        raise missing(name, expected=f"a number ({unit})")
    if not is_number(value):
        msg = f"'{name}' must be a number ({unit}), got {value!r}"
        raise ConfigError(msg)
    number = float(value)
    if positive and not number > 0.0:
        msg = f"'{name}' must be > 0 ({unit}), got {value!r}"
        raise ConfigError(msg)
    if minimum is not None and number < minimum:
        msg = f"'{name}' must be >= {minimum:g} ({unit}), got {value!r}"
        raise ConfigError(msg)
    return number


def integer(
    attrs: Mapping[str, Any], name: str, *, default: int | None, minimum: int, what: str
) -> int:
    value = attrs.get(name, default)
    if value is None:
        raise missing(name, expected=f"an integer ({what})")
    if not is_number(value) or not float(value).is_integer():
        msg = f"'{name}' must be an integer ({what}), got {value!r}"
        raise ConfigError(msg)
    if int(value) < minimum:
        msg = f"'{name}' must be >= {minimum} ({what}), got {value!r}"
        raise ConfigError(msg)
    return int(value)


def boolean(attrs: Mapping[str, Any], name: str, *, default: bool) -> bool:
    value = attrs.get(name, default)
    if not isinstance(value, bool):
        msg = f"'{name}' must be true or false, got {value!r}"
        raise ConfigError(msg)
    return value


def count_pair(attrs: Mapping[str, Any], name: str, *, what: str, minimum: int) -> tuple[int, int]:
    value = attrs.get(name)
    if value is None:
        raise missing(name, expected=f"a list of 2 integers ({what})")
    ok = (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(is_number(v) and float(v).is_integer() for v in value)
    )
    if not ok:
        msg = f"'{name}' must be a list of 2 integers ({what}), got {value!r}"
        raise ConfigError(msg)
    pair = (int(value[0]), int(value[1]))
    if min(pair) < minimum:
        msg = f"'{name}' must have both counts >= {minimum} ({what}), got {list(pair)}"
        raise ConfigError(msg)
    return pair


def as_config_error(err: HandEyeError, name: str) -> ConfigError:
    return ConfigError(f"'{name}': {err}")


__all__ = [
    "as_config_error",
    "boolean",
    "count_pair",
    "integer",
    "is_number",
    "missing",
    "number",
    "optional_string",
    "string",
]
