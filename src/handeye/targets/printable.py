"""Printable targets at exact physical size: PDF, SVG (vector, millimetres) and PNG.

The page is the board plus a white margin, with a footer that states the print scale and a
scale bar (100 mm, or the longest of 50/20/10 mm that fits) to check the print with a ruler.
PNG and PDF are rasterised by exact area coverage (`render.rasterize`) at the given
resolution; the PNG carries its DPI, the PDF page size is the image size at that resolution.

Conventions:
    Page coordinates in metres from the top-left page corner, y down. The board's target
    frame is shifted by `Printable.board_offset_m` into the page.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image as PilImage
from PIL import ImageDraw, ImageFont

from handeye._types import FloatArray
from handeye.errors import InvalidInputError
from handeye.targets._common import fmt_m
from handeye.targets.aprilgrid import AprilGrid
from handeye.targets.base import Target
from handeye.targets.charuco import Charuco
from handeye.targets.chessboard import Chessboard
from handeye.targets.parse import format_target
from handeye.targets.render import board_rectangles, rasterize
from handeye.units import MM_PER_M, mm_from_m

logger = logging.getLogger(__name__)

METRES_PER_INCH = 0.0254
MARGIN_M = 0.010
"""White border around the board and the footer."""
MIN_MARGIN_M = 0.006
"""The border may shrink to this (more than any office printer's unprintable edge) when that
makes the page fit an A4 sheet it would otherwise just miss."""
A4_M = (0.210, 0.297)
FOOTER_GAP_M = 0.004
"""Space between the board and the footer text."""
FONT_HEIGHT_M = 0.003
"""Preferred text size (em height); shrunk down to MIN_FONT_HEIGHT_M on narrow pages."""
MIN_FONT_HEIGHT_M = 0.0018
LINE_SPACING = 1.35
BAR_HEIGHT_M = 0.003
BAR_LENGTHS_M = (0.100, 0.050, 0.020, 0.010)
"""Scale bar lengths, longest first; the longest that fits the page width is drawn."""
MIN_DPI, MAX_DPI = 50.0, 2400.0
MAX_PRINT_PIXELS = 250_000_000
FORMATS = ("pdf", "svg", "png")
JPEG_QUALITY = 95
"""Pillow stores grey PDF pages as JPEG; high quality keeps the anti-aliased edges."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Printable:
    """What write_printable wrote.

    Attributes:
        path: The file written.
        format: "pdf", "svg" or "png".
        width_m: Page width, metres.
        height_m: Page height, metres.
        dpi: Raster resolution (None for SVG).
        scale_bar_m: Length of the scale bar, metres.
        board_offset_m: Page position of the target-frame origin, metres.
        lines: The footer text lines.
    """

    path: Path
    format: str
    width_m: float
    height_m: float
    dpi: float | None
    scale_bar_m: float
    board_offset_m: tuple[float, float]
    lines: tuple[str, ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class _Page:
    width_m: float
    height_m: float
    rects_m: FloatArray  # black rectangles in page coordinates (N, 4)
    board_offset_m: tuple[float, float]
    lines: tuple[str, ...]
    font_m: float
    text_x_m: float
    text_top_m: float
    bar_m: float


def _feature_text(target: Target) -> str:
    def millimetres(value_m: float) -> str:
        return fmt_m(round(mm_from_m(value_m), 4))

    if isinstance(target, Chessboard):
        return f"squares {millimetres(target.square_size_m)} mm"
    if isinstance(target, Charuco):
        return f"squares {millimetres(target.square_size_m)} mm, markers {millimetres(target.marker_size_m)} mm"
    if isinstance(target, AprilGrid):
        return (
            f"tags {millimetres(target.tag_size_m)} mm, gaps {millimetres(target.tag_spacing_m)} mm"
        )
    return ""


def _font(size_px: int) -> Any:
    return ImageFont.load_default(size=max(size_px, 1))


def _text_width_m(text: str, font_m: float) -> float:
    """Width of a line in the bundled sans-serif font, metres."""
    reference_px = 100
    return float(_font(reference_px).getlength(text)) / reference_px * font_m


def _wrap(words: list[str], width_m: float, font_m: float) -> list[str]:
    lines: list[str] = []
    for word in words:
        if lines and _text_width_m(f"{lines[-1]} {word}", font_m) <= width_m:
            lines[-1] = f"{lines[-1]} {word}"
        else:
            lines.append(word)
    return lines


def _fits_a4(page: _Page) -> bool:
    short, long = sorted((page.width_m, page.height_m))
    return short <= A4_M[0] + 1e-9 and long <= A4_M[1] + 1e-9


def _layout(target: Target) -> _Page:
    """The page: the board, its footer and the margin (shrunk down to MIN_MARGIN_M to fit A4)."""
    page = _layout_with(target, MARGIN_M)
    if _fits_a4(page):
        return page
    smaller = _layout_with(target, MIN_MARGIN_M)
    return smaller if _fits_a4(smaller) else page


def _layout_with(target: Target, margin_m: float) -> _Page:
    (x0, y0, x1, y1), rects = board_rectangles(target)
    board_w, board_h = x1 - x0, y1 - y0
    inner_w = board_w
    bar = next((b for b in BAR_LENGTHS_M if b <= inner_w + 1e-12), BAR_LENGTHS_M[-1])
    inner_w = max(inner_w, bar)
    bar_text = f"{fmt_m(mm_from_m(bar))} mm"
    paragraphs = [
        f"Print at 100% / actual size. Check: the bar below must measure {bar_text}; "
        f"{_feature_text(target)}.",
        f"handeye target spec: {format_target(target)}",
    ]
    font = FONT_HEIGHT_M
    widest = max(_text_width_m(p, font) for p in paragraphs)
    if widest > inner_w:
        font = max(MIN_FONT_HEIGHT_M, font * inner_w / widest)
    lines: list[str] = []
    for p in paragraphs:
        lines += _wrap(p.split(" "), inner_w, font)
    inner_w = max(inner_w, *(_text_width_m(line, font) for line in lines))

    offset = (margin_m - x0, margin_m - y0)
    board = rects + np.array([offset[0], offset[1], offset[0], offset[1]])
    text_top = margin_m + board_h + FOOTER_GAP_M
    bar_top = text_top + len(lines) * font * LINE_SPACING + 0.5 * font
    bar_rect = np.array([[margin_m, bar_top, margin_m + bar, bar_top + BAR_HEIGHT_M]])
    return _Page(
        width_m=inner_w + 2 * margin_m,
        height_m=bar_top + BAR_HEIGHT_M + margin_m,
        rects_m=np.concatenate([board, bar_rect]),
        board_offset_m=offset,
        lines=tuple(lines),
        font_m=font,
        text_x_m=margin_m,
        text_top_m=text_top,
        bar_m=bar,
    )


def write_printable(target: Target, path: str | os.PathLike[str], *, dpi: float = 300) -> Printable:
    """Write a printable target at exact physical size.

    Args:
        target: Chessboard, Charuco or AprilGrid.
        path: Output file; the suffix chooses the format (.pdf, .svg or .png).
        dpi: Resolution of PDF and PNG output (dots per inch); SVG is vector.

    Returns:
        What was written (page size, scale bar, footer text).

    Raises:
        InvalidInputError: If the suffix or dpi is unsupported, the raster would be too
            large, or the file cannot be written.
    """
    out = Path(path)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        msg = f"out: expected a .pdf, .svg or .png file name, got '{out}'"
        raise InvalidInputError(msg)
    if isinstance(dpi, bool) or not isinstance(dpi, int | float) or not math.isfinite(dpi):
        msg = f"dpi: expected a number in {MIN_DPI:g}..{MAX_DPI:g}, got {dpi!r}"
        raise InvalidInputError(msg)
    if not MIN_DPI <= float(dpi) <= MAX_DPI:
        msg = f"dpi: expected a number in {MIN_DPI:g}..{MAX_DPI:g}, got {dpi!r}"
        raise InvalidInputError(msg)
    page = _layout(target)
    try:
        if fmt == "svg":
            out.write_text(_svg(page), encoding="utf-8")
            width_m, height_m, used_dpi = page.width_m, page.height_m, None
        else:
            image = _raster(page, float(dpi))
            pil = PilImage.fromarray(image, mode="L")
            if fmt == "png":
                pil.save(out, format="PNG", dpi=(float(dpi), float(dpi)))
            else:
                pil.save(out, format="PDF", resolution=float(dpi), quality=JPEG_QUALITY)
            ppm = float(dpi) / METRES_PER_INCH
            width_m, height_m, used_dpi = image.shape[1] / ppm, image.shape[0] / ppm, float(dpi)
    except OSError as err:
        msg = f"out: cannot write '{out}' ({err.strerror or err})"
        raise InvalidInputError(msg) from None
    logger.info("wrote %s (%.1f x %.1f mm)", out, mm_from_m(width_m), mm_from_m(height_m))
    return Printable(
        path=out,
        format=fmt,
        width_m=width_m,
        height_m=height_m,
        dpi=used_dpi,
        scale_bar_m=page.bar_m,
        board_offset_m=page.board_offset_m,
        lines=page.lines,
    )


def _raster(page: _Page, dpi: float) -> np.ndarray[Any, Any]:
    ppm = dpi / METRES_PER_INCH
    width = math.ceil(page.width_m * ppm - 1e-6)
    height = math.ceil(page.height_m * ppm - 1e-6)
    if width * height > MAX_PRINT_PIXELS:
        msg = (
            f"dpi: a {width}x{height} page exceeds {MAX_PRINT_PIXELS} pixels at {dpi:g} dpi; "
            f"use a lower dpi or .svg"
        )
        raise InvalidInputError(msg)
    image = rasterize(
        page.rects_m, origin_m=(0.0, 0.0), pixels_per_m=ppm, width_px=width, height_px=height
    )
    pil = PilImage.fromarray(image, mode="L")
    draw = ImageDraw.Draw(pil)
    font = _font(round(page.font_m * ppm))
    for k, line in enumerate(page.lines):
        y = (page.text_top_m + k * page.font_m * LINE_SPACING) * ppm
        draw.text((page.text_x_m * ppm, y), line, fill=0, font=font)
    return np.asarray(pil, dtype=np.uint8)


def _svg(page: _Page) -> str:
    def user_units(v: float) -> str:
        return f"{v * MM_PER_M:.4f}".rstrip("0").rstrip(".")

    path = " ".join(
        f"M{user_units(x0)} {user_units(y0)}H{user_units(x1)}V{user_units(y1)}H{user_units(x0)}Z"
        for x0, y0, x1, y1 in page.rects_m
    )
    font = user_units(page.font_m)
    texts = "\n".join(
        f'  <text x="{user_units(page.text_x_m)}" '
        f'y="{user_units(page.text_top_m + (k + 0.8) * page.font_m * LINE_SPACING)}" '
        f'font-family="DejaVu Sans, Helvetica, Arial, sans-serif" font-size="{font}">'
        f"{_escape(line)}</text>"
        for k, line in enumerate(page.lines)
    )
    w, h = user_units(page.width_m), user_units(page.height_m)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}mm" height="{h}mm" '
        f'viewBox="0 0 {w} {h}">\n'
        f'  <rect x="0" y="0" width="{w}" height="{h}" fill="#ffffff"/>\n'
        f'  <path fill="#000000" fill-rule="nonzero" d="{path}"/>\n'
        f"{texts}\n"
        "</svg>\n"
    )


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


__all__ = ["FORMATS", "Printable", "write_printable"]
