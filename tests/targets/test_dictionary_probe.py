"""A ChArUco board given with the wrong dictionary or layout is named with the one its images show."""

from __future__ import annotations

import numpy as np
import pytest

from handeye.calibration.prepare import check_charuco_board, prepare_frames
from handeye.errors import InputMistakeError
from handeye.findings import Code
from handeye.geometry import Pose
from handeye.targets import Charuco
from handeye.targets.dictionary_probe import probe_charuco_layout, probe_dictionary
from helpers.target_views import homography_to_quad, texture, warped_view

PRINTED = Charuco((8, 6), 0.03, 0.022, "DICT_5X5_100")
QUADS = [
    [[200, 120], [1060, 150], [1020, 640], [230, 600]],
    [[300, 80], [980, 110], [1040, 560], [260, 620]],
    [[150, 200], [900, 120], [980, 650], [120, 600]],
]


def _views() -> list[np.ndarray]:
    tex = texture(PRINTED, pixels_per_m=4000.0)
    return [warped_view(tex, homography_to_quad(tex, q), (1280, 720)) for q in QUADS]


@pytest.mark.parametrize("given", ["DICT_4X4_50", "DICT_6X6_250", "DICT_APRILTAG_36h11"])
def test_a_wrong_dictionary_is_named_with_the_family_the_images_show(given: str) -> None:
    wrong = Charuco((8, 6), 0.03, 0.022, given)
    probe = probe_dictionary(wrong, _views())
    assert probe.mismatch
    assert probe.found == "DICT_5X5_50"  # the smallest 5x5 dictionary with the board's 24 ids
    assert probe.n_found == 3
    with pytest.raises(
        InputMistakeError, match=r"3 of 3 checked show markers of DICT_5X5_50"
    ) as err:
        check_charuco_board(wrong, _views())
    assert [f.code for f in err.value.findings] == [Code.TARGET_DICTIONARY]


def test_the_right_dictionary_passes_and_the_solve_path_probes_only_failures() -> None:
    assert not probe_dictionary(PRINTED, _views()).mismatch
    wrong = Charuco((8, 6), 0.03, 0.022, "DICT_4X4_50")
    poses = [Pose.from_rotvec([0.1 * k, 0.0, 0.0], [0.0, 0.0, 0.1 * k]) for k in range(3)]
    with pytest.raises(InputMistakeError, match="set the target's dictionary to DICT_5X5_50"):
        prepare_frames(
            setup="eye-in-hand", target=wrong, camera=None, base_T_flange=poses, images=_views()
        )


@pytest.mark.parametrize(
    ("given", "fix"),
    [
        (Charuco((6, 8), 0.03, 0.022, "DICT_5X5_100"), r"set the target's squares to \[8, 6\]$"),
        (
            Charuco((8, 6), 0.03, 0.022, "DICT_5X5_100", legacy_pattern=True),
            r"set the target's legacy_pattern to false$",
        ),
        (
            Charuco((6, 8), 0.03, 0.022, "DICT_5X5_100", legacy_pattern=True),
            r"set the target's squares to \[8, 6\] and legacy_pattern to false$",
        ),
    ],
)
def test_a_board_given_the_other_way_round_is_named_with_the_layout_the_images_show(
    given: Charuco, fix: str
) -> None:
    probe = probe_charuco_layout(given, _views())
    assert (probe.n_given, probe.n_found, probe.n_probed) == (0, 3, 3)
    assert probe.found == PRINTED
    with pytest.raises(InputMistakeError, match=fix) as err:
        check_charuco_board(given, _views())
    assert [f.code for f in err.value.findings] == [Code.PATTERN_SIZE]
    assert "3 of 3 checked show it as ChArUco 8x6 squares" in str(err.value)


def test_the_printed_board_has_no_layout_mismatch() -> None:
    probe = probe_charuco_layout(PRINTED, _views())
    assert probe.n_given == 3
    assert not probe.mismatch
