"""Connectivity of osmAG maps: components, level links, shafts and the vertical links they lack."""

from __future__ import annotations

from pathlib import Path

import pytest

from haltnav_agent.osmag import OsmAGMap, load_map, parse_osm, to_xml_bytes
from haltnav_agent.osmag.connectivity import (
    INFERRED_KEY,
    VERTICAL_LINK,
    analyse_connectivity,
    shaft_key,
    with_vertical_links,
)
from tests.osm_support import area_tags, box, node, osm, passage_tags, way

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
FIXID = REAL / "shanghaitech_merge_2.fixid.osm"
SEMANTIC = REAL / "shanghaitech_merge_v1.semantic.osm"


def test_shaft_key_drops_level_tokens() -> None:
    assert shaft_key("E1-ST-09") == shaft_key("e1 st 09") == "e1-st-09"
    assert shaft_key("E1-F1-ST-01") == shaft_key("E1-F2-ST-01") == "e1-st-01"
    assert shaft_key("2F_lift_A") == shaft_key("L3-lift-A") == shaft_key("level2 lift A")
    assert shaft_key("E1-ST-09") != shaft_key("E1-ST-08")
    assert shaft_key("F2") == ""


class Building:
    """A crafted three-floor building (fix_id references), in the shape of the real defects.

    Level 1: corridor C1 with room R1, stairs S1 (``X-ST-01``) and elevator E1 (``X-F1-P1``);
    a wing W1 + R2 touches C1 along x = 20 with no passage; stairs ``X-ST-02`` with no door.
    Level 2: the same corridor, room, stairs and elevator (``X-F2-P1``), and ``X-ST-02`` drawn
    10 m away (not one shaft with the first). Level 3: a room and ``X-ST-01`` (no doors). No
    passage joins two levels.
    """

    def __init__(self) -> None:
        self.nodes: list[str] = [node("-1", 0, 0, "root='true'")]
        self.ways: list[str] = []
        self.next = 100

    def area(self, wid: str, name: str, level: str, kind: str, xy: tuple[float, ...]) -> None:
        nodes, ring = box(f"-{wid}n", *xy)
        self.nodes += nodes
        self.ways.append(way(f"-{wid}", ring, area_tags(name, level, kind)))

    def door(self, a: str, b: str, level: str, p: tuple[float, float, float, float]) -> None:
        u, v = f"-d{self.next}", f"-d{self.next + 1}"
        self.nodes += [node(u, p[0], p[1]), node(v, p[2], p[3])]
        self.ways.append(way(f"-{self.next + 2}", [u, v], passage_tags(f"-{a}", f"-{b}", level)))
        self.next += 3

    def xml(self) -> str:
        return osm(*self.nodes, *self.ways)


def building() -> str:
    b = Building()
    for lv, n in (("1", "F1"), ("2", "F2")):
        c, r, s, e = f"1{lv}", f"2{lv}", f"3{lv}", f"4{lv}"
        b.area(c, f"X-{n}-COR-01", lv, "room", (0, 0, 20, 4))
        b.area(r, f"X-{n}-01", lv, "room", (0, 4, 4, 8))
        b.area(s, "X-ST-01", lv, "stairs", (16, 4, 20, 8))
        b.area(e, f"X-{n}-P1", lv, "elevator", (8, 4, 10, 6))
        b.door(c, r, lv, (1, 4, 2, 4))
        b.door(c, s, lv, (17, 4, 18, 4))
        b.door(c, e, lv, (8.5, 4, 9.5, 4))
    b.area("51", "X-F1-COR-02", "1", "room", (20, 0, 28, 4))
    b.area("61", "X-F1-02", "1", "room", (20, 4, 24, 8))
    b.door("51", "61", "1", (21, 4, 22, 4))
    b.area("71", "X-ST-02", "1", "stairs", (30, 0, 34, 4))
    b.area("72", "X-ST-02", "2", "stairs", (40, 0, 44, 4))
    b.area("83", "X-F3-01", "3", "room", (0, 4, 4, 8))
    b.area("33", "X-ST-01", "3", "stairs", (17, 4.5, 21, 8.5))  # drawn 1 m off
    return b.xml()


@pytest.fixture(scope="module")
def crafted() -> OsmAGMap:
    return parse_osm(building(), strict=True)


def test_components_cut_off_and_unlinked_levels(crafted: OsmAGMap) -> None:
    c = analyse_connectivity(crafted)
    assert c.status == "split"
    assert [x.size for x in c.components] == [4, 4, 2, 1, 1, 1, 1]
    wing = c.components[2]
    assert set(wing.areas) == {"-51", "-61"} and wing.levels == ("1",)
    assert set(c.isolated) == {"-71", "-72", "-83", "-33"}
    assert set(c.cut_off) == set(crafted.areas) - set(c.components[0].areas)
    assert c.level_joins == () and c.unlinked_levels == ("1", "2", "3")
    assert c.level_groups == (("1",), ("2",), ("3",))


