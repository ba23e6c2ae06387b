from __future__ import annotations

import json
from pathlib import Path

import pytest

from haltnav_agent.bench.generate import (
    ATTEMPTS_PER_TASK,
    builtin_suite_path,
    generate_map_tasks,
    generate_tasks,
    make_task_file,
)
from haltnav_agent.bench.tasks import check_task_maps, expand_episodes, load_tasks, save_tasks
from haltnav_agent.errors import UserError
from tests.bench_support import ROOMS, write_building

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"


def test_builtin_suite_size_and_variants() -> None:
    tasks = load_tasks(builtin_suite_path())
    assert len(tasks) >= 150
    assert sum(t.obstacle is not None for t in tasks) >= 120
    assert {t.difficulty for t in tasks} == {"easy", "medium"}
    assert len({t.map for t in tasks}) == 6
    b = list(expand_episodes(tasks, ["haltnav"], settings=["B"]))
    assert len(b) == 3 * len(tasks) >= 450


def test_generator_is_deterministic_and_names_the_goal(tmp_path) -> None:
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    a = generate_tasks("home_apartment", 6, seed=3)
    b = generate_tasks("home_apartment", 6, seed=3)
    assert [t.model_dump() for t in a] == [t.model_dump() for t in b]
    m = load_map(bundled_map("home_apartment"))
    for t in a:
        # Rooms with placed objects: the goal is one of them, and L2 names it.
        assert t.goal_object in m.areas[t.goal_area].objects
        assert t.goal_object in t.instructions["L2"]
        # The object's true position: its node in the goal room.
        assert t.goal_object_point is not None
        assert any(
            (round(o.x, 3), round(o.y, 3), o.level) == t.goal_object_point
            for o in m.objects
            if o.name == t.goal_object and o.area == t.goal_area
        )
        assert t.instructions["L0"].count("door") + t.instructions["L0"].count("opening") >= 1
        assert t.map_hash == m.content_hash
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
    eps = list(expand_episodes(t, ["haltnav", "map_free_oracle"], ["L2"], ["B", "O"]))
    n_o = sum(x.obstacle is not None for x in t)
    assert len(eps) == 2 * (len(t) + n_o)
    assert len({e.key for e in eps}) == len(eps)


def test_rooms_without_objects_are_goals_and_starts_are_free(tmp_path) -> None:
    from haltnav_agent.agent.compose import sim_world
    from haltnav_agent.types import Pose

    path = write_building(tmp_path / "b.osm")
    made = generate_map_tasks(path, 4, seed=0)
    assert made.status == "ok" and len(made.tasks) == 4
    assert {t.goal_area for t in made.tasks} <= set(ROOMS)
    assert all(t.goal_object is None for t in made.tasks)
    assert {t.difficulty for t in made.tasks} == {"easy", "medium"}
    world = sim_world(path)
    for t in made.tasks:
        # Both settings reset where the task starts (the Office's outline centre is a column).
        world.clear()
        world.simulator.reset(Pose(*t.start))
        if t.obstacle is not None:
            world.place_obstacle(t.obstacle.kind, t.obstacle.passage, area=t.obstacle.area)
            world.simulator.reset(Pose(*t.start))
        assert t.instructions["L2"] == f"Go to the {world.map.areas[t.goal_area].name}."


@pytest.mark.skipif(not REAL.is_dir(), reason="needs ../shared/maps/real")
def test_a_real_map_gives_tasks_to_rooms() -> None:
    made = generate_map_tasks(REAL / "shanghaitech_merge_v1.semantic.osm", 3, seed=0)
    assert made.status == "ok" and len(made.tasks) == 3
    assert all(t.goal_object is None and t.route_areas[-1] == t.goal_area for t in made.tasks)


