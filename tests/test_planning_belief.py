from __future__ import annotations

import json
from pathlib import Path

import pytest
from planning_support import strip_map

from haltnav_agent.errors import NoRoute, UnknownPassage, UserError
from haltnav_agent.planning import BeliefState, Planner


@pytest.fixture
def strip(tmp_path: Path) -> Planner:
    return Planner(strip_map(), cache_dir=tmp_path)


def test_belief_round_trip(strip: Planner) -> None:
    strip.invalidate_passage("ac", "person", at=5.0)
    strip.block_pair("D", "ad", "db", "boxes", at=6.0)
    strip.block_area("C", "wet", at=7.0)
    saved = json.loads(json.dumps(strip.belief.to_dict()))
    back = BeliefState.from_dict(saved)
    assert back == strip.belief
    fresh = Planner(strip.map, cache_dir=None, use_cache=False)
    fresh.set_belief(back)
    with pytest.raises(NoRoute):
        fresh.route("B", "A")  # C is blocked, and D may not be crossed from db to ad
    assert fresh.route("D", "A").passages == ("ad",)
    assert [e.kind for e in back.history] == ["close_passage", "block_pair", "block_area"]
    with pytest.raises(UserError):
        BeliefState.from_dict({"version": 99})
    with pytest.raises(UserError, match="unknown history event"):
        BeliefState.from_dict(
            {"version": 1, "history": [{"kind": "x", "target": 1, "reason": "", "at": 0}]}
        )
    with pytest.raises(UnknownPassage):
        fresh.set_belief(BeliefState.from_dict({"version": 1, "closed": {"zz": {"at": 1}}}))


def test_a_saved_history_may_hold_every_event_kind() -> None:
    from typing import get_args

    from haltnav_agent.planning.belief import EventKind

    kinds = get_args(EventKind)
    assert "reset" in kinds and len(kinds) == 8
    history = [{"kind": k, "target": "t", "reason": "", "at": i} for i, k in enumerate(kinds)]
    back = BeliefState.from_dict({"version": 1, "history": history})
    assert tuple(e.kind for e in back.history) == kinds


def test_a_found_object_is_kept_with_its_evidence_and_survives_saving() -> None:
    from haltnav_agent.planning.belief import BeliefState

    b = BeliefState()
    b.see_object("microwave", "-200004", 6.1, 9.4, 1, evidence="sim detector, 2 looks", at=5.0)
    b.see_object("microwave", "-200004", 6.2, 9.5, 1, confidence=0.9, at=6.0)
    (o,) = b.objects
    assert (o.x, o.y, o.confidence, o.at, o.source) == (6.2, 9.5, 0.9, 6.0, "detector")
    again = BeliefState.from_dict(b.to_dict())
    assert again.objects == b.objects
    assert [e.kind for e in again.history] == ["see_object", "see_object"]
    b.clear()
    assert b.objects  # a closure reset does not forget what was found
    with pytest.raises(UserError, match="finite"):
        b.see_object("tv", "A", float("nan"), 0.0, 1)
