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
    assert "OK: usable" in res.output


def test_validate_strict_fails_with_first_error(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["validate", str(SEMANTIC), "--strict"])
    assert res.exit_code == 1
    assert "FAILED: 3 error(s); first: line 2247, element -125384" in res.output


def test_validate_json(runner: CliRunner) -> None:
    res = runner.invoke(cli, ["validate", str(SEMANTIC), "--json"])
    assert res.exit_code == 0
    data = json.loads(res.output)
    assert data["areas"] == 56 and data["passages"] == 61 and data["usable"] is True
    assert data["counts"]["dangling_reference"] == 3
    assert data["errors"] == 3 and data["warnings"] == 12
    assert len(data["diagnostics"]) == 15
    assert data["levels"] == ["0", "1"] and data["reference_style"] == "semantic"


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
