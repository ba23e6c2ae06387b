from __future__ import annotations

import pytest

from haltnav_agent.bench.generate import builtin_suite_path, generate_tasks
from haltnav_agent.bench.tasks import expand_episodes, load_tasks, save_tasks
from haltnav_agent.errors import UserError


def test_builtin_suite_size_and_variants() -> None:
    tasks = load_tasks(builtin_suite_path())
    assert len(tasks) >= 150
    assert sum(t.obstacle is not None for t in tasks) >= 120
    assert {t.difficulty for t in tasks} == {"easy", "medium"}
    assert len({t.map for t in tasks}) == 6
    b = list(expand_episodes(tasks, ["haltnav"], settings=["B"]))
    assert len(b) == 3 * len(tasks) >= 450


def test_generator_is_deterministic_and_grounded(tmp_path) -> None:
    from haltnav_agent.grounding import ground
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    a = generate_tasks("home_apartment", 6, seed=3)
    b = generate_tasks("home_apartment", 6, seed=3)
    assert [t.model_dump() for t in a] == [t.model_dump() for t in b]
    m = load_map(bundled_map("home_apartment"))
    for t in a:
        for text in t.instructions.values():
            place = ground(m, text).place
            assert place is not None and place.area_id == t.goal_area
        assert t.goal_object in m.areas[t.goal_area].objects
        assert t.instructions["L0"].count("door") + t.instructions["L0"].count("opening") >= 1
    path = save_tasks(a, tmp_path / "t.jsonl")
    assert [t.task_id for t in load_tasks(path)] == [t.task_id for t in a]


def test_obstacles_leave_a_detour() -> None:
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.planner import Planner
    from haltnav_agent.resources import bundled_map

    tasks = [t for t in generate_tasks("home_villa", 8, seed=1) if t.obstacle]
    assert tasks
    planner = Planner(load_map(bundled_map("home_villa")))
    for t in tasks:
        assert t.obstacle is not None
        planner.invalidate_passage(t.obstacle.passage, "test")
        route = planner.route(t.start_area, t.goal_area)
        assert t.obstacle.passage not in route.passages
        planner.restore_passage(t.obstacle.passage)


def test_bad_task_file_names_the_line(tmp_path) -> None:
    good = generate_tasks("home_apartment", 1)[0].model_dump_json()
    p = tmp_path / "bad.jsonl"
    p.write_text(good + "\n" + '{"task_id": "x"}\n')
    with pytest.raises(UserError, match="line 2"):
        load_tasks(p)
    p.write_text(good + "\n" + good + "\n")
    with pytest.raises(UserError, match="more than once"):
        load_tasks(p)
    with pytest.raises(UserError, match="does not exist"):
        load_tasks(tmp_path / "missing.jsonl")


def test_expand_skips_o_without_obstacle() -> None:
    t = generate_tasks("home_studio_loft", 2)
    eps = list(expand_episodes(t, ["haltnav", "map_free"], ["L2"], ["B", "O"]))
    n_o = sum(x.obstacle is not None for x in t)
    assert len(eps) == 2 * (len(t) + n_o)
    assert len({e.key for e in eps}) == len(eps)
