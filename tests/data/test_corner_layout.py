"""Pre-detected chessboard corners given with the wrong inner_corners are named with the layout
they show: the corners are made here with OpenCV's projection, not handeye's simulator."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from handeye.data import load_dataset
from handeye.errors import InputMistakeError
from handeye.findings import Code

COLS, ROWS, SQUARE = 9, 6, 0.025
K = np.array([[800.0, 0.0, 640.0], [0.0, 800.0, 400.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.12, 0.03, 0.0, 0.0, 0.0])
NOISE_PX = 0.3
SEED = 4411
"""Used by no other test."""


def _document(inner_corners: list[int]) -> dict:
    rng = np.random.default_rng(SEED)
    ids = np.arange(COLS * ROWS)
    board = np.stack([ids % COLS, ids // COLS, 0 * ids], axis=1) * SQUARE
    frames = []
    for _ in range(8):
        rvec = rng.normal(0.0, 0.35, 3) + np.array([np.pi, 0.0, 0.0])
        tvec = np.array([-0.1, -0.06, 0.55]) + rng.normal(0.0, 0.04, 3)
        pixels, _ = cv2.projectPoints(board.astype(np.float64), rvec, tvec, K, DIST)
        pixels = pixels.reshape(-1, 2) + rng.normal(0.0, NOISE_PX, (len(ids), 2))
        seen = rng.random(len(ids)) > 0.1  # a few corners missing, as a detector leaves them
        pose = np.eye(4)
        pose[:3, 3] = rng.normal(0.0, 0.1, 3) + np.array([0.4, 0.0, 0.3])
        frames.append(
            {
                "base_T_flange": pose.tolist(),
                "corners": {"ids": ids[seen].tolist(), "pixels": pixels[seen].tolist()},
            }
        )
    return {
        "format": "handeye.dataset/1",
        "setup": "eye-in-hand",
        "target": {"type": "chessboard", "inner_corners": inner_corners, "square_size_m": SQUARE},
        "camera": {"width": 1280, "height": 800, "K": K.tolist(), "dist": DIST.tolist()},
        "frames": frames,
    }


def _load(tmp_path: Path, inner_corners: list[int]) -> None:
    (tmp_path / "dataset.json").write_text(json.dumps(_document(inner_corners)))
    load_dataset(tmp_path)


@pytest.mark.parametrize(
    ("given", "said"),
    [
        ([8, 5], "whose 40 corners cannot hold ids up to 53"),
        ([8, 6], "whose 48 corners cannot hold ids up to 53"),
        ([10, 6], "whose columns fit them to"),  # ids in range, on the wrong squares
        ([6, 9], "whose columns fit them to"),  # the two counts the other way round
    ],
)
def test_corners_given_another_layout_are_named_with_the_one_they_fit(
    tmp_path: Path, given: list[int], said: str
) -> None:
    with pytest.raises(InputMistakeError) as err:
        _load(tmp_path, given)
    assert [f.code for f in err.value.findings] == [Code.PATTERN_SIZE]
    assert "set the target's inner_corners to [9, 6]" in err.value.findings[0].fix
    assert said in str(err.value)
    fit = float(str(err.value).split("fullest frames to ")[1].split(" px")[0])
    assert fit < 2.0 * NOISE_PX  # the right layout fits to the noise (distortion removed)


@pytest.mark.parametrize("given", [[9, 6], [9, 7]])
def test_the_printed_layout_or_more_rows_than_seen_loads(tmp_path: Path, given: list[int]) -> None:
    _load(tmp_path, given)  # extra rows hold no corner: the ids cannot tell them


def test_frames_with_few_corners_are_not_probed(tmp_path: Path) -> None:
    # 5 corners: a homography (8 parameters) fits any layout to them, so none is compared
    doc = _document([9, 6])
    for frame in doc["frames"]:
        frame["corners"] = {k: v[:5] for k, v in frame["corners"].items()}
    (tmp_path / "dataset.json").write_text(json.dumps(doc))
    assert len(load_dataset(tmp_path).frames) == 8
