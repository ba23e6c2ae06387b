"""Levels and ordinals in requests."""

from __future__ import annotations

from haltnav_agent.grounding.levels import parse_level

LEVELS = ("1", "2", "3")


def test_ordinal_floors_count_from_the_lowest() -> None:
    assert parse_level("the second-floor bathroom", LEVELS).level == "2"
    assert parse_level("the toilet on the 3rd floor", LEVELS).level == "3"
    assert parse_level("the ground floor kitchen", LEVELS).level == "1"
    assert parse_level("the top floor lounge", LEVELS).level == "3"
    # Maps that number from 0: the second floor is the second level from the bottom.
    assert parse_level("the second floor toilet", ("0", "1")).level == "1"


def test_a_named_level_is_taken_by_its_name() -> None:
    assert parse_level("the lift on level 0", ("0", "1")).level == "0"
    assert parse_level("floor two toilets", LEVELS).level == "2"


def test_missing_level_is_reported() -> None:
    ref = parse_level("the fifth floor kitchen", LEVELS)
    assert ref.missing and ref.level is None and ref.phrase == "fifth floor"


def test_relative_levels_need_the_robots_level() -> None:
    assert parse_level("the toilets upstairs", LEVELS, "1").level == "2"
    assert parse_level("the toilets downstairs", LEVELS, "2").level == "1"
    assert parse_level("the toilet on this floor", LEVELS, "3").level == "3"
    # No level above: "upstairs" stays in the text for what it says about stairs and lifts.
    top = parse_level("I want to go upstairs", LEVELS, "3")
    assert top.level is None and not top.missing and "upstairs" in top.text
    assert parse_level("the toilets upstairs", LEVELS).level is None


def test_other_is_read_and_removed() -> None:
    ref = parse_level("the other meeting room", LEVELS)
    assert ref.other and ref.text == "meeting room" and ref.level is None
    assert not parse_level("the meeting room", LEVELS).other
