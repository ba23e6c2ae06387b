"""The commonsense prior: shipped as data, extendable, read with light stemming."""

from __future__ import annotations

import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.grounding import ground, load_prior
from haltnav_agent.grounding.prior import default_prior, query_stems
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.resources import bundled_map


def _kinds(text: str) -> set[str]:
    return {k for c in default_prior().cues_in(query_stems(text)) for k in c.entry.kinds}


def test_needs_and_activities_reach_room_kinds() -> None:
    assert "shower" in _kinds("somewhere to take a shower")
    assert "mail_room" in _kinds("I have a parcel to send")
    assert "bedroom" in _kinds("I need to lie down")
    assert "toilet" in _kinds("where can I wash my hands")
    assert {"dining", "cafe"} <= _kinds("I am hungry")
    assert "kitchen" in _kinds("get me a glass of water")
    assert _kinds("the quarterly report") == set()


def test_a_cue_word_that_says_nothing_alone_meets_no_entry() -> None:
    # "hand in" (an assignment) and "pick me up" (a taxi) once met "wash my hands" and
    # "pick up a prescription".
    assert "office" not in _kinds("where can I wash my hands")
    assert "entrance" not in _kinds("I need to pick up a prescription")
    assert "pharmacy" in _kinds("I need to pick up a prescription")


def test_a_named_kind_meets_the_entries_it_serves_with_their_close_substitutes() -> None:
    prior = default_prior()
    cues = prior.cues_for_kinds({"dining": "canteen"})
    assert cues and all(c.cue == "canteen" and c.floor == 0.8 for c in cues)
    assert any(c.entry.kinds.get("cafe", 0) >= 0.8 for c in cues)
    # An entry the words met already is not met twice.
    met = prior.cues_in(query_stems("I am hungry"))
    again = prior.cues_for_kinds({"dining": "canteen"}, met)
    assert {id(c.entry) for c in again}.isdisjoint({id(c.entry) for c in met})


def test_an_object_the_prior_names_is_a_cue() -> None:
    # "oven" is only among the cooking entry's objects, not its cues.
    assert "kitchen" in _kinds("where's the oven")


def test_everyday_requests_ground_on_a_bundled_map() -> None:
    office = load_map(bundled_map("office_floor"), strict=True)
    for text, room in [
        ("where can I wash my hands", "restroom"),
        ("I am hungry", "kitchenette"),
        ("get me a glass of water", "kitchenette"),
        ("I need to print something", "printer_room"),
    ]:
        g = ground(office, text)
        assert g.status == "resolved" and g.place is not None, (text, g.message)
        assert g.place.name == room, (text, g.place.name)
        assert {e.source for e in g.candidates[0].evidence} & {"prior", "kind"}


def test_a_user_prior_extends_the_shipped_one(tmp_path) -> None:
    office = load_map(bundled_map("office_floor"), strict=True)
    assert ground(office, "I need to defragment the mainframe").status == "unknown"
    f = tmp_path / "mine.toml"
    f.write_text('[[entry]]\ncues = ["defragment"]\nkinds = { server_room = 1.0 }\n')
    g = ground(
        office, "I need to defragment the mainframe", prior=default_prior().merged(load_prior(f))
    )
    assert g.place is not None and g.place.name == "server_room"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[[entry]]\ncues = ["x"]\nkinds = { office = 3 }\n', r"kinds\.office = 3.*\(0, 1\]"),
        ("[[entry]]\nkinds = { office = 1 }\n", "non-empty list of cues"),
        ("[[entry]\n", "cannot read prior file"),
        ('[[entry]]\ncues = ["x"]\nasks = "heat it"\n', "entry 1: asks must be a list of phrases"),
    ],
)
def test_a_bad_prior_file_says_what_is_wrong(tmp_path, text: str, match: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(UserError, match=match):
        load_prior(f)
