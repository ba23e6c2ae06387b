"""The labelled goal set over the descriptive maps: it runs, and the offline grounder's accuracy."""

from __future__ import annotations

import collections

import pytest

from haltnav_agent.bench.grounding_eval import (
    CATEGORIES,
    default_goal_set,
    evaluate_grounding,
    load_goal_set,
)
from haltnav_agent.resources import grounding_maps


@pytest.fixture(scope="module")
def evaluation():
    return evaluate_grounding(load_goal_set(default_goal_set()))


def test_the_goal_set_is_large_and_covers_every_category() -> None:
    items = load_goal_set(default_goal_set())
    assert len(items) >= 100
    assert set(collections.Counter(i.category for i in items)) == set(CATEGORIES)
    maps = {i.map for i in items}
    assert len(maps) >= 3 and maps <= {p.stem for p in grounding_maps()}


def test_the_descriptive_maps_have_no_object_tags() -> None:
    from haltnav_agent.osmag.parse import load_map

    for p in grounding_maps():
        m = load_map(p, strict=True)
        assert not m.object_index, p.name


def test_offline_accuracy(evaluation) -> None:
    # Measured 87.2% (130 of 149) when this test was written; the target is 90% overall
    # and 75% per category. The floor here guards against regressions, not the target.
    assert evaluation.accuracy >= 0.85, evaluation.table()
    acc = evaluation.category_accuracy()
    assert min(acc.values()) >= 0.70, evaluation.table()
    assert acc["name"] >= 0.95 and acc["level"] >= 0.9, evaluation.table()
