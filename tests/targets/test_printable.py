"""Printable targets: physical page size (PDF MediaBox, PNG DPI, SVG mm), scale bar, detection."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from PIL import Image

from handeye.errors import InvalidInputError
from handeye.targets import AprilGrid, Charuco, Chessboard, write_printable

MM_PER_INCH = 25.4
POINTS_PER_INCH = 72.0


def _media_box_mm(path) -> tuple[float, float]:
    text = path.read_bytes().decode("latin-1")
    match = re.search(r"/MediaBox\s*\[\s*0\s+0\s+([\d.]+)\s+([\d.]+)\s*\]", text)
    assert match, "no MediaBox in the PDF"
    return tuple(float(v) / POINTS_PER_INCH * MM_PER_INCH for v in match.groups())


def test_write_printable_pdf_page_has_the_board_plus_margin_size(tmp_path):
    board = Chessboard((9, 6), 0.025)

    info = write_printable(board, tmp_path / "board.pdf", dpi=300)

    width_mm, height_mm = _media_box_mm(tmp_path / "board.pdf")
    # 250 mm board + 2 x 6 mm: the 10 mm margin shrinks so that the page fits A4 landscape
    assert width_mm == pytest.approx(262.0, abs=MM_PER_INCH / 300)
    assert height_mm <= 210.0
    assert width_mm == pytest.approx(info.width_m * 1000, abs=0.01)
    assert height_mm == pytest.approx(info.height_m * 1000, abs=0.01)
    assert height_mm > 175.0 + 20.0  # board, margins and the footer
    assert info.format == "pdf"
    assert info.dpi == 300


def test_write_printable_png_carries_its_dpi_and_detects_as_the_target(tmp_path):
    board = Chessboard((9, 6), 0.025)

    info = write_printable(board, tmp_path / "board.png", dpi=150)

    with Image.open(tmp_path / "board.png") as png:
        dpi = png.info["dpi"]
        width_px, height_px = png.size
    # PNG stores whole pixels per metre (5906 for 150 dpi): 150.012 dpi, 0.02 mm in 262 mm.
    assert dpi == pytest.approx((150, 150), abs=0.02)
    assert width_px / 150 * MM_PER_INCH == pytest.approx(262.0, abs=MM_PER_INCH / 150)
    assert height_px / 150 * MM_PER_INCH == pytest.approx(info.height_m * 1000, abs=0.01)
    gray = cv2.imread(str(tmp_path / "board.png"), cv2.IMREAD_GRAYSCALE)
    detection = board.detect(gray)
    ppm = 150 / 0.0254
    expected = (detection.object_points[:, :2] + info.board_offset_m) * ppm - 0.5
    assert np.abs(detection.pixels - expected).max() < 0.2


def test_write_printable_png_scale_bar_measures_100_mm(tmp_path):
    info = write_printable(Chessboard((9, 6), 0.025), tmp_path / "board.png", dpi=200)
    gray = cv2.imread(str(tmp_path / "board.png"), cv2.IMREAD_GRAYSCALE)
    ppm = 200 / 0.0254
    bar_row = gray[int((info.height_m - 0.006 - 0.0015) * ppm)]  # middle of the bar (6 mm margin)

    dark_px = float((255 - bar_row.astype(np.float64)).sum() / 255)

    assert info.scale_bar_m == 0.1
    assert dark_px / ppm == pytest.approx(0.100, abs=0.5 / ppm)
    assert any("must measure 100 mm; squares 25 mm" in line for line in info.lines)


@pytest.mark.parametrize(
    "target",
    [Charuco((5, 7), 0.036195, 0.018256, "DICT_6X6_250"), AprilGrid((4, 3), 0.04, 0.01)],
    ids=repr,
)
def test_write_printable_png_of_marker_targets_detects_completely(tmp_path, target):
    write_printable(target, tmp_path / "t.png", dpi=120)

    detection = target.detect(cv2.imread(str(tmp_path / "t.png"), cv2.IMREAD_GRAYSCALE))

    assert len(detection) == target.n_corners


def test_write_printable_svg_is_vector_in_millimetres(tmp_path):
    board = Chessboard((9, 6), 0.025)

    info = write_printable(board, tmp_path / "board.svg")

    root = ET.parse(tmp_path / "board.svg").getroot()
    assert root.attrib["width"] == "262mm"
    assert root.attrib["height"].endswith("mm")
    height_mm = float(root.attrib["height"][:-2])
    assert height_mm == pytest.approx(info.height_m * 1000, abs=1e-3)
    assert root.attrib["viewBox"] == f"0 0 262 {root.attrib['height'][:-2]}"
    path = next(el for el in root.iter() if el.tag.endswith("path")).attrib["d"]
    assert path.startswith("M6 6H31V31H6Z")  # the black square outside corner 0
    assert path.count("Z") == 35 + 1  # 35 black squares of 10 x 7 and the scale bar
    assert info.dpi is None


def test_write_printable_small_board_gets_a_shorter_scale_bar(tmp_path):
    info = write_printable(Chessboard((3, 2), 0.01), tmp_path / "tiny.svg")

    assert info.scale_bar_m == 0.02
    text = " ".join(info.lines)
    assert "the bar below must measure 20 mm; squares 10 mm" in text
    assert len(info.lines) > 2  # wrapped to the narrow page


@pytest.mark.parametrize(
    ("name", "dpi", "match"),
    [
        ("board.jpg", 300, r"out: expected a \.pdf, \.svg or \.png file name"),
        ("board.pdf", 10, r"dpi: expected a number in 50\.\.2400, got 10"),
        ("board.png", 2400, "use a lower dpi or .svg"),
    ],
)
def test_write_printable_rejects_bad_output_requests(tmp_path, name, dpi, match):
    target = Charuco((12, 9), 0.06, 0.045) if dpi == 2400 else Chessboard((9, 6), 0.025)
    with pytest.raises(InvalidInputError, match=match):
        write_printable(target, tmp_path / name, dpi=dpi)


def test_the_margin_shrinks_only_to_fit_a4(tmp_path):
    # 7x5 inner corners of 20 mm: 160 x 120 mm, A4 with the full 10 mm margin
    small = write_printable(Chessboard((7, 5), 0.020), tmp_path / "small.pdf")
    assert small.width_m == pytest.approx(0.160 + 2 * 0.010, abs=0.0254 / 300)
    # 12x9 of 30 mm: 390 mm wide, no A4 at any margin: the full margin, the page as it is
    large = write_printable(Chessboard((12, 9), 0.030), tmp_path / "large.pdf")
    assert large.width_m == pytest.approx(0.390 + 2 * 0.010, abs=0.0254 / 300)
