"""Unit conversions at the edges (STYLE §3): `target_from_source`."""

from __future__ import annotations

import math

MM_PER_M = 1000.0
MS_PER_S = 1000.0


def m_from_mm(value_mm: float) -> float:
    """Convert millimetres to metres."""
    return value_mm / MM_PER_M


def mm_from_m(value_m: float) -> float:
    """Convert metres to millimetres."""
    return value_m * MM_PER_M


def rad_from_deg(value_deg: float) -> float:
    """Convert degrees to radians."""
    return math.radians(value_deg)


def deg_from_rad(value_rad: float) -> float:
    """Convert radians to degrees."""
    return math.degrees(value_rad)


def s_from_ms(value_ms: float) -> float:
    """Convert milliseconds to seconds."""
    return value_ms / MS_PER_S


def ms_from_s(value_s: float) -> float:
    """Convert seconds to milliseconds."""
    return value_s * MS_PER_S


__all__ = [
    "MM_PER_M",
    "MS_PER_S",
    "deg_from_rad",
    "m_from_mm",
    "mm_from_m",
    "ms_from_s",
    "rad_from_deg",
    "s_from_ms",
]
