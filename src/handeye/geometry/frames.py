"""Frame vocabulary (STYLE §2)."""

from __future__ import annotations

BASE = "base"
FLANGE = "flange"
CAMERA = "camera"
TARGET = "target"
WORLD = "world"

FRAMES = (BASE, FLANGE, CAMERA, TARGET, WORLD)

__all__ = ["BASE", "CAMERA", "FLANGE", "FRAMES", "TARGET", "WORLD"]
