"""parse_target / target_from_dict: every accepted form and the errors for bad input."""

from __future__ import annotations

import json

import pytest

from handeye.errors import InvalidInputError
from handeye.targets import (
    AprilGrid,
    Charuco,
    Chessboard,
    format_target,
    parse_target,
    target_from_dict,
)

TARGETS = [
    Chessboard((9, 6), 0.025),
    Charuco((12, 9), 0.06, 0.045, "DICT_5X5_100"),
    Charuco((6, 8), 0.04, 0.03, "DICT_4X4_50", legacy_pattern=True),
    AprilGrid((6, 6), 0.04, 0.012),
    AprilGrid((4, 3), 0.05, 0.01, "tag25h9"),
]


@pytest.mark.parametrize("target", TARGETS, ids=repr)
def test_target_from_dict_round_trips_as_dict(target):
    assert target_from_dict(target.as_dict()) == target
    assert target_from_dict(json.loads(json.dumps(target.as_dict()))) == target


@pytest.mark.parametrize("target", TARGETS, ids=repr)
def test_parse_target_reads_back_the_short_form_and_inline_json(target):
    assert parse_target(format_target(target)) == target
    assert parse_target(json.dumps(target.as_dict())) == target


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("chessboard:9x6:0.025", Chessboard((9, 6), 0.025)),
        (" Chessboard : 9X6 : 0.025 ", Chessboard((9, 6), 0.025)),
        ("charuco:12x9:0.06:0.045:DICT_5X5_100", Charuco((12, 9), 0.06, 0.045)),
        ("charuco:12x9:0.06:0.045", Charuco((12, 9), 0.06, 0.045, "DICT_5X5_100")),
        (
            "charuco:6x8:0.04:0.03:DICT_4X4_50:legacy",
            Charuco((6, 8), 0.04, 0.03, "DICT_4X4_50", True),
        ),
        ("charuco:6x8:0.04:0.03:legacy", Charuco((6, 8), 0.04, 0.03, legacy_pattern=True)),
        ("aprilgrid:6x6:0.04:0.012", AprilGrid((6, 6), 0.04, 0.012, "tag36h11")),
        ("aprilgrid:6x6:0.04:0.012:tag36h11", AprilGrid((6, 6), 0.04, 0.012)),
    ],
)
def test_parse_target_short_forms(text, expected):
    assert parse_target(text) == expected


def test_parse_target_reads_a_bare_target_file_a_dataset_and_a_dataset_folder(tmp_path):
    board = Chessboard((8, 6), 0.0285)
    bare = tmp_path / "target.json"
    bare.write_text(json.dumps(board.as_dict()))
    folder = tmp_path / "set"
    folder.mkdir()
    (folder / "dataset.json").write_text(
        json.dumps({"format": "handeye.dataset/1", "target": board.as_dict(), "frames": []})
    )

    assert parse_target(str(bare)) == board
    assert parse_target(str(folder / "dataset.json")) == board
    assert parse_target(str(folder)) == board


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (
            {"type": "circles"},
            r"^target.type: expected one of 'chessboard', 'charuco', 'aprilgrid', got 'circles'$",
        ),
        ({"inner_corners": [9, 6]}, "target.type: expected one of"),
        ([9, 6], "target: expected an object with a 'type' field, got list"),
        (
            {"type": "chessboard", "inner_corners": [9, 6]},
            r"target.square_size_m: missing \(a chessboard target needs",
        ),
        (
            {"type": "chessboard", "inner_corners": [9, 6], "square_size_mm": 25},
            r"target.square_size_m: missing",
        ),
        (
            {"type": "chessboard", "inner_corners": [9, 6], "square_size_m": 0.025, "rows": 6},
            r"target.rows: unknown key for a chessboard target \(expected inner_corners, square_size_m\)",
        ),
        (
            {"type": "chessboard", "inner_corners": [9, 6], "square_size_m": 25},
            r"target.square_size_m: expected metres",
        ),
        (
            {
                "type": "charuco",
                "squares": [5, 7],
                "square_size_m": 0.04,
                "marker_size_m": 0.03,
                "dictionary": "DICT_5X5_100",
                "legacy_pattern": "no",
            },
            "target.legacy_pattern: expected true or false",
        ),
        (
            {"type": "aprilgrid", "tags": [6], "tag_size_m": 0.04, "tag_spacing_m": 0.01},
            "target.tags: expected a pair",
        ),
    ],
)
def test_target_from_dict_errors_name_the_field(data, match):
    with pytest.raises(InvalidInputError, match=match):
        target_from_dict(data)


def test_target_from_dict_uses_where_in_messages():
    with pytest.raises(InvalidInputError, match=r"^dataset.json: target.type: expected one of"):
        target_from_dict({"type": "x"}, where="dataset.json: target")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "chessboard:9x6",
            r"target 'chessboard:9x6': expected chessboard:COLSxROWS:SQUARE_M, e.g. chessboard:9x6:0.025",
        ),
        ("chessboard:9by6:0.025", "expected COLSxROWS like 9x6, got '9by6'"),
        ("chessboard:9x6:abc", "SQUARE_M: expected a number in metres, got 'abc'"),
        (
            "chessboard:9x6:25",
            r"target 'chessboard:9x6:25': chessboard.square_size_m: expected metres",
        ),
        (
            "charuco:12x9:0.06",
            r"expected charuco:COLSxROWS:SQUARE_M:MARKER_M\[:DICTIONARY\]\[:legacy\]",
        ),
        (
            "charuco:12x9:0.06:0.045:DICT_NOPE",
            "charuco.dictionary: expected an OpenCV dictionary name",
        ),
        ("aprilgrid:6x6:0.04:0.01:tag00h0", "aprilgrid.family: expected an AprilTag family"),
        (
            "no-such-file.json",
            r"expected inline JSON, a JSON file or a short form .* \(no such file\)",
        ),
        ("{not json", r"target: invalid JSON"),
        ("", "target: expected a target spec"),
    ],
)
def test_parse_target_errors(text, match):
    with pytest.raises(InvalidInputError, match=match):
        parse_target(text)


def test_parse_target_file_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"setup": "eye_in_hand"}))
    empty = tmp_path / "empty"
    empty.mkdir()
    pose_only = tmp_path / "pose_only.json"
    pose_only.write_text(json.dumps({"target": None, "frames": []}))

    with pytest.raises(InvalidInputError, match="is not valid JSON"):
        parse_target(str(bad))
    with pytest.raises(
        InvalidInputError, match=r"expected a target object .* or a data set with a 'target' key"
    ):
        parse_target(str(other))
    with pytest.raises(InvalidInputError, match=r"is a folder without dataset\.json"):
        parse_target(str(empty))
    with pytest.raises(InvalidInputError, match="the data set has no target"):
        parse_target(str(pose_only))
