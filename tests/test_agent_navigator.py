"""End to end with the offline dispatcher: every bundled map, closed doors, the ablation."""

from __future__ import annotations

import functools

import pytest

from haltnav_agent.agent.compose import build_sim_session, default_start
from haltnav_agent.agent.demo import choose_blocked_door
from haltnav_agent.agent.tools import NAV_TOOLS
from haltnav_agent.errors import UserError
from haltnav_agent.messages import AssistantMessage, ToolResultMessage
from haltnav_agent.resources import bundled_maps

MAPS = [p.stem for p in bundled_maps()]
TOOL_NAMES = {t.name for t in NAV_TOOLS}


def goal_rooms(session, n: int = 2) -> list[str]:
    m = session.map
    rooms = [a for a in m.leaf_areas() if a.area_type == "room" and a.objects]
    return [rooms[-1].id, rooms[len(rooms) // 2].id][:n]


@pytest.mark.parametrize("map_name", MAPS)
def test_reaches_goal_in_standard_setting(map_name: str) -> None:
    s = build_sim_session(map_name)
    for goal in goal_rooms(s):
        start = default_start(s.map, s.planner, goal)
        ep = s.navigator.run(goal, start=start)
        assert ep.status == "succeeded", (map_name, goal, ep.message)
        assert ep.halts == 0 and ep.collisions == 0
        calls = [c for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
        assert all(c.name in TOOL_NAMES and c.arguments is not None for c in calls)
        assert not any(m.is_error for m in ep.transcript if isinstance(m, ToolResultMessage))


@functools.cache
def _blocked_case(map_name: str):
    s = build_sim_session(map_name)
    for goal in goal_rooms(s):
        start = default_start(s.map, s.planner, goal)
        try:
            door = choose_blocked_door(s.map, s.planner, start, goal)
        except UserError:
            continue
        return start, goal, door
    return None


DETOUR_MAPS = [m for m in MAPS if _blocked_case(m) is not None]


# Episodes are deterministic (seeded world, offline dispatcher): the detour tests and the
# ablation read the same runs instead of driving each one twice.
@functools.cache
def run_blocked(map_name: str, monitor: str):
    start, goal, door = _blocked_case(map_name)
    s = build_sim_session(map_name, monitor=monitor, obstacles=(door,))
    return door, s.navigator.run(goal, start=start)


def test_some_maps_have_detours() -> None:
    assert len(DETOUR_MAPS) >= 4


@pytest.mark.parametrize("map_name", DETOUR_MAPS)
def test_full_monitor_detours_around_a_closed_door(map_name: str) -> None:
    door, ep = run_blocked(map_name, "full")
    assert ep.status == "succeeded", ep.message
    assert door in ep.invalidated and ep.halts >= 1 and ep.replans >= 1
    assert ep.belief["closed"][door]["reason"]


def test_ablation_over_bundled_maps() -> None:
    """Full monitor: halt, invalidate, detour everywhere. Without it: no halts, wasted steps."""
    runs = {
        mon: [run_blocked(m, mon)[1] for m in DETOUR_MAPS] for mon in ("none", "collision", "full")
    }
    full, none = runs["full"], runs["none"]
    assert all(ep.success and ep.halts >= 1 and ep.invalidated for ep in full)
    assert all(ep.halts == 0 and not ep.invalidated for ep in none)
    # Without halting the robot pushes at the closed door until its policy gives up, and only
    # gets through where its own wandering happens to end nearer another way.
    assert sum(ep.steps for ep in none) > sum(ep.steps for ep in full)
    assert sum(ep.success for ep in none) < len(none)
    # Collision-only halting recovers sometimes: where the robot pushes into the obstacle. Where
    # it never touches it (objects in the rooms can stop it short of the door) the collision
    # monitor has nothing to fire on and the run is the no-monitor one.
    collision = runs["collision"]
    assert any(ep.collisions for ep in none), "no run pushed at the obstacle: nothing to compare"
    for n, c in zip(none, collision, strict=True):
        if not n.collisions:
            assert (c.success, c.steps, c.halts) == (n.success, n.steps, 0)
        elif not n.success:
            assert c.success and c.halts and c.collisions
    assert sum(ep.success for ep in none) < sum(ep.success for ep in collision) <= len(full)


def test_no_route_is_reported_cleanly() -> None:
    s = build_sim_session("home_studio_loft")
    m = s.map
    goal = goal_rooms(s, 1)[0]
    start = default_start(m, s.planner, goal)
    door = s.planner.route(start, goal).passages[-1]  # the loft has no loops: a cut
    s2 = build_sim_session("home_studio_loft", obstacles=(door,))
    ep = s2.navigator.run(goal, start=start)
    assert ep.status == "no_route" and not ep.success
    assert door in ep.invalidated


def test_navigator_and_a_hand_built_context_share_their_budgets() -> None:
    import dataclasses

    from haltnav_agent.agent.context import NavContext
    from haltnav_agent.agent.navigator import NavigatorConfig

    cfg = NavigatorConfig()
    ctx = {f.name: f.default for f in dataclasses.fields(NavContext)}
    for name in ("snippet_max_steps", "max_total_steps", "goal_radius_m"):
        assert ctx[name] == getattr(cfg, name), name


# ---- the words reach the dispatcher; it grounds them --------------------------------------


def _scripted_to_the_fridge(words: str):  # type: ignore[no-untyped-def]
    """A session whose scripted model grounds ``words`` and drives the planned route."""
    from haltnav_agent.testing import ScriptedLLM

    s = build_sim_session("home_apartment", llm=ScriptedLLM([]), monitor="none")
    obs = s.navigator.start_at("study")
    p = obs.pose
    fridge = s.map.object_index["fridge"][0]
    route = s.planner.route((p.x, p.y, p.level), fridge)
    ref = f"fridge in {s.map.areas[fridge].label}"
    script = [
        ("find_places", {"query": words}),
        ("set_goal", {"place": ref}),
        ("get_route", {"goal": "goal"}),
        *[
            ("dispatch_snippet", {"instruction": "Go on.", "target_passage": pid})
            for pid in route.passages
        ],
        ("dispatch_snippet", {"instruction": "Go to the fridge.", "goal": "goal"}),
        ("finish", {"success": True, "message": "at the fridge"}),
    ]
    s.navigator.llm = ScriptedLLM(script)
    return s


def test_a_scripted_episode_starts_by_grounding_the_words_itself() -> None:
    words = "could you take me to the fridge please"
    s = _scripted_to_the_fridge(words)
    ep = s.navigator.run(words)
    assert ep.status == "succeeded", ep.message
    calls = [c.name for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
    assert calls[:3] == ["find_places", "set_goal", "get_route"]
    # The model saw the words as typed, and no goal before it set one.
    first = s.navigator.llm.requests[0].messages[1].content  # type: ignore[attr-defined]
    assert f"GOAL: {words}\n" in first and "Goal set: none yet" in first
    later = s.navigator.llm.requests[3].messages[1].content  # type: ignore[attr-defined]
    assert "Goal set: the fridge in kitchen" in later
    assert ep.goal == words and ep.goal_object == "fridge" and ep.goal_name == "kitchen"


def test_a_grounding_someone_chose_is_the_goal_and_the_words_stay() -> None:
    from haltnav_agent.grounding import ground
    from haltnav_agent.testing import ScriptedLLM

    s = build_sim_session("home_apartment", llm=ScriptedLLM([]), monitor="none")
    g = ground(s.map, "the fridge")
    s.navigator.llm = llm = ScriptedLLM([("finish", {"success": False, "message": "x"})])
    ep = s.navigator.run(g, start="study")
    task = llm.requests[0].messages[1].content
    assert "GOAL: the fridge\n" in task and "Goal set: the fridge in kitchen" in task
    assert ep.status == "failed" and ep.goal_object == "fridge"


def test_the_offline_dispatcher_grounds_with_find_places_and_set_goal() -> None:
    s = build_sim_session("home_apartment")
    ep = s.navigator.run("take me to the fridge", start="study")
    assert ep.status == "succeeded", ep.message
    calls = [c for m in ep.transcript if isinstance(m, AssistantMessage) for c in m.tool_calls]
    assert [c.name for c in calls[:3]] == ["find_places", "set_goal", "get_route"]
    assert calls[0].arguments == {"query": "take me to the fridge", "k": 5}
    # Every snippet keeps the object in its words.
    dispatched = [c.arguments or {} for c in calls if c.name == "dispatch_snippet"]
    assert dispatched and all("fridge" in a["instruction"] for a in dispatched)


def test_the_offline_dispatcher_asks_back_on_words_no_place_fits() -> None:
    s = build_sim_session("home_apartment")
    ep = s.navigator.run("the swimming pool", start="study")
    assert ep.status == "unresolved_goal" and ep.llm_calls == 2 and ep.steps == 0
    assert "swimming pool" in ep.message and ep.message.endswith("?")


def test_nearest_instance_from_where_the_robot_is() -> None:
    # `haltnav run home_townhouse --goal "take me to the toilet" --from bedroom_2`: two
    # toilets on two floors; the route cost from the robot picks one.
    s = build_sim_session("home_townhouse")
    p = s.navigator.start_at("bedroom_2").pose
    holders = s.map.object_index["toilet"]
    assert len(holders) >= 2
    costs = {a: s.planner.route((p.x, p.y, p.level), a).cost_m for a in holders}
    ep = s.navigator.run("take me to the toilet")
    assert ep.status == "succeeded", ep.message
    assert ep.goal_object == "toilet" and ep.goal_area == min(costs, key=costs.__getitem__)
