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
    assert {"reset", "see_object", "expire", "merge"} <= set(kinds)
    history = [{"kind": k, "target": "t", "reason": "", "at": i} for i, k in enumerate(kinds)]
    back = BeliefState.from_dict({"version": 1, "history": history})
    assert tuple(e.kind for e in back.history) == kinds


# ---- evidence, merging, expiry -------------------------------------------------------------


def test_every_update_records_its_evidence(strip: Planner) -> None:
    import time

    from haltnav_agent.planning.belief import Entry

    t = time.time()
    strip.invalidate_passage("ac", "person", at=t - 5, source="halt", confidence=0.7)
    strip.block_pair("D", "ad", "db", "boxes", at=t - 4, source="collision")
    strip.block_area("C", "wet", at=t - 3)
    seen = strip.belief.see_object("cup", "A", 1.0, 3.0, 1, evidence="yolo 0.9", confidence=0.9)
    strip.restore_passage("bc1", "passed", source="halt")
    kinds = {(e.kind, e.target, e.evidence.source) for e in strip.belief.entries()}
    assert kinds == {
        ("passage_closed", "ac", "halt"),
        ("pair_blocked", "D|ad|db", "collision"),
        ("area_blocked", "C", "operator"),
        ("object_seen", "A|cup", "detector"),
        ("passage_open", "bc1", "halt"),
    }
    assert strip.belief.closed["ac"].confidence == 0.7
    assert seen == Entry("object_seen", "A|cup", strip.belief.objects["A|cup"])
    assert seen.evidence.where == (1.0, 3.0, 1) and seen.evidence.reason == "yolo 0.9"
    # The planner's arrays follow the belief: C blocked, ac closed.
    with pytest.raises(NoRoute):
        strip.route("A", "B")
    with pytest.raises(UserError, match="unknown evidence source"):
        strip.invalidate_passage("dc", source="gossip")
    with pytest.raises(UserError, match="confidence"):
        strip.invalidate_passage("dc", confidence=1.5)
    with pytest.raises(UserError, match="finite"):
        strip.belief.see_object("cup", "A", float("nan"), 0.0, 1)


def test_see_object_has_the_signature_other_modules_call() -> None:
    import inspect

    from haltnav_agent.planning.belief import BeliefState as State

    sig = inspect.signature(State.see_object)
    assert str(sig) == (
        "(self, name: 'str', area: 'str', x: 'float', y: 'float', level: 'int', *, "
        "source: 'str' = 'detector', evidence: 'str' = '', confidence: 'float' = 1.0, "
        "at: 'float | None' = None) -> 'Entry'"
    )


def test_merge_rule_later_then_more_confident_and_evidence_beats_the_map() -> None:
    from haltnav_agent.planning.belief import Entry, Evidence, supersedes

    old = Evidence("halt", 10.0, "halt", 0.9)
    assert supersedes(Evidence("seen open", 11.0, "halt", 0.2), old)
    assert not supersedes(Evidence("older", 9.0, "operator", 1.0), old)
    assert supersedes(Evidence("same time, surer", 10.0, "robot", 1.0), old)
    assert not supersedes(Evidence("same time, less sure", 10.0, "robot", 0.5), old)
    assert supersedes(Evidence("halt", 10.0, "halt", 0.9, expires=10.0), old)
    assert not supersedes(old, old)
    the_map = Evidence("closed in the map file", 99.0, "map")
    assert supersedes(Evidence("passed", 1.0, "halt"), the_map)
    assert not supersedes(the_map, Evidence("passed", 1.0, "halt"))

    state = BeliefState()
    closed = Entry("passage_closed", "P", old)
    assert state.merge(closed) and not state.merge(closed)
    assert state.merge(Entry("passage_open", "P", Evidence("passed", 12.0, "robot")))
    assert "P" not in state.closed and state.seen_open["P"].at == 12.0
    # An older block from another robot does not undo a newer clear.
    assert not state.merge(Entry("passage_closed", "P", Evidence("late news", 11.0, "robot")))
    state.merge(Entry("pair_open", "D|db|ad", Evidence("cleared", 20.0)))
    assert not state.merge(Entry("pair_blocked", "D|ad|db", Evidence("old", 19.0)))
    assert not state.blocked_pairs


def test_expired_entries_become_uncertain_and_cost_a_penalty_not_a_wall(tmp_path: Path) -> None:
    from haltnav_agent.planning.belief import BeliefPolicy

    def planner(penalty: float) -> Planner:
        policy = BeliefPolicy({"passage_closed": None}, {}, penalty)
        return Planner(strip_map(), cache_dir=tmp_path, policy=policy)

    pl = planner(0.0)
    short = pl.route("D", "A")
    assert short.passages == ("ad",)
    pl.invalidate_passage("ad", "door shut", at=100.0, source="halt")
    detour = pl.route("D", "A")
    assert "ad" not in detour.passages
    saved = detour.cost_m - short.cost_m
    assert saved > 0
    for penalty, through in ((saved / 2, True), (saved * 2, False)):
        pl = planner(penalty)
        pl.invalidate_passage("ad", "door shut", at=100.0, source="halt")
        assert pl.expire(0.0, now=200.0)
        assert [e.target for e in pl.uncertain()] == ["ad"]
        route = pl.route("D", "A")
        # Worth a look only when the detour it saves is longer than the penalty.
        assert ("ad" in route.passages) is through
        if through:
            assert route.cost_m == short.cost_m  # the penalty steers; it is not distance
    # Expiry is stored: the entry is still there, marked, and its text says so.
    e = pl.belief.closed["ad"]
    assert e.uncertain(300.0) and e.reason == "door shut"
    assert e.describe("closed", 100.0 + 12 * 60) == "closed 12 min ago, visual halt, uncertain"


