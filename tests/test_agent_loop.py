"""The GGTD loop with scripted models: bad calls never crash it, budgets end it cleanly."""

from __future__ import annotations

import pytest

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.messages import AssistantMessage, ToolResultMessage
from haltnav_agent.testing import ScriptedLLM


def session(llm, **loop):
    cfg = NavigatorConfig(loop=LoopConfig(**loop)) if loop else None
    return build_sim_session("home_apartment", llm=llm, monitor="none", config=cfg)


def answered_every_call(transcript) -> bool:
    calls = [c.id for m in transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
    results = [m.tool_call_id for m in transcript if isinstance(m, ToolResultMessage)]
    return sorted(calls) == sorted(results)


def test_malformed_json_is_fed_back_and_retried() -> None:
    llm = ScriptedLLM(
        [("get_route", '{"goal": "kitchen"'), ("finish", {"success": False, "message": "x"})]
    )
    ep = session(llm).navigator.run("kitchen", start="study")
    assert ep.status == "failed"
    first = next(m for m in ep.transcript if isinstance(m, ToolResultMessage))
    assert first.is_error and "not a JSON object" in first.content
    # The error went back to the model on its next turn.
    assert any(isinstance(m, ToolResultMessage) and m.is_error for m in llm.requests[1].messages)
    assert answered_every_call(ep.transcript)


def test_unknown_tool_and_unknown_passage() -> None:
    llm = ScriptedLLM(
        [
            ("teleport", {"to": "kitchen"}),
            ("dispatch_snippet", {"instruction": "go", "target_passage": "-999"}),
            ("finish", {"success": False, "message": "gave up"}),
        ]
    )
    ep = session(llm).navigator.run("kitchen", start="study")
    errs = [m for m in ep.transcript if isinstance(m, ToolResultMessage) and m.is_error]
    assert "unknown tool 'teleport'" in errs[0].content
    assert "no passage with id '-999'" in errs[1].content
    assert ep.status == "failed" and ep.steps == 0


def test_passage_not_touching_robot_area_lists_valid_ones() -> None:
    s = session(ScriptedLLM([]))
    m = s.map
    far = m.passages_of(m.find_area("kitchen").id)[0].id
    study_doors = {p.id for p in m.passages_of(m.find_area("study").id)}
    llm = ScriptedLLM(
        [
            ("dispatch_snippet", {"instruction": "go", "target_passage": far}),
            ("finish", {"success": False}),
        ]  # fmt: skip
    )
    s.navigator.llm = llm
    ep = s.navigator.run("kitchen", start="study")
    err = next(m for m in ep.transcript if isinstance(m, ToolResultMessage))
    assert err.is_error and "does not touch the robot's area" in err.content
    assert any(d in err.content for d in study_doors)


def test_iteration_budget() -> None:
    llm = ScriptedLLM([("query_osmag_subgraph", {"center": "robot", "hops": 1})] * 5)
    ep = session(llm, max_iterations=3).navigator.run("kitchen", start="study")
    assert ep.status == "step_budget" and ep.llm_calls == 3
    assert answered_every_call(ep.transcript)


def test_token_budget_answers_pending_calls() -> None:
    llm = ScriptedLLM([("query_osmag_subgraph", {"center": "robot", "hops": 4})] * 5)
    ep = session(llm, max_tokens=500).navigator.run("kitchen", start="study")
    assert ep.status == "token_budget"
    assert answered_every_call(ep.transcript)
    last = ep.transcript[-1]
    assert isinstance(last, ToolResultMessage) and "token budget" in last.content


def test_model_that_never_calls_finish() -> None:
    llm = ScriptedLLM([], when_exhausted="text")
    ep = session(llm).navigator.run("kitchen", start="study")
    assert ep.status == "no_finish"
    assert ep.llm_calls == 3  # one idle turn, nudged twice, then it ends


def test_repeated_invalid_calls_end_the_loop() -> None:
    llm = ScriptedLLM([("get_route", "nonsense")] * 10)
    ep = session(llm, max_consecutive_errors=3).navigator.run("kitchen", start="study")
    assert ep.status == "malformed_calls" and ep.llm_calls == 3


def test_finish_success_is_refused_away_from_goal() -> None:
    llm = ScriptedLLM(
        [("finish", {"success": True, "message": "done"}), ("finish", {"success": False})]
    )
    ep = session(llm).navigator.run("kitchen", start="study")
    first = next(m for m in ep.transcript if isinstance(m, ToolResultMessage))
    assert first.is_error and "not at the goal" in first.content
    assert ep.status == "failed" and not ep.success


def test_calls_after_finish_are_not_executed() -> None:
    llm = ScriptedLLM([[("finish", {"success": False, "message": "stop"}), ("replan", {})]])
    ep = session(llm).navigator.run("kitchen", start="study")
    last = ep.transcript[-1]
    assert isinstance(last, ToolResultMessage) and last.content.startswith("not executed")
    assert answered_every_call(ep.transcript)


def test_an_unknown_goal_is_a_tool_result_the_model_answers() -> None:
    # The loop does not end the episode on words the map lacks: the model reads find_places'
    # empty result and answers with a question (here: it asks back).
    question = "There is no swimming pool here. Shall I take you to the bathroom instead?"
    llm = ScriptedLLM(
        [
            ("find_places", {"query": "the swimming pool"}),
            ("finish", {"success": False, "message": question}),
        ]
    )
    ep = session(llm).navigator.run("the swimming pool", start="study")
    assert ep.status == "unresolved_goal" and ep.llm_calls == 2 and ep.message == question
    found = next(m for m in ep.transcript if isinstance(m, ToolResultMessage))
    assert not found.is_error and found.data is not None and found.data["status"] == "unknown"
    assert "NO PLACE matches 'the swimming pool'" in found.content
    assert ep.goal_area is None


def test_an_unknown_goal_answered_by_trying_candidates_is_an_ordinary_episode() -> None:
    # The model knows better than the grounder: after the empty search it sets two places to
    # try in turn itself, and the episode goes on to the first.
    llm = ScriptedLLM(
        [
            ("find_places", {"query": "somewhere to cool off"}),
            ("set_goal", {"candidates": ["bathroom", "kitchen"]}),
            ("finish", {"success": False, "message": "stopping here"}),
        ]
    )
    ep = session(llm).navigator.run("somewhere to cool off", start="study")
    goal_set = [m for m in ep.transcript if isinstance(m, ToolResultMessage)][1]
    assert goal_set.data is not None and goal_set.data["name"] == "bathroom"
    assert goal_set.data["alternatives"] == ["kitchen"]
    # A goal was set, so a plain failure is the model's, not an unresolved goal.
    assert ep.status == "failed" and ep.goal_name == "bathroom"


def test_llm_error_is_a_status() -> None:
    ep = session(ScriptedLLM([])).navigator.run("kitchen", start="study")
    assert ep.status == "llm_error"


@pytest.mark.parametrize("hops", [0, 5])
def test_out_of_range_hops_is_an_error_result(hops: int) -> None:
    llm = ScriptedLLM(
        [
            ("query_osmag_subgraph", {"center": "robot", "hops": hops}),
            ("finish", {"success": False}),
        ]
    )
    ep = session(llm).navigator.run("kitchen", start="study")
    res = next(m for m in ep.transcript if isinstance(m, ToolResultMessage))
    assert res.is_error == (hops > 4)


def _call_ids(transcript) -> list[str]:
    return [c.id for m in transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]


def test_call_ids_stay_unique_once_the_window_fills() -> None:
    # 20 lookups and a finish: the 16-message window drops the first calls after a few turns.
    look = ("query_osmag_subgraph", {"center": "robot", "hops": 1})
    llm = ScriptedLLM([look] * 20 + [("finish", {"success": False, "message": "done looking"})])
    ep = session(llm, window_messages=16).navigator.run("kitchen", start="study")
    ids = _call_ids(ep.transcript)
    assert ep.llm_calls == 21 and len(ids) == 21
    assert ids == [f"call_{i}" for i in range(1, 22)]  # the scripted model mints them unique
    assert answered_every_call(ep.transcript)
    # What the model was shown never pairs a result with another turn's call.
    assert all(answered_every_call(r.messages[2:]) for r in llm.requests[1:])


def test_a_backend_that_repeats_ids_gets_them_replaced() -> None:
    from haltnav_agent.messages import ToolCall
    from haltnav_agent.testing import FunctionLLM

    turns: list[int] = []

    def same_id(messages, tools, settings):  # a server that numbers each reply from 0
        turns.append(1)
        if len(turns) > 4:
            return ToolCall(id="call_0", name="finish", arguments={"success": False})
        return [
            ToolCall(id="call_0", name="query_osmag_subgraph", arguments={"hops": 1}),
            ToolCall(id="", name="query_osmag_subgraph", arguments={"hops": 2}),
        ]

    ep = session(FunctionLLM(same_id), window_messages=4).navigator.run("kitchen", start="study")
    ids = _call_ids(ep.transcript)
    assert ep.status == "failed" and len(ids) == 9
    assert len(set(ids)) == len(ids) and ids[0] == "call_0"
    assert answered_every_call(ep.transcript)


def test_the_refs_find_places_lists_are_values_set_goal_may_take_next_turn() -> None:
    # Constrained decoding reads allowed values per turn: computed once before the first
    # turn, they never held the refs a search lists.
    llm = ScriptedLLM(
        [
            ("find_places", {"query": "take me to the fridge"}),
            ("set_goal", {"place": "fridge in kitchen"}),
            ("finish", {"success": False, "message": "stopping here"}),
        ]
    )
    session(llm).navigator.run("take me to the fridge", start="study")
    first, second = (r.settings.allowed_values["place"] for r in llm.requests[:2])
    assert "fridge in kitchen" not in first and "fridge in kitchen" in second


def test_each_room_searched_earns_the_dispatcher_more_calls() -> None:
    from haltnav_agent.agent.episode import Episode

    def search(per_room: int) -> Episode:
        loop = LoopConfig(max_iterations=10, calls_per_room_searched=per_room)
        s = build_sim_session(
            "home_apartment", hide_objects=True, config=NavigatorConfig(loop=loop)
        )
        return s.navigator.run("find the printer", start="hallway")

    # The printer is in the third room searched: 15 calls, more than I_max = 10.
    flat = search(0)
    assert flat.status == "step_budget" and flat.llm_calls == 10 and not flat.object_found
    grown = search(6)
    assert grown.success and grown.object_found and grown.llm_calls > 10
    assert grown.rooms_searched is not None and len(grown.rooms_searched) >= 2