def test_shafts_by_name_and_footprint(crafted: OsmAGMap) -> None:
    c = analyse_connectivity(crafted)
    shafts = {s.name: s for s in c.shafts}
    # X-ST-02 repeats its name, but its footprints are 10 m apart: not one shaft.
    assert set(shafts) == {"X-ST-01", "X-F1-P1 / X-F2-P1"}
    stairs = shafts["X-ST-01"]
    assert stairs.kind == "stairs" and stairs.areas == ("-31", "-32", "-33")
    assert stairs.levels == ("1", "2", "3") and stairs.linked == () and stairs.gaps == ()
    assert shafts["X-F1-P1 / X-F2-P1"].kind == "elevator"
    links = {(g.lower, g.upper): g for g in c.suggestions}
    assert set(links) == {("-31", "-32"), ("-32", "-33"), ("-41", "-42")}
    up = links[("-32", "-33")]
    assert up.levels == ("2", "3") and up.overlap == pytest.approx(3 * 3.5 / 16)
    assert up.dead_ends == ("-33",)  # the level-3 stairwell has no door yet
    x, y = up.point
    assert 17 < x < 20 and 4.5 < y < 8  # inside both footprints
    assert links[("-31", "-32")].dead_ends == ()
    # The wing stays cut off: no stairs join it.
    assert c.sizes_with_links == (9, 2, 1, 1, 1)


def test_written_links_parse_as_vertical_and_join_the_floors(crafted: OsmAGMap) -> None:
    c = analyse_connectivity(crafted)
    fixed = parse_osm(to_xml_bytes(with_vertical_links(crafted, c.suggestions)), strict=True)
    new = [p for p in fixed.passages.values() if p.tags.get(INFERRED_KEY) == VERTICAL_LINK]
    assert len(new) == 3 and all(p.vertical for p in new)
    assert {p.areas for p in new} == {("-31", "-32"), ("-32", "-33"), ("-41", "-42")}
    for p in new:
        upper = fixed.areas[p.areas[1]]
        assert p.level == upper.level and p.tags["height"] == upper.tags["height"]
        lo, hi = (fixed.nodes[n] for n in p.node_ids)
        assert (lo.tags["level"], hi.tags["level"]) == tuple(fixed.areas[a].level for a in p.areas)
        assert lo.tags[INFERRED_KEY] == VERTICAL_LINK and (lo.x, lo.y) == (hi.x, hi.y)
        # fix_id file: way ids, not names
        assert (p.tags["osmAG:from"], p.tags["osmAG:to"]) == p.areas
    old = {*crafted.nodes, *crafted.areas, *crafted.passages}
    added = {p.id for p in new} | {n for p in new for n in p.node_ids}
    assert len(added) == 9 and not added & old
    assert all(int(i) < min(int(o) for o in old if o.lstrip("-").isdigit()) for i in added)
    after = analyse_connectivity(fixed)
    assert after.suggestions == () and after.unlinked_levels == ()
    assert after.level_groups == (("1", "2", "3"),)
    assert all(len(s.linked) == len(s.levels) - 1 for s in after.shafts)
    assert [x.size for x in after.components] == [9, 2, 1, 1, 1]


def test_a_shaft_with_a_missing_floor_is_reported_not_bridged() -> None:
    b = Building()
    b.area("1", "ST-9", "1", "stairs", (0, 0, 4, 4))
    b.area("2", "hall", "2", "room", (10, 0, 14, 4))
    b.area("3", "ST-9", "3", "stairs", (0, 0, 4, 4))
    c = analyse_connectivity(parse_osm(b.xml(), strict=True))
    (shaft,) = c.shafts
    assert shaft.levels == ("1", "3") and shaft.gaps == ("2",)
    assert c.suggestions == ()


def test_semantic_map_links_use_the_shared_name() -> None:
    m = load_map(SEMANTIC)
    c = analyse_connectivity(m)
    assert [x.size for x in c.components] == [27, 24, 1, 1, 1, 1]
    assert c.components[1].levels == ("0",)  # the lower floor, cut off but for one lift
    assert [(j.levels, j.passages) for j in c.level_joins] == [(("0", "1"), ("-125420",))]
    assert {s.name for s in c.shafts} == {"E1d-ST-09", "E2-P4", "E1-ST-08", "E2-P3"}
    assert len(c.suggestions) == 4 and c.sizes_with_links == (51, 2, 1, 1)
    fixed = parse_osm(to_xml_bytes(with_vertical_links(m, c.suggestions)))
    new = [p for p in fixed.passages.values() if p.tags.get(INFERRED_KEY) == VERTICAL_LINK]
    assert {(p.areas, p.vertical) for p in new} == {
        ((g.lower, g.upper), True) for g in c.suggestions
    }
    for p in new:  # the standard semantic form: osmAG:from = osmAG:to = the shared name
        assert p.tags["osmAG:from"] == p.tags["osmAG:to"] == fixed.areas[p.areas[0]].name
    assert not any(d.kind == "self_loop" for d in fixed.diagnostics)


def test_fixid_map_components_and_shafts() -> None:
    m = load_map(FIXID)
    c = analyse_connectivity(m)
    sizes = [x.size for x in c.components]
    assert sizes[:5] == [198, 15, 3, 3, 2] and sizes[5:] == [1] * 42
    assert c.unlinked_levels == () and c.level_joins[0].passages == ("-179125", "-179126")
    assert len(c.shafts) == 10 and all(s.levels == ("1", "2") for s in c.shafts)
    assert len(c.suggestions) == 10
    assert [g.dead_ends for g in c.suggestions if g.dead_ends] == [("-178017",)]  # E1-ST-01
    assert c.sizes_with_links[0] == 214
