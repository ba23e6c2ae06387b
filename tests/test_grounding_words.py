"""Query words against area names: stems, synonyms, compounds, roots and initials."""

from __future__ import annotations

from haltnav_agent.grounding.words import root, word_evidence
from haltnav_agent.osmag.model import Area


def _area(name: str) -> Area:
    return Area("-1", name, "1", "room", ((0, 0), (1, 0), (1, 1)), (), tags={"name": name})


def _sources(words: list[str], name: str) -> set[str]:
    return {src for src, _, _ in word_evidence(words, _area(name))}


def test_compounds_meet_on_their_first_part() -> None:
    # "bookshop" and "Bookstore" end in different kind words but sell the same thing.
    assert _sources(["bookshop"], "Bookstore") == {"word"}
    assert _sources(["book"], "Bookstore") == {"word"}
    assert _sources(["bookshop"], "Toy Shop") == set()


def test_roots_meet_derived_forms() -> None:
    assert root("counsellor") == root("counselling") == "counsel"
    assert root("water") == "water" and root("printer") == "print"
    assert _sources(["counsellor"], "Counselling Room") == {"form"}
    assert _sources(["counsel"], "Water Store") == set()


def test_initials_meet_a_code_in_the_name_but_never_a_kind_code() -> None:
    ev = word_evidence(["speak", "human", "resources"], _area("HR Office"))
    assert [(s, d) for s, d, _ in ev] == [("initials", "human resources -> HR")]
    # "ST" is how floor plans code stairs: "something tasty" must not lead there.
    assert _sources(["something", "tasty"], "E1-ST-09") == set()
