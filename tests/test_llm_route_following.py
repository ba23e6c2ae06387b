"""The offline dispatcher reads typed tool results, from live messages and from JSON alike."""

from __future__ import annotations

import dataclasses

from haltnav_agent.agent.events import SnippetDispatched
from haltnav_agent.agent.factory import build_sim_session
from haltnav_agent.agent.llm.route_following import RouteFollowingLLM
from haltnav_agent.agent.tools import NAV_TOOLS, DispatchOutput, RouteOutput
from haltnav_agent.grounding import Grounding, ground
from haltnav_agent.messages import (
    AssistantMessage,
    LLMSettings,
    SystemMessage,
    ToolResultMessage,
    message_adapter,
)
from haltnav_agent.osmag.model import OsmAGMap


def test_decisions_are_the_same_on_a_transcript_rebuilt_from_json() -> None:
    s = build_sim_session("home_apartment", obstacles=("-200014",))
    ep = s.navigator.run("master_bedroom", start="living_room")
    assert ep.success and ep.halts >= 1 and "-200014" in ep.invalidated
    live = list(ep.transcript)
    outputs = [m.output for m in live if isinstance(m, ToolResultMessage)]
    assert any(isinstance(o, DispatchOutput) and o.status == "halted" for o in outputs)
    rebuilt = message_adapter.validate_python(message_adapter.dump_python(live, mode="json"))
    assert all(m.output is None for m in rebuilt if isinstance(m, ToolResultMessage))
    specs = [t.spec for t in NAV_TOOLS]
    system = SystemMessage(content="system")
    turns = 0
    for i, msg in enumerate(live):
        if not isinstance(msg, AssistantMessage):
            continue
        a = RouteFollowingLLM(s.map).complete([system, *live[:i]], specs, LLMSettings())
        b = RouteFollowingLLM(s.map).complete([system, *rebuilt[:i]], specs, LLMSettings())
        ca, cb = a.message.tool_calls[0], b.message.tool_calls[0]
        assert (ca.name, ca.arguments) == (cb.name, cb.arguments)
        turns += 1
    assert turns == ep.llm_calls


def test_rooms_to_pass_are_read_from_the_instruction_in_order() -> None:
    from haltnav_agent.agent.llm.route_following import kinds_to_avoid, rooms_to_pass
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    m = load_map(bundled_map("office_floor"))

    def names(text: str) -> list[str]:
        return [m.areas[a].label for a in rooms_to_pass(m, text)]

    l0 = (
        "Leave the office 311 through the door into the F3-COR-04, then turn left and go "
        "through the door into the kitchenette, and stop at the coffee machine."
    )
    assert names(l0) == ["F3-COR-04", "kitchenette"]
    l1 = "Go past the F3-COR-04, the kitchenette and the F3-COR-02 to the lab vision and stop."
    assert names(l1) == ["F3-COR-04", "kitchenette", "F3-COR-02"]
    assert names("Go via the kitchenette to the lab vision.") == ["kitchenette"]
    assert names("Go past the window and the moon to the lab vision.") == []
    assert names("Go to the lab vision.") == []
    assert kinds_to_avoid("take me upstairs, avoid the stairs") == ["stairs"]
    assert kinds_to_avoid("go up by the lift please") == ["stairs"]
    assert kinds_to_avoid("go to the kitchen") == []
    assert kinds_to_avoid("upstairs, but not by the lift") == ["elevator"]
    assert kinds_to_avoid("don't take the elevator") == ["elevator"]


def _goal_in(m: OsmAGMap, goal: str, instruction: str) -> Grounding:
    """``goal`` grounded, carrying the whole instruction as its words (what the model sees).

    Picking the goal out of a sentence that names other rooms is the grounder's job; these
    tests are about what the dispatcher does with the rest.
    """
    return dataclasses.replace(ground(m, goal), query=instruction)


def test_an_instruction_naming_a_room_to_pass_is_honoured() -> None:
    s = build_sim_session("home_apartment", monitor="none")
    ep = s.navigator.run(
        _goal_in(s.map, "kitchen", "go to the kitchen through the bathroom"), start="study"
    )
    entered = [e.to_area for e in ep.events if isinstance(e, SnippetDispatched)]
    bathroom = s.map.find_area("bathroom").id
    assert ep.success and bathroom in entered
    calls = [c for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
    assert any(c.name == "get_route" and c.arguments.get("via") == [bathroom] for c in calls)


def test_a_room_to_pass_that_is_cut_off_is_dropped_not_fatal() -> None:
    s = build_sim_session("home_apartment", monitor="none")
    for pid in ("-200013", "-200016"):  # both bathroom doors
        s.planner.invalidate_passage(pid, "test")
    ep = s.navigator.run(
        _goal_in(s.map, "kitchen", "go to the kitchen through the bathroom"), start="study"
    )
    assert ep.success
    results = [m.output for m in ep.transcript if isinstance(m, ToolResultMessage)]
    assert any(isinstance(o, RouteOutput) and o.status == "unmet" for o in results)
    calls = [c for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
    assert any(c.name == "get_route" and c.arguments.get("via") == [] for c in calls)


def test_avoiding_the_stairs_on_two_floors_ends_saying_why() -> None:
    s = build_sim_session("home_townhouse", monitor="none")
    ep = s.navigator.run("bedroom_2 without the stairs", start="kitchen")
    assert ep.status == "no_route" and ep.snippets == 0
    assert "level 2 is reachable only through stairs ST-1" in ep.message


def test_a_long_route_description_keeps_its_goal_for_find_places() -> None:
    from haltnav_agent.agent.llm.route_following import _query
    from haltnav_agent.agent.tools.find_places import QUERY_CHARS

    steps = ", then go through the door into the corridor" * 12
    words = f"Leave the study{steps}, and stop in the kitchen."
    q = _query(words)
    assert len(q) <= QUERY_CHARS and q.endswith("stop in the kitchen.")
    assert not q.startswith(" ") and _query("take me to the kitchen") == "take me to the kitchen"


def test_more_rooms_to_pass_than_get_route_takes_are_spread_not_refused() -> None:
    from haltnav_agent.agent.llm.route_following import spread
    from haltnav_agent.agent.tools.get_route import MAX_VIA

    rooms = [f"r{i}" for i in range(14)]
    kept = spread(rooms, MAX_VIA)
    assert len(kept) == MAX_VIA and kept[0] == "r0" and kept[-1] == "r13"
    assert kept == sorted(kept, key=rooms.index)  # in the described order
    assert spread(rooms[:3], MAX_VIA) == rooms[:3]
    # A description past more rooms than the tool takes (the bundled maps have no route past
    # more than five, so the route's rooms are named three times over): the episode drives,
    # it is not refused by the tool's own limit.
    s = build_sim_session("office_floor", monitor="none")
    route = s.planner.route("office_311", "lab_vision")
    names = [s.map.areas[a].label for a in route.areas[1:-1]]
    assert len(names) > 2
    words = "Go past " + ", ".join(f"the {n}" for n in names * 3) + " to the lab vision."
    ep = s.navigator.run(_goal_in(s.map, "lab_vision", words), start="office_311")
    calls = [c for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
    vias = [c.arguments["via"] for c in calls if c.name == "get_route" and c.arguments.get("via")]
    assert vias and all(len(v) <= MAX_VIA for v in vias)
    assert ep.success, ep.message
