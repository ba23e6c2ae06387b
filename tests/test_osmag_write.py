"""Writing osmAG back: lossless round trips of both real maps, closed passages, moved nodes."""

from __future__ import annotations

import io
import math
from collections import Counter
from dataclasses import replace
from pathlib import Path

import pytest
from lxml import etree

from haltnav_agent.errors import MapError, UnknownPassage
from haltnav_agent.osmag import OsmAGMap, load_map, parse_osm, to_xml_bytes, write_osm

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
MAPS = [REAL / "shanghaitech_merge_2.fixid.osm", REAL / "shanghaitech_merge_v1.semantic.osm"]


def assert_same_map(a: OsmAGMap, b: OsmAGMap) -> None:
    assert list(a.areas) == list(b.areas)
    for x in a.areas.values():
        y = b.areas[x.id]
        assert (x.name, x.level, x.area_type, x.parent, x.node_ids) == (
            y.name,
            y.level,
            y.area_type,
            y.parent,
            y.node_ids,
        )
        assert dict(x.tags) == dict(y.tags) and dict(x.attrs) == dict(y.attrs)
        assert len(x.polygon) == len(y.polygon)
        assert all(math.dist(p, q) < 1e-6 for p, q in zip(x.polygon, y.polygon, strict=True))
    assert list(a.passages) == list(b.passages)
    for p in a.passages.values():
        q = b.passages[p.id]
        assert (p.areas, p.node_ids, p.level, p.name, p.closed, p.vertical) == (
            q.areas,
            q.node_ids,
            q.level,
            q.name,
            q.closed,
            q.vertical,
        )
        assert dict(p.tags) == dict(q.tags) and dict(p.attrs) == dict(q.attrs)
        assert all(math.dist(u, v) < 1e-6 for u, v in zip(p.segment, q.segment, strict=True))
    assert {k: (d.kept, d.area.node_ids) for k, d in a.duplicates.items()} == {
        k: (d.kept, d.area.node_ids) for k, d in b.duplicates.items()
    }
    assert a.nodes.keys() == b.nodes.keys()
    for n in a.nodes.values():
        m = b.nodes[n.id]
        assert (n.lat, n.lon, dict(n.tags), dict(n.attrs)) == (
            m.lat,
            m.lon,
            dict(m.tags),
            dict(m.attrs),
        )
    assert [w[:2] for w in a.extra_ways] == [w[:2] for w in b.extra_ways]
    assert a.origin == b.origin and a.reference_style == b.reference_style
    assert dict(a.header) == dict(b.header)


@pytest.mark.parametrize("path", MAPS, ids=lambda p: p.name)
def test_real_map_round_trip(path: Path, tmp_path: Path) -> None:
    original = load_map(path)
    out = tmp_path / "out.osm"
    write_osm(original, out)
    again = load_map(out)
    assert_same_map(original, again)
    # Same defects, except the duplicate root node, which is written once.
    lost = Counter(d.kind for d in original.diagnostics) - Counter(
        d.kind for d in again.diagnostics
    )
    assert lost == ({"duplicate_node": 1} if "semantic" in path.name else {})
    # And a second trip is byte-identical.
    assert to_xml_bytes(again) == out.read_bytes()


def test_written_file_is_plain_osm_06() -> None:
    m = load_map(MAPS[1])
    root = etree.fromstring(to_xml_bytes(m))
    assert root.tag == "osm" and root.get("version") == "0.6"
    assert {el.tag for el in root} == {"node", "way"}
    first = root[0]
    assert first.get("root") == "true" and first.get("lat") == "31.17947960453"
    ways = [el for el in root if el.tag == "way"]
    types = [next((t.get("v") for t in w if t.get("k") == "osmAG:type"), None) for w in ways]
    # Areas first (the upstream C++ reader needs them before passages).
    assert types.index("passage") > max(i for i, t in enumerate(types) if t == "area")


def test_closed_passages_and_reason() -> None:
    m = load_map(MAPS[1])
    pid = next(iter(m.passages))
    other = list(m.passages)[1]
    data = to_xml_bytes(
        m,
        closed_passages={pid: "person standing in the door"},
        extra_tags={other: {"haltnav:note": "narrow"}},
    )
    again = parse_osm(data)
    assert again.passage(pid).closed
    assert again.passage(pid).tags["haltnav:closed_reason"] == "person standing in the door"
    assert again.passage(pid).tags["osmAG:passage_status"] == "closed"
    assert not again.passage(other).closed
    assert again.passage(other).tags["haltnav:note"] == "narrow"
    assert sum(p.closed for p in again.passages.values()) == 1
    plain = parse_osm(to_xml_bytes(m, closed_passages=[other]))
    assert plain.passage(other).closed and "haltnav:closed_reason" not in plain.passage(other).tags


def test_reopened_passage_drops_stale_status() -> None:
    m = load_map(MAPS[1])
    pid = next(iter(m.passages))
    closed = parse_osm(to_xml_bytes(m, closed_passages=[pid]))
    p = closed.passage(pid)
    reopened = replace(closed, passages={**closed.passages, pid: replace(p, closed=False)})
    assert not parse_osm(to_xml_bytes(reopened)).passage(pid).closed


def test_unknown_passage_ids_rejected() -> None:
    m = load_map(MAPS[1])
    with pytest.raises(UnknownPassage):
        to_xml_bytes(m, closed_passages=["nope"])
    with pytest.raises(UnknownPassage):
        to_xml_bytes(m, extra_tags={"nope": {"a": "b"}})


def test_moved_node_gets_new_latlon() -> None:
    m = load_map(MAPS[1])
    nid = "-164222"
    n = m.nodes[nid]
    moved = replace(m, nodes={**m.nodes, nid: replace(n, x=n.x + 1.0)})
    again = parse_osm(to_xml_bytes(moved))
    assert again.nodes[nid].x == pytest.approx(n.x + 1.0, abs=1e-6)
    assert again.nodes[nid].y == pytest.approx(n.y, abs=1e-6)
    assert again.nodes["-164223"].lat == m.nodes["-164223"].lat


def test_write_to_file_objects_and_missing_nodes() -> None:
    m = load_map(MAPS[1])
    buf = io.BytesIO()
    write_osm(m, buf)
    text = io.StringIO()
    write_osm(m, text)
    assert buf.getvalue().decode() == text.getvalue()
    area = next(iter(m.areas.values()))
    broken = replace(m, nodes={k: v for k, v in m.nodes.items() if k != area.node_ids[0]})
    with pytest.raises(MapError) as info:
        to_xml_bytes(broken)
    assert info.value.element_id == area.id


def test_special_characters_escaped() -> None:
    m = load_map(MAPS[1])
    aid = next(iter(m.areas))
    a = m.areas[aid]
    tricky = "<a & 'b' \"c\">\n\tend"
    m2 = replace(m, areas={**m.areas, aid: replace(a, tags={**a.tags, "note": tricky})})
    assert parse_osm(to_xml_bytes(m2)).areas[aid].tags["note"] == tricky
