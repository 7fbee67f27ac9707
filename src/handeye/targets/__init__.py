"""Calibration targets: chessboard, ChArUco and AprilGrid geometry, detection and rendering.

Detection returns a `Detection` (corner ids, sub-pixel pixels, target-frame object points);
`detect_images` runs it over many images on a thread pool. `render_texture` draws a target
exactly (for simulators), `write_printable` writes a PDF/SVG/PNG at physical size, and
`parse_target` reads targets from JSON or short forms like "chessboard:9x6:0.025".
"""

from handeye.targets.aprilgrid import AprilGrid
from handeye.targets.base import Detection, Target
from handeye.targets.charuco import Charuco
from handeye.targets.chessboard import Chessboard
from handeye.targets.detect_many import DetectionOutcome, detect_images
from handeye.targets.images import load_image
from handeye.targets.parse import format_target, parse_target, target_from_dict
from handeye.targets.printable import Printable, write_printable
from handeye.targets.render import TargetTexture, render_texture, target_extent_m

__all__ = [
    "AprilGrid",
    "Charuco",
    "Chessboard",
    "Detection",
    "DetectionOutcome",
    "Printable",
    "Target",
    "TargetTexture",
    "detect_images",
    "format_target",
    "load_image",
    "parse_target",
    "render_texture",
    "target_extent_m",
    "target_from_dict",
    "write_printable",
]
