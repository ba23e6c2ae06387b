"""Area and passage classification: doors against wide openings."""

from __future__ import annotations

import pytest

from haltnav_agent.osmag.classify import is_door
from haltnav_agent.osmag.model import Passage


def _passage(width: float) -> Passage:
    return Passage("p", ("a", "b"), ("n0", "n1"), ((0.0, 0.0), (0.0, width)), "1")


@pytest.mark.parametrize(("width", "door"), [(0.9, True), (1.59, True), (1.6, False), (3.0, False)])
def test_is_door_splits_at_the_door_width(width: float, door: bool) -> None:
    assert is_door(_passage(width)) is door
