from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from planning_support import MERGE_2, shared_cache

from haltnav_agent.cli import cli
from haltnav_agent.osmag.parse import load_map

FROM, TO = "E1d-F2-12", "E1c-F2-28"


@pytest.fixture
def run(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    cache = str(shared_cache(tmp_path_factory))

    def invoke(*args: str):  # type: ignore[no-untyped-def]
        return CliRunner().invoke(cli, ["plan", *args, "--cache-dir", cache])

    return invoke


def test_json_route_and_block(run) -> None:  # type: ignore[no-untyped-def]
    res = run(str(MERGE_2), "--from", FROM, "--to", TO, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert set(doc) == {"areas", "passages", "cost_m", "polyline"}
    assert isinstance(doc["cost_m"], float) and doc["cost_m"] > 50
    assert len(doc["areas"]) == len(doc["passages"]) + 1
    assert all(len(p) == 3 and p[2] == "2" for p in doc["polyline"])
    detoured = no_route = 0
    for pid in doc["passages"][:3]:  # the first door is a cut, the next ones have detours
        blocked = run(str(MERGE_2), "--from", FROM, "--to", TO, "--block", pid, "--json")
        if blocked.exit_code == 0:
            alt = json.loads(blocked.stdout)
            assert pid not in alt["passages"] and alt["passages"] != doc["passages"]
            detoured += 1
        else:
            assert blocked.exit_code == 3
            assert "no route" in blocked.stderr and pid in blocked.stderr
            no_route += 1
    assert detoured and no_route


def test_human_output_lists_area_names(run) -> None:  # type: ignore[no-untyped-def]
    m = load_map(MERGE_2)
    x, y = m.find_area(TO).centroid
    res = run(str(MERGE_2), "--from", FROM, "--to", f"{x:.2f},{y:.2f},2", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["polyline"][-1] == [round(x, 2), round(y, 2), "2"]
    res = run(str(MERGE_2), "--from", FROM, "--to", TO)
    assert res.exit_code == 0
    assert res.stdout.startswith(f"route: {FROM} -> ") and f"-> {TO}\n" in res.stdout
    assert "cost:" in res.stdout and "passage -1" in res.stdout


def test_bundled_map_object_and_block_area(run) -> None:  # type: ignore[no-untyped-def]
    res = run("home_villa", "--from", "library", "--to", "bedroom_3", "--json")
    assert res.exit_code == 0, res.output
    areas = json.loads(res.stdout)["areas"]
    middle = areas[1:-1]
    if middle:
        res2 = run("home_villa", "--from", "library", "--to", "bedroom_3", "--json",
                   *sum((["--block-area", a] for a in middle), []))  # fmt: skip
        assert res2.exit_code in (0, 3)
        if res2.exit_code == 0:
            assert not set(middle) & set(json.loads(res2.stdout)["areas"])


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [
        (["--from", "nowhere", "--to", TO], 2, "nowhere"),
        (["--from", FROM, "--to", TO, "--block", "no-such-door"], 2, "no-such-door"),
        (["--from", FROM, "--to", TO, "--block-area", "no-such-room"], 2, "no-such-room"),
        (["--from", FROM, "--to", "F2-10"], 3, "another component"),
    ],
)
def test_errors_and_exit_codes(run, args: list[str], code: int, text: str) -> None:  # type: ignore[no-untyped-def]
    res = run(str(MERGE_2), *args)
    assert res.exit_code == code
    assert text in res.stderr and res.stdout == ""


def test_unknown_map(run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    res = run(str(tmp_path / "missing.osm"), "--from", "a", "--to", "b")
    assert res.exit_code == 2 and "neither a file nor a bundled map" in res.stderr


def test_an_area_over_the_grid_budget_is_a_clear_error(run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from planning_support import move_one_vertex

    moved = tmp_path / "moved.osm"
    aid, _ = move_one_vertex(MERGE_2, moved)
    res = run(str(moved), "--from", FROM, "--to", TO, "--no-cache")
    assert res.exit_code == 2
    assert f"element {aid}" in res.stderr and "over the budget" in res.stderr
    assert "Traceback" not in res.output


def test_point_in_a_duplicated_corridor_plans_from_the_copy_references_use(run) -> None:  # type: ignore[no-untyped-def]
    # Issue 13 item 3: E1d-F2-COR-03 is drawn twice; the point used to land in the passage-less
    # second copy (-125430) and plan exited 3.
    semantic = MERGE_2.parent / "shanghaitech_merge_v1.semantic.osm"
    res = run(str(semantic), "--from=-48.97,-0.84,1", "--to", "E1d-F2-01", "--json")
    assert res.exit_code == 0, res.output
    route = json.loads(res.stdout)
    assert route["areas"][0] == "-125429" and "-125430" not in route["areas"]


def test_via_avoid_and_profile(run) -> None:  # type: ignore[no-untyped-def]
    res = run("home_townhouse", "--from", "kitchen", "--to", "wc", "--via", "living_room", "--json")
    assert res.exit_code == 0, res.output
    m = load_map(Path(__file__).resolve().parents[1] / "maps" / "home_townhouse.osm")
    names = [m.areas[a].label for a in json.loads(res.stdout)["areas"]]
    assert names == ["kitchen", "living_room", "hallway", "wc"]
    res = run("home_townhouse", "--from", "kitchen", "--to", "bedroom_2", "--avoid", "stairs")
    assert res.exit_code == 3
    assert "no route avoids the stairs: level 2 is reachable only through stairs ST-1" in res.stderr
    res = run("home_townhouse", "--from", "kitchen", "--to", "bedroom_2", "--profile", "wheelchair")
    assert res.exit_code == 3 and "the wheelchair profile never takes stairs" in res.stderr
    res = run("home_townhouse", "--from", "kitchen", "--to", "wc", "--profile", "hovercraft")
    assert res.exit_code == 2 and "unknown robot profile 'hovercraft'" in res.stderr
    res = run("home_townhouse", "--from", "kitchen", "--to", "wc", "--avoid", "the moon")
    assert res.exit_code == 2 and "the moon" in res.stderr
