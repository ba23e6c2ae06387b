"""The labelled goal sets over the descriptive maps: they run, and the offline grounder's accuracy.

Three sets, measured together (``haltnav ground --eval FILE``):

- ``goals.jsonl`` (149), labelled before the prior existed;
- ``heldout.jsonl`` (166), written before this round of method and vocabulary work, with three
  building types the first set lacks (a mall, an office headquarters, a university) and the
  bundled homes; its misses were read while the vocabulary was widened, so it is no longer blind;
- ``blind.jsonl`` (60), written after that work and never tuned on: the honest figure.
"""

from __future__ import annotations

import collections

import pytest

from haltnav_agent.bench.grounding_eval import (
    CATEGORIES,
    GroundingEval,
    default_goal_set,
    evaluate_grounding,
    load_goal_set,
)
from haltnav_agent.resources import grounding_maps

SETS = default_goal_set().parent
# (overall, every category) floors, a little under what was measured when they were set:
# goals 97.3% (min activity 93.5%), held-out 96.4% (min synonym 94.9%), blind 85.0% (min
# activity 82.1%). The target is 90% overall and 75% per category.
FLOORS = {"goals": (0.95, 0.90), "heldout": (0.94, 0.90), "blind": (0.83, 0.80)}


@pytest.fixture(scope="module", params=sorted(FLOORS))
def evaluation(request) -> tuple[str, GroundingEval]:  # type: ignore[no-untyped-def]
    return request.param, evaluate_grounding(load_goal_set(SETS / f"{request.param}.jsonl"))


def test_the_goal_set_is_large_and_covers_every_category() -> None:
    items = load_goal_set(default_goal_set())
    assert len(items) >= 100
    assert set(collections.Counter(i.category for i in items)) == set(CATEGORIES)
    maps = {i.map for i in items}
    assert len(maps) >= 3 and maps <= {p.stem for p in grounding_maps()}


def test_the_held_out_sets_use_buildings_the_goal_set_does_not() -> None:
    first = {i.map for i in load_goal_set(default_goal_set())}
    for name in ("heldout", "blind"):
        items = load_goal_set(SETS / f"{name}.jsonl")
        assert set(collections.Counter(i.category for i in items)) == set(CATEGORIES), name
        assert len({i.map for i in items} - first) >= 3, name
        # Written independently: no request of the first set is asked again from the same
        # place (a few short phrasings, "the front desk", recur on other maps).
        first_asks = {
            (i.map, i.start, i.text.casefold()) for i in load_goal_set(default_goal_set())
        }
        assert not {(i.map, i.start, i.text.casefold()) for i in items} & first_asks, name


def test_the_descriptive_maps_have_no_object_tags() -> None:
    from haltnav_agent.osmag.parse import load_map

    for p in grounding_maps():
        m = load_map(p, strict=True)
        assert not m.object_index, p.name


def test_offline_accuracy(evaluation: tuple[str, GroundingEval]) -> None:
    name, ev = evaluation
    overall, each = FLOORS[name]
    assert ev.accuracy >= overall, (name, ev.table())
    acc = ev.category_accuracy()
    assert min(acc.values()) >= each, (name, ev.table())
    assert acc["name"] >= 0.95 and acc["level"] >= 0.9, (name, ev.table())