def test_a_map_without_rooms_gives_none_with_a_reason(tmp_path) -> None:
    from tests.osm_support import area_tags, box, node, osm, passage_tags, way

    a, ra = box("-a", 0, 0, 10, 2)
    b, rb = box("-b", 10, 0, 20, 2)
    door = [node("-u", 10, 0.5), node("-v", 10, 1.5)]
    xml = osm(node("-1", 0, 0, "root='true'"), *a, *b, *door,
              way("-10", ra, area_tags("West corridor", "1")),
              way("-11", rb, area_tags("East corridor", "1")),
              way("-12", ["-u", "-v"], passage_tags("-10", "-11", "1")))  # fmt: skip
    (tmp_path / "c.osm").write_text(xml)
    made = generate_map_tasks(tmp_path / "c.osm", 3)
    assert made.status == "none" and not made.tasks and "no room" in made.reason


def test_sampling_work_follows_the_tasks_asked_not_the_room_pairs(monkeypatch) -> None:
    from haltnav_agent.bench import generate
    from haltnav_agent.planning.planner import Planner

    calls = {"n": 0}
    route = Planner.route

    def counted(self, start, goal):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        return route(self, start, goal)

    monkeypatch.setattr(Planner, "route", counted)
    made = generate_map_tasks("office_floor", 3, seed=0)
    assert len(made.tasks) == 3 and made.attempts <= ATTEMPTS_PER_TASK * 3
    # One route per sample, and a detour probe per door tried as the obstacle.
    assert calls["n"] <= made.attempts * (1 + generate._OBSTACLE_TRIES)


def test_task_file_records_the_map_relative_to_itself_with_its_hash(tmp_path, monkeypatch) -> None:
    from haltnav_agent.osmag.parse import load_map

    map_path = write_building(tmp_path / "maps" / "b.osm")
    made = make_task_file([str(map_path)], 2, tmp_path / "tasks" / "t.jsonl")
    assert made.status == "written"
    raw = [json.loads(line) for line in made.path.read_text().splitlines()]
    assert {r["map"] for r in raw} == {"../maps/b.osm"}
    assert {r["map_hash"] for r in raw} == {load_map(map_path).content_hash}
    assert raw[0]["task_id"] == "b-000"
    monkeypatch.chdir(tmp_path / "maps")  # the recorded path is not read against the cwd
    tasks = load_tasks(tmp_path / "tasks" / "t.jsonl")
    assert {Path(t.map) for t in tasks} == {map_path.resolve()}
    assert check_task_maps(tasks, made.path) == ()


def test_a_changed_map_is_refused_unless_accepted(tmp_path) -> None:
    map_path = write_building(tmp_path / "b.osm")
    made = make_task_file([str(map_path)], 1, tmp_path / "t.jsonl")
    write_building(map_path, shift_store=1.0)
    tasks = load_tasks(made.path)
    with pytest.raises(UserError, match=r"b\.osm has changed since its tasks were made"):
        check_task_maps(tasks, made.path)
    notes = check_task_maps(tasks, made.path, accept_changed=True)
    assert len(notes) == 1 and "run anyway" in notes[0]


def test_a_map_recorded_by_a_stem_that_is_nowhere_names_the_fix(tmp_path) -> None:
    task = generate_tasks("home_apartment", 1)[0].model_copy(update={"map": "clinic"})
    p = tmp_path / "t.jsonl"
    save_tasks([task], p)
    with pytest.raises(UserError, match="line 1.*'clinic' is neither a file.*bench-tasks"):
        load_tasks(p)


def test_new_tasks_have_a_paraphrase_level_and_old_files_skip_it(tmp_path) -> None:
    from haltnav_agent.bench.tasks import LEVELS

    task = generate_map_tasks(write_building(tmp_path / "b.osm"), 1).tasks[0]
    assert set(task.instructions) == set(LEVELS) == {"L0", "L1", "L2", "L2p"}
    old = task.model_copy(update={"instructions": {k: task.instructions[k] for k in LEVELS[:3]}})
    eps = list(expand_episodes([task, old], ["haltnav"], LEVELS, ["B"]))
    assert [e.level for e in eps] == ["L0", "L1", "L2", "L2p", "L0", "L1", "L2"]
