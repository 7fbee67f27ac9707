"""Unit conversions at the edges (STYLE §3): `target_from_source`."""

from __future__ import annotations

import math

MM_PER_M = 1000.0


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


__all__ = ["MM_PER_M", "deg_from_rad", "m_from_mm", "mm_from_m", "rad_from_deg"]
