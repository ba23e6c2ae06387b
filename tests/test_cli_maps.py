"""``haltnav validate`` and ``haltnav render`` through click's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from haltnav_agent.cli import cli

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
FIXID = REAL / "shanghaitech_merge_2.fixid.osm"
SEMANTIC = REAL / "shanghaitech_merge_v1.semantic.osm"


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


def test_validate_real_map_tolerant_is_usable(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["validate", str(FIXID)])
    assert res.exit_code == 0, res.output
    assert "270 areas" in res.output and "257 passages" in res.output
    assert "placeholder_area [error]: 56" in res.output
    # Issue 13 item 8: not "OK" while 56 passages were skipped; still exit 0 (usable).
    assert "USABLE WITH ERRORS" in res.output and "OK: usable" not in res.output
    assert "connectivity: 47 component(s) of the passage graph (198, 15, 3, 3, 2, and 42" in (
        res.output
    )
    assert "10 vertical link(s) missing" in res.output


def test_validate_strict_fails_with_first_error(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["validate", str(SEMANTIC), "--strict"])
    assert res.exit_code == 1
    assert "FAILED: 3 error(s); first: line 2247, element -125384" in res.output


def test_validate_json(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["validate", str(SEMANTIC), "--json"])
    assert res.exit_code == 0
    data = json.loads(res.output)
    assert data["status"] == "usable_with_errors"
    assert data["areas"] == 55 and data["passages"] == 61 and data["usable"] is True
    assert data["counts"]["dangling_reference"] == 3
    assert data["errors"] == 3 and data["warnings"] == 10
    assert len(data["diagnostics"]) == 13
    assert data["levels"] == ["0", "1"] and data["reference_style"] == "semantic"
    # Issue 13 item 3: the duplicate and the copy used.
    assert data["duplicates"] == [
        {"id": "-125430", "kept": "-125429", "name": "E1d-F2-COR-03", "level": "1", "line": 1959}
    ]
    # Issue 13 item 5: components, cut-off areas, level links, shafts, suggested links.
    conn = data["connectivity"]
    assert conn["status"] == "split" and conn["components"] == 6
    assert conn["sizes"] == [27, 24, 1, 1, 1, 1]
    assert conn["pieces"][0]["areas"] is None  # the largest is not listed
    lower = conn["pieces"][1]
    assert lower["levels"] == ["0"] and len(lower["areas"]) == 24
    assert {"id": "-125349", "name": "E1d-F1-COR-01", "level": "0"} in lower["areas"]
    assert len(conn["cut_off"]) == 28 and len(conn["isolated"]) == 4
    assert conn["level_joins"] == [{"levels": ["0", "1"], "passages": ["-125420"]}]
    assert conn["unlinked_levels"] == []
    assert sorted(x["name"] for x in conn["shafts"]) == ["E1-ST-08", "E1d-ST-09", "E2-P3", "E2-P4"]
    links = {x["shaft"]: x for x in conn["suggested_links"]}
    assert links["E1-ST-08"]["lower"]["id"] == "-125341"
    assert links["E1-ST-08"]["upper"]["id"] == "-125331"
    assert links["E1d-ST-09"]["dead_ends"] == ["-125357", "-125313"]
    assert conn["sizes_with_links"] == [51, 2, 1, 1]


def test_validate_clean_map_is_ok(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["validate", "home_townhouse"])
    assert res.exit_code == 0, res.output
    assert res.output.rstrip().endswith("OK: usable")
    assert "stairs 'ST-1': levels 1, 2, linked" in res.output
    data = json.loads(runner.invoke(cli, ["validate", "home_townhouse", "--json"]).output)
    assert data["status"] == "ok" and data["connectivity"]["status"] == "connected"


def test_validate_suggest_links_lists_each_link(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["validate", str(SEMANTIC), "--suggest-links"])
    assert res.exit_code == 0, res.output
    assert "4 vertical link(s) missing; with them: 4 component(s), largest 51 areas" in res.output
    lines = [x for x in res.output.splitlines() if x.startswith("  link ")]
    assert len(lines) == 4
    assert any(
        x.startswith("  link 'E1-ST-08': -125341 (level 0) <-> -125331 (level 1)") for x in lines
    )
    assert "24 areas on level 0 (reaches no other level)" in res.output
    assert "duplicate: area -125430 ('E1d-F2-COR-03', level 1) is a copy of -125429" in res.output


@pytest.fixture(scope="module")
def fixed_semantic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fix") / "semantic_linked.osm"
    res = CliRunner().invoke(cli, ["validate", str(SEMANTIC), "--fix", str(out)])
    assert res.exit_code == 0, res.output
    assert f"wrote {out} with 4 inferred vertical link(s)" in res.output
    assert "levels joined: 0-1 by 5 passage(s)" in res.output
    return out


def test_validate_fix_writes_a_copy_with_the_floors_linked(fixed_semantic: Path) -> None:
    from haltnav_agent.osmag import load_map
    from haltnav_agent.osmag.connectivity import INFERRED_KEY, analyse_connectivity

    m = load_map(fixed_semantic)
    inferred = [p for p in m.passages.values() if p.tags.get(INFERRED_KEY) == "vertical_link"]
    assert len(inferred) == 4 and all(p.vertical for p in inferred)
    c = analyse_connectivity(m)
    assert c.suggestions == () and [x.size for x in c.components] == [51, 2, 1, 1]
    assert load_map(SEMANTIC).passages.keys() <= m.passages.keys()
    res = CliRunner().invoke(cli, ["validate", str(fixed_semantic), "--json"])
    assert res.exit_code == 0
    data = json.loads(res.output)
    assert data["connectivity"]["level_joins"][0]["passages"][0] == "-125420"
    assert len(data["connectivity"]["level_joins"][0]["passages"]) == 5


def test_plan_and_run_across_the_floors_of_the_fixed_map(
    fixed_semantic: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HALTNAV_CACHE", str(tmp_path / "cache"))
    args = ["--from", "E1d-F2-12", "--to", "E1d-F1-07", "--json"]
    # The original map has no way down from this wing.
    assert CliRunner().invoke(cli, ["plan", str(SEMANTIC), *args]).exit_code == 3
    res = CliRunner().invoke(cli, ["plan", str(fixed_semantic), *args])
    assert res.exit_code == 0, res.output
    route = json.loads(res.stdout)
    assert {p[2] for p in route["polyline"]} == {"0", "1"}
    from haltnav_agent.osmag import load_map

    m = load_map(fixed_semantic)
    assert any(m.passages[p].tags.get("haltnav:inferred") for p in route["passages"])
    run = ["run", str(fixed_semantic), "--from", "E1d-F2-12", "--goal", "E1d-F1-07", "--json"]
    res = CliRunner().invoke(cli, run)
    assert res.exit_code == 0, res.output
    ep = json.loads(res.stdout)
    assert ep["status"] == "succeeded" and ep["collisions"] == 0
    assert ep["start_pose"][2] == "1" and ep["final_pose"][2] == "0"


def test_validate_fix_refuses_the_map_itself_and_unwritable_paths(
    runner: CliRunner, tmp_path: Path
) -> None:
    from tests.osm_support import area_tags, node, osm, square, way

    nodes, ring = square("-a", 0, 0)
    own = tmp_path / "own.osm"
    text = osm(node("-1", 0, 0, "root='true'"), *nodes, way("-10", ring, area_tags("A", "1")))
    own.write_text(text)
    res = runner.invoke(cli, ["validate", str(own), "--fix", str(own)])
    assert res.exit_code == 2 and "that is the map file itself" in res.output
    assert own.read_text() == text
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    res = runner.invoke(cli, ["validate", str(own), "--fix", str(blocker / "x.osm")])
    assert res.exit_code == 4 and f"cannot write {blocker / 'x.osm'}" in res.output
    res = runner.invoke(cli, ["validate", str(own), "--fix", str(tmp_path / "copy.osm")])
    assert res.exit_code == 0 and "no vertical link was missing" in res.output
    assert (tmp_path / "copy.osm").exists()


def test_validate_unreadable_inputs_exit_2(runner: CliRunner, tmp_path: Path) -> None:
    assert runner.invoke(cli, ["validate", str(tmp_path / "none.osm")]).exit_code == 2
    junk = tmp_path / "junk.osm"
    junk.write_text("this is not xml")
    res = runner.invoke(cli, ["validate", str(junk)])
    assert res.exit_code == 2 and "UNREADABLE" in res.output
    xxe = tmp_path / "xxe.osm"
    xxe.write_text(
        '<?xml version="1.0"?><!DOCTYPE osm [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        '<osm><node id="-1" lat="0" lon="0"><tag k="a" v="&x;"/></node></osm>'
    )
    res = runner.invoke(cli, ["validate", str(xxe), "--json"])
    assert res.exit_code == 2
    assert json.loads(res.output)["status"] == "unreadable"


def test_validate_no_usable_area_exit_1(runner: CliRunner, tmp_path: Path) -> None:
    empty = tmp_path / "empty.osm"
    empty.write_text("<osm version='0.6'><node id='-1' lat='0' lon='0' root='true'/></osm>")
    res = runner.invoke(cli, ["validate", str(empty)])
    assert res.exit_code == 1 and "no usable area" in res.output


def test_render_level(runner: CliRunner, tmp_path: Path) -> None:
    out = tmp_path / "sem.png"
    res = runner.invoke(cli, ["render", str(SEMANTIC), "-o", str(out), "--level", "0"])
    assert res.exit_code == 0, res.output
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 200 and img.shape[1] > 400


def test_render_bad_level_and_half_route(runner: CliRunner, tmp_path: Path) -> None:
    out = tmp_path / "x.png"
    res = runner.invoke(cli, ["render", str(SEMANTIC), "-o", str(out), "--level", "7"])
    assert res.exit_code == 1 and "level '7'" in res.output
    res = runner.invoke(cli, ["render", str(SEMANTIC), "-o", str(out), "--from", "E1d-F1-01"])
    assert res.exit_code == 2 and "--from and --to go together" in res.output
    res = runner.invoke(cli, ["render", str(tmp_path / "missing.osm"), "-o", str(out)])
    assert res.exit_code == 1 and "neither a file nor a bundled map" in res.output


def _blue(img: np.ndarray) -> int:
    return int(((img[..., 0] > 150) & (img[..., 2] < 60) & (img[..., 1] < 130)).sum())


def test_render_route_with_planner(
    runner: CliRunner, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    if not hasattr(pytest.importorskip("haltnav_agent.planning"), "Planner"):
        pytest.skip("haltnav_agent.planning.Planner has not landed in this checkout")
    monkeypatch.setenv("HALTNAV_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "route.png"
    plain = tmp_path / "plain.png"
    args = ["render", str(SEMANTIC), "--level", "1"]
    res = runner.invoke(cli, [*args, "-o", str(out), "--from", "E1d-F2-01", "--to", "E1d-F2-14"])
    assert res.exit_code == 0, res.output
    assert runner.invoke(cli, [*args, "-o", str(plain)]).exit_code == 0
    with_route, without = cv2.imread(str(out)), cv2.imread(str(plain))
    assert with_route.shape == without.shape
    # The route adds blue route pixels (B high, R low) that the plain picture lacks.
    assert _blue(with_route) > _blue(without) + 200
    bad = runner.invoke(cli, [*args, "-o", str(out), "--from", "E1d-F2-01", "--to", "nowhere-x"])
    assert bad.exit_code == 1 and "nowhere-x" in bad.output


def test_validate_and_render_bundled_map_by_name(runner: CliRunner, tmp_path: Path) -> None:
    from haltnav_agent.resources import bundled_maps

    names = [p.stem for p in bundled_maps()]
    if not names:
        pytest.skip("no bundled maps in this checkout")
    res = runner.invoke(cli, ["validate", names[0], "--strict"])
    assert res.exit_code == 0, res.output
    out = tmp_path / "b.png"
    assert runner.invoke(cli, ["render", names[0], "-o", str(out)]).exit_code == 0
    assert cv2.imread(str(out)) is not None


def test_render_to_a_path_that_cannot_be_written_exits_4(runner: CliRunner, tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    target = blocker / "map.png"
    res = runner.invoke(cli, ["render", "office_floor", "-o", str(target)])
    assert res.exit_code == 4, res.output
    assert f"error: cannot write {target}: {blocker} is a file, not a folder" in res.output
    made = tmp_path / "new" / "map.png"
    assert runner.invoke(cli, ["render", "office_floor", "-o", str(made)]).exit_code == 0
    assert cv2.imread(str(made)) is not None


def test_validate_flags_a_moved_vertex(runner: CliRunner, tmp_path: Path) -> None:
    from planning_support import move_one_vertex

    moved = tmp_path / "moved.osm"
    aid, nid = move_one_vertex(FIXID, moved)
    res = runner.invoke(cli, ["validate", str(moved)])
    assert res.exit_code == 0 and "implausible_extent [error]: 1" in res.output
    assert f"{aid}:" in res.output and f"vertex {nid} looks misplaced" in res.output
    res = runner.invoke(cli, ["validate", str(moved), "--strict"])
    assert res.exit_code == 1
    res = runner.invoke(cli, ["validate", str(FIXID), "--max-level-extent", "100", "--json"])
    assert json.loads(res.output)["counts"]["implausible_extent"] >= 2


def test_validate_element_budget(runner: CliRunner, monkeypatch: pytest.MonkeyPatch) -> None:
    res = runner.invoke(cli, ["validate", str(FIXID), "--max-elements", "1000"])
    assert res.exit_code == 2
    assert "more than 1000 XML elements" in res.output and "HALTNAV_MAX_MAP_ELEMENTS" in res.output
    monkeypatch.setenv("HALTNAV_MAX_MAP_ELEMENTS", "1000")
    assert runner.invoke(cli, ["validate", str(FIXID)]).exit_code == 2
    assert runner.invoke(cli, ["validate", str(FIXID), "--max-elements", "100000"]).exit_code == 0
    monkeypatch.setenv("HALTNAV_MAX_MAP_ELEMENTS", "-3")
    res = runner.invoke(cli, ["validate", str(FIXID)])
    assert res.exit_code == 2 and "HALTNAV_MAX_MAP_ELEMENTS='-3'" in res.output
