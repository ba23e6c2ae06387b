"""The SmolLM2 likelihood ranker for grounding, against the real model (the [local] extra)."""

from __future__ import annotations

import sys

import pytest

from haltnav_agent.agent.llm.lm_ranker import LMRanker
from haltnav_agent.errors import DependencyMissing, LLMError


def test_missing_transformers_says_how_to_install(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "transformers", None)
    with pytest.raises(DependencyMissing, match=r"haltnav-agent\[local\]"):
        LMRanker().load()


def test_a_folder_that_is_no_model_is_an_llm_error(tmp_path) -> None:
    pytest.importorskip("transformers")
    with pytest.raises(LLMError, match="cannot load ranking model"):
        LMRanker(tmp_path).load()


@pytest.fixture(scope="module")
def smollm2() -> LMRanker:
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    r = LMRanker()
    try:
        r.load()
    except DependencyMissing as exc:
        pytest.skip(str(exc))
    return r


@pytest.mark.slow
def test_smollm2_links_activities_to_rooms(smollm2: LMRanker) -> None:
    names = ["Laundry", "Library", "Gym", "Bar"]
    # Clear cases only (margins of several nats when written), so no float's last bit matters.
    for request, room in [("where can I lift weights", "Gym"), ("I would like a beer", "Bar")]:
        scores = smollm2.score(request, names)
        assert len(scores) == len(names)
        assert max(zip(scores, names, strict=True))[1] == room, (request, scores)


@pytest.mark.slow
def test_smollm2_ranks_rooms_where_the_offline_grounder_finds_none(smollm2: LMRanker) -> None:
    from haltnav_agent.grounding import ground
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    m = load_map(bundled_map("home_studio_loft"))
    # A need the commonsense prior does not hold (it knows beer is kept in a kitchen).
    text = "I want to do some pilates"
    assert ground(m, text).status == "unknown"
    g = ground(m, text, ranker=smollm2)
    # What the 135M model prefers is its own business; the ranking is its, one weight each.
    assert g.status == "resolved" and {c.place.name for c in g.candidates} == {
        a.name for a in m.leaf_areas()
    }
    lm = [c.evidence[-1] for c in g.candidates]
    assert all(e.source == "lm" for e in lm)
    assert abs(sum(e.weight for e in lm) - 1.0) < 0.05
