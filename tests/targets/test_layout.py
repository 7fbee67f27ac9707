"""The chessboard layout probe: the layout the images show, fast, without false alarms."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from handeye.calibration.prepare import check_board_layout
from handeye.cli.main import main as cli_main
from handeye.errors import InputMistakeError
from handeye.targets import Chessboard
from handeye.targets.layout import probe_chessboard_layout
from helpers import shared_data
from helpers.target_views import homography_to_quad, texture, warped_view

TRUE_BOARD = Chessboard((9, 6), 0.03)
QUADS = [
    [[200, 120], [1060, 150], [1020, 640], [230, 600]],
    [[300, 80], [980, 110], [1040, 560], [260, 620]],
    [[150, 200], [900, 120], [980, 650], [120, 600]],
]


def _views() -> list[np.ndarray]:
    tex = texture(TRUE_BOARD, pixels_per_m=4000.0)
    return [warped_view(tex, homography_to_quad(tex, q), (1280, 720)) for q in QUADS]


@pytest.mark.parametrize("given", [(8, 5), (10, 7), (5, 8)])
def test_layout_probe_finds_the_layout_the_images_show(given: tuple[int, int]) -> None:
    probe = probe_chessboard_layout(Chessboard(given, 0.03), _views())
    assert probe.mismatch
    assert probe.found == ((9, 6) if given[0] >= given[1] else (6, 9))  # oriented as given
    assert probe.n_given == 0
    shown = "x".join(map(str, probe.found))
    said = "x".join(map(str, given))
    with pytest.raises(
        InputMistakeError,
        match=rf"^found a {shown} board in 3 of 3 images checked; the data set says {said}",
    ):
        check_board_layout(Chessboard(given, 0.03), _views())


@pytest.mark.parametrize("given", [(8, 6), (9, 5), (6, 8)])
def test_layout_probe_finds_a_board_given_one_row_or_column_short(given: tuple[int, int]) -> None:
    # The given layout may be found too (as part of the board): the larger board the classic
    # detector confirms is the one printed.
    probe = probe_chessboard_layout(Chessboard(given, 0.03), _views())
    assert probe.found == ((9, 6) if given[0] >= given[1] else (6, 9))
    assert probe.contains_given
    assert probe.mismatch
    with pytest.raises(InputMistakeError, match=r"^found a (9x6|6x9) board in 3 of 3 images"):
        check_board_layout(Chessboard(given, 0.03), _views())


def test_layout_probe_accepts_the_right_layout_in_either_orientation() -> None:
    for given in ((9, 6), (6, 9)):
        probe = probe_chessboard_layout(Chessboard(given, 0.03), _views())
        assert not probe.mismatch
        assert probe.n_given >= 2
        check_board_layout(Chessboard(given, 0.03), _views())  # does not raise


def test_layout_probe_ignores_images_without_a_board() -> None:
    blank = [np.full((720, 1280), 255, np.uint8)] * 3
    probe = probe_chessboard_layout(Chessboard((8, 5), 0.03), blank)
    assert (probe.found, probe.n_probed, probe.mismatch) == (None, 3, False)


@pytest.mark.slow
@pytest.mark.parametrize("given", [(7, 5), (7, 6)])
def test_solve_fails_fast_on_a_wrong_pattern_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], given: tuple[int, int]
) -> None:
    source = shared_data("tabb_rwhec_ds1")
    assert cli_main(["import", "tabb", str(source), str(tmp_path / "tabb")]) == 0
    path = tmp_path / "tabb" / "dataset.json"
    doc = json.loads(path.read_text())
    doc["target"]["inner_corners"] = list(given)  # 7x6: one column short, found as a part
    path.write_text(json.dumps(doc))
    capsys.readouterr()
    assert cli_main(["solve", str(tmp_path / "tabb")]) == 3
    err = capsys.readouterr().err
    said = "x".join(map(str, given))
    assert (
        f"FAIL pattern_size: found a 8x6 board in 5 of 5 images checked; the data set says {said}"
        in err
    )
    assert "inner_corners to [8, 6]" in err
    shutil.rmtree(tmp_path / "tabb")
