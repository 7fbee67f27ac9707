"""The two setups: parsing and the mismatch error."""

from __future__ import annotations

import pytest

from handeye.choices import Setup
from handeye.errors import InvalidInputError


def test_parse_names_the_field_and_the_choices() -> None:
    assert Setup.parse("eye-to-hand") is Setup.EYE_TO_HAND
    assert Setup.parse(Setup.EYE_IN_HAND) is Setup.EYE_IN_HAND
    with pytest.raises(InvalidInputError, match=r"^cell\.setup: expected 'eye-in-hand' or"):
        Setup.parse("eye_in_hand", where="cell.setup")


def test_require_passes_the_same_setup_and_names_both_otherwise() -> None:
    Setup.EYE_IN_HAND.require(Setup.EYE_IN_HAND, where="a.json", because="as configured")
    with pytest.raises(InvalidInputError) as info:
        Setup.EYE_IN_HAND.require(Setup.EYE_TO_HAND, where="a.json", because="as configured")
    assert str(info.value) == (
        "a.json: setup: expected eye-in-hand (as configured), got eye-to-hand"
    )
