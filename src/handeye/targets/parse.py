"""Targets from the data set format's target objects, JSON files and short command-line forms.

Short forms (lengths in metres):

    chessboard:COLSxROWS:SQUARE_M                          chessboard:9x6:0.025
    charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICTIONARY][:legacy]
                                                           charuco:12x9:0.06:0.045:DICT_5X5_100
    aprilgrid:COLSxROWS:TAG_M:SPACING_M[:FAMILY]           aprilgrid:6x6:0.04:0.012

COLSxROWS counts inner corners for a chessboard, squares for ChArUco and tags for an AprilGrid.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from handeye._arrays import checked_mapping
from handeye.errors import InvalidInputError
from handeye.targets._common import fmt_m
from handeye.targets.aprilgrid import DEFAULT_FAMILY, AprilGrid
from handeye.targets.base import Target
from handeye.targets.charuco import DEFAULT_DICTIONARY, Charuco
from handeye.targets.chessboard import Chessboard

TARGET_TYPES = ("chessboard", "charuco", "aprilgrid")
"""Values of the `type` field."""

_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "chessboard": (("inner_corners", "square_size_m"), ()),
    "charuco": (("squares", "square_size_m", "marker_size_m", "dictionary"), ("legacy_pattern",)),
    "aprilgrid": (("tags", "tag_size_m", "tag_spacing_m"), ("family",)),
}
"""Required and optional keys of each target object (besides `type`)."""

SHORT_FORMS = (
    "chessboard:COLSxROWS:SQUARE_M",
    "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICTIONARY][:legacy]",
    "aprilgrid:COLSxROWS:TAG_M:SPACING_M[:FAMILY]",
)

_GRID = re.compile(r"^\s*(\d+)\s*[xX*]\s*(\d+)\s*$")


def target_from_dict(data: Any, *, where: str = "target") -> Target:
    """Build a target from the data set format's target object.

    Args:
        data: A mapping such as {"type": "chessboard", "inner_corners": [9, 6],
            "square_size_m": 0.025}.
        where: Name of the object in error messages (e.g. "dataset.json: target").

    Returns:
        A Chessboard, Charuco or AprilGrid.

    Raises:
        InvalidInputError: If the type is unknown, a key is missing or unknown, or a value is
            invalid; the message names the field.
    """
    data = checked_mapping(data, where=where, expected="an object with a 'type' field")
    kind = data.get("type")
    if kind not in _KEYS:
        allowed = ", ".join(repr(t) for t in TARGET_TYPES)
        msg = f"{where}.type: expected one of {allowed}, got {kind!r}"
        raise InvalidInputError(msg)
    required, optional = _KEYS[kind]
    missing = [k for k in required if k not in data]
    if missing:
        msg = (
            f"{where}.{missing[0]}: missing (a {kind} target needs "
            f"{', '.join(required)}{''.join(', ' + k + ' (optional)' for k in optional)})"
        )
        raise InvalidInputError(msg)
    unknown = [k for k in data if k != "type" and k not in required and k not in optional]
    if unknown:
        msg = (
            f"{where}.{unknown[0]}: unknown key for a {kind} target "
            f"(expected {', '.join(required + optional)})"
        )
        raise InvalidInputError(msg)
    try:
        if kind == "chessboard":
            return Chessboard(_pair(data["inner_corners"]), data["square_size_m"])
        if kind == "charuco":
            legacy = data.get("legacy_pattern", False)
            if not isinstance(legacy, bool):
                msg = f"charuco.legacy_pattern: expected true or false, got {legacy!r}"
                raise InvalidInputError(msg)
            return Charuco(
                _pair(data["squares"]),
                data["square_size_m"],
                data["marker_size_m"],
                data["dictionary"],
                legacy,
            )
        return AprilGrid(
            _pair(data["tags"]),
            data["tag_size_m"],
            data["tag_spacing_m"],
            data.get("family", DEFAULT_FAMILY),
        )
    except InvalidInputError as err:
        # Messages name the field as "<kind>.<field>"; re-anchor them at `where`.
        text = str(err)
        prefix = f"{kind}."
        text = f"{where}.{text[len(prefix) :]}" if text.startswith(prefix) else f"{where}: {text}"
        raise InvalidInputError(text) from None


def _pair(value: Any) -> Any:
    """Lists from JSON become tuples; anything else is left for the constructor to reject."""
    return tuple(value) if isinstance(value, list | tuple) else value


def parse_target(text: str) -> Target:
    """Parse a target given on the command line or in a config.

    Accepts inline JSON (a target object), a path to a JSON file holding a target object or a
    data set (its "target" key; a folder means its dataset.json), or a short form such as
    "chessboard:9x6:0.025" (see the module docstring).

    Raises:
        InvalidInputError: If the text matches no form or describes an invalid target.
    """
    if not isinstance(text, str) or not text.strip():
        msg = f"target: expected a target spec like 'chessboard:9x6:0.025', got {text!r}"
        raise InvalidInputError(msg)
    spec = text.strip()
    if spec.startswith("{"):
        try:
            data = json.loads(spec)
        except json.JSONDecodeError as err:
            msg = f"target: invalid JSON ({err.msg} at character {err.pos})"
            raise InvalidInputError(msg) from None
        return target_from_dict(data, where="target")
    head = spec.split(":", 1)[0].strip().lower()
    if head in TARGET_TYPES and ":" in spec:
        return _parse_short(spec, head)
    path = Path(spec)
    if path.exists():
        return _from_file(path)
    msg = (
        f"target: expected inline JSON, a JSON file or a short form "
        f"({'; '.join(SHORT_FORMS)}), got {spec!r} (no such file)"
    )
    raise InvalidInputError(msg)


def _from_file(path: Path) -> Target:
    file = path / "dataset.json" if path.is_dir() else path
    if not file.is_file():
        msg = f"target: '{path}' is a folder without dataset.json"
        raise InvalidInputError(msg)
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        msg = f"target: cannot read '{file}' ({err})"
        raise InvalidInputError(msg) from None
    except json.JSONDecodeError as err:
        msg = f"target: '{file}' is not valid JSON ({err.msg}, line {err.lineno})"
        raise InvalidInputError(msg) from None
    if isinstance(data, Mapping) and "type" not in data and "target" in data:
        if data["target"] is None:
            msg = f"{file}: target: the data set has no target (pose-only frames)"
            raise InvalidInputError(msg)
        return target_from_dict(data["target"], where=f"{file}: target")
    if isinstance(data, Mapping) and "type" not in data:
        msg = f"{file}: expected a target object (with 'type') or a data set with a 'target' key"
        raise InvalidInputError(msg)
    return target_from_dict(data, where=str(file))


def _number(value: str, *, spec: str, name: str) -> float:
    try:
        return float(value)
    except ValueError:
        msg = f"target '{spec}': {name}: expected a number in metres, got {value!r}"
        raise InvalidInputError(msg) from None


def _parse_short(spec: str, kind: str) -> Target:
    parts = [p.strip() for p in spec.split(":")]
    form = next(f for f in SHORT_FORMS if f.startswith(kind))
    n_numbers = {"chessboard": 1, "charuco": 2, "aprilgrid": 2}[kind]
    max_parts = {"chessboard": 3, "charuco": 6, "aprilgrid": 5}[kind]
    if not 2 + n_numbers <= len(parts) <= max_parts:
        msg = f"target '{spec}': expected {form}, e.g. {example_spec(kind)}"
        raise InvalidInputError(msg)
    grid = _GRID.match(parts[1])
    if not grid:
        msg = f"target '{spec}': expected COLSxROWS like 9x6, got {parts[1]!r}"
        raise InvalidInputError(msg)
    pair = (int(grid.group(1)), int(grid.group(2)))
    names = {"chessboard": ("SQUARE_M",), "charuco": ("SQUARE_M", "MARKER_M")}
    labels = names.get(kind, ("TAG_M", "SPACING_M"))
    values = [_number(parts[2 + i], spec=spec, name=labels[i]) for i in range(n_numbers)]
    extra = parts[2 + n_numbers :]
    try:
        if kind == "chessboard":
            return Chessboard(pair, values[0])
        if kind == "charuco":
            legacy = bool(extra) and extra[-1].lower() == "legacy"
            rest = extra[:-1] if legacy else extra
            if len(rest) > 1:
                msg = f"target '{spec}': expected {form}"
                raise InvalidInputError(msg)
            dictionary = rest[0] if rest else DEFAULT_DICTIONARY
            return Charuco(pair, values[0], values[1], dictionary, legacy)
        family = extra[0] if extra else DEFAULT_FAMILY
        return AprilGrid(pair, values[0], values[1], family)
    except InvalidInputError as err:
        msg = f"target '{spec}': {err}"
        raise InvalidInputError(msg) from None


def format_target(target: Target) -> str:
    """The short form of a target, e.g. 'chessboard:9x6:0.025' (parse_target reads it back)."""
    if isinstance(target, Chessboard):
        return f"chessboard:{target.cols}x{target.rows}:{fmt_m(target.square_size_m)}"
    if isinstance(target, Charuco):
        legacy = ":legacy" if target.legacy_pattern else ""
        return (
            f"charuco:{target.cols}x{target.rows}:{fmt_m(target.square_size_m)}:"
            f"{fmt_m(target.marker_size_m)}:{target.dictionary}{legacy}"
        )
    if isinstance(target, AprilGrid):
        return (
            f"aprilgrid:{target.cols}x{target.rows}:{fmt_m(target.tag_size_m)}:"
            f"{fmt_m(target.tag_spacing_m)}:{target.family}"
        )
    msg = f"target: expected a Chessboard, Charuco or AprilGrid, got {type(target).__name__}"
    raise InvalidInputError(msg)


def example_spec(kind: str) -> str:
    """An example short form for a target type."""
    return {
        "chessboard": "chessboard:9x6:0.025",
        "charuco": "charuco:12x9:0.06:0.045:DICT_5X5_100",
        "aprilgrid": "aprilgrid:6x6:0.04:0.012",
    }[kind]


__all__ = [
    "SHORT_FORMS",
    "TARGET_TYPES",
    "example_spec",
    "format_target",
    "parse_target",
    "target_from_dict",
]