def test_entries_expire_by_their_time_to_live_without_any_update(tmp_path: Path) -> None:
    import time

    from haltnav_agent.planning.belief import BeliefPolicy

    policy = BeliefPolicy({"passage_closed": 60.0}, {"operator": None}, 0.0)
    pl = Planner(strip_map(), cache_dir=tmp_path, policy=policy)
    pl.invalidate_passage("ad", "shut", at=time.time() - 61, source="halt")
    assert pl.route("D", "A").passages == ("ad",)  # past its 60 s: uncertain, penalty 0
    pl.invalidate_passage("ad", "shut again", source="halt")
    assert "ad" not in pl.route("D", "A").passages
    pl.invalidate_passage("ad", "operator says", at=time.time() - 10_000)
    assert "ad" not in pl.route("D", "A").passages  # an operator's block holds until cleared


def test_policy_file_overrides_the_packaged_one_and_bad_keys_are_named(tmp_path: Path) -> None:
    from haltnav_agent.planning.belief import BeliefPolicy

    base = BeliefPolicy.load()
    assert (
        base.ttl("passage_closed", "halt") == 14400 and base.ttl("area_blocked", "operator") is None
    )
    f = tmp_path / "mine.toml"
    f.write_text('uncertain_penalty_m = 8\n[ttl_s]\npair_blocked = "never"\n')
    mine = BeliefPolicy.load(f)
    assert mine.uncertain_penalty_m == 8.0 and mine.ttl("pair_blocked", "halt") is None
    assert mine.ttl("passage_closed", "halt") == 14400
    f.write_text("[ttl_s]\ndoor = 5\n")
    with pytest.raises(UserError, match=r"unknown belief policy name.*mine.toml: door"):
        BeliefPolicy.load(f)
    f.write_text("[ttl_s]\npassage_closed = -5\n")
    with pytest.raises(UserError, match="passage_closed"):
        BeliefPolicy.load(f)


def test_saved_state_keeps_every_field_and_version_1_files_still_load(strip: Planner) -> None:
    strip.invalidate_passage("ac", "person", at=5.0, source="halt", confidence=0.6)
    strip.belief.see_object("cup", "A", 1.0, 3.0, 1, at=8.0)
    strip.block_pair("D", "ad", "db", "boxes", at=6.0)
    strip.restore_pair("D", "db", "ad", "moved", at=9.0)
    strip.expire(0.0, now=10.0)
    back = BeliefState.from_dict(json.loads(json.dumps(strip.belief.to_dict())))
    assert back.entries() == strip.belief.entries() and back.history == strip.belief.history
    v1 = {"version": 1, "closed": {"ac": {"reason": "x", "at": 1.0, "source": "belief"}}}
    old = BeliefState.from_dict(v1)
    assert old.closed["ac"].source == "operator" and old.closed["ac"].confidence == 1.0
    with pytest.raises(UserError, match="no position"):
        BeliefState.from_dict({"version": 2, "objects": {"A|cup": {"at": 1.0}}})


def test_probing_a_detour_leaves_no_entry_behind(strip: Planner, tmp_path: Path) -> None:
    import time

    from haltnav_agent.beliefstore import open_store
    from haltnav_agent.planning.belief import Entry, Evidence
    from haltnav_agent.planning.route import detour_exists

    store = open_store(tmp_path / "b.db", writer="me")
    strip.attach_store(store)
    other = open_store(tmp_path / "b.db", writer="another robot")
    other.write([Entry("area_blocked", "C", Evidence("wet", time.time(), "halt"))])
    assert detour_exists(strip, "ad", "D", "A")
    # The probe wrote nothing, and news that came in meanwhile is not lost with the trial.
    assert [e.target for e in store.read(0).entries] == ["C"]
    strip.pull()
    assert list(strip.belief.blocked_areas) == ["C"]
    assert [e.kind for e in strip.belief.history] == ["merge"]


def test_a_found_object_is_kept_with_its_evidence_and_survives_saving() -> None:
    b = BeliefState()
    b.see_object("microwave", "-200004", 6.1, 9.4, 1, evidence="sim detector, 2 looks", at=5.0)
    b.see_object("microwave", "-200004", 6.2, 9.5, 1, confidence=0.9, at=6.0)
    (o,) = b.objects.values()  # a later sighting of the same name in the same area replaces it
    assert (o.where, o.confidence, o.at, o.source) == ((6.2, 9.5, 1), 0.9, 6.0, "detector")
    again = BeliefState.from_dict(b.to_dict())
    assert again.objects == b.objects
    assert [e.kind for e in again.history] == ["see_object", "see_object"]
    with pytest.raises(UserError, match="finite"):
        b.see_object("tv", "A", float("nan"), 0.0, 1)
