"""Parsing osmAG: the two real maps (exact counts from osmag.md §9) and small crafted files."""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import pytest

from haltnav_agent.errors import MapError
from haltnav_agent.osmag import ClassifyRules, OsmAGMap, load_map, parse_osm
from tests.osm_support import LAT0, LON0, area_tags, node, osm, square, way

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
FIXID = REAL / "shanghaitech_merge_2.fixid.osm"
SEMANTIC = REAL / "shanghaitech_merge_v1.semantic.osm"


@pytest.fixture(scope="module")
def fixid() -> OsmAGMap:
    return load_map(FIXID)


@pytest.fixture(scope="module")
def semantic() -> OsmAGMap:
    return load_map(SEMANTIC)


def kinds(m: OsmAGMap) -> Counter[str]:
    return Counter(d.kind for d in m.diagnostics)


# ---- crafted files ---------------------------------------------------------------------------


def two_rooms(**passage_tags: str) -> str:
    """Rooms A (-10) and B (-20) side by side sharing the edge x=4, nodes -2/-3."""
    nodes = [
        node("-1", 0, 0, "root='true'"),
        node("-2", 4, 0),
        node("-3", 4, 4),
        node("-4", 0, 4),
        node("-5", 8, 0),
        node("-6", 8, 4),
    ]
    a = way("-10", ["-1", "-2", "-3", "-4", "-1"], area_tags("A", "1"))
    b = way("-20", ["-2", "-5", "-6", "-3", "-2"], area_tags("B", "1"))
    tags = {"osmAG:type": "passage", "osmAG:from": "-10", "osmAG:to": "-20", "level": "1"}
    tags.update(passage_tags)
    p = way("-30", ["-2", "-3"], tags)
    return osm(*nodes, a, b, p)


# ---- the real maps ---------------------------------------------------------------------------


def test_fixid_counts(fixid: OsmAGMap) -> None:
    assert len(fixid.areas) == 270
    assert len(fixid.passages) == 313 - 56
    assert len(fixid.nodes) == 4739
    assert fixid.reference_style == "fix_id"
    assert fixid.levels == ("1", "2")
    assert Counter(a.area_type for a in fixid.areas.values()) == {
        "room": 240,
        "stairs": 14,
        "elevator": 8,
        "structure": 8,
    }
    # 52 untyped auxiliary ways plus the 56 dropped placeholder passages, kept for writing back.
    assert len(fixid.extra_ways) == 52 + 56
    assert fixid.origin == (LAT0, LON0)
    assert fixid.nodes["-286717"].x == 0.0 and fixid.nodes["-286717"].y == 0.0


def test_fixid_diagnostics_match_reference_table(fixid: OsmAGMap) -> None:
    assert kinds(fixid) == {
        "placeholder_area": 56,
        "missing_height": 85,
        "isolated_area": 42,
        "parent_not_structure": 24,
        "passage_nodes_not_on_polygon": 6,
        "passage_nodes_not_adjacent": 6,
        "dangling_parent": 2,
        "cross_level_passage": 2,
        "missing_level": 1,
    }
    values = Counter(d.value for d in fixid.diagnostics if d.kind == "placeholder_area")
    assert values == {"out1": 47, "out": 9}
    assert all(d.severity == "error" for d in fixid.errors())
    assert {d.kind for d in fixid.errors()} == {"placeholder_area"}
    dangling = {d.element_id for d in fixid.diagnostics if d.kind == "dangling_parent"}
    assert {fixid.areas[a].name for a in dangling} == {"E1d-F1", "E1d-F2"}


def test_fixid_parent_quirk_resolves_to_structure(fixid: OsmAGMap) -> None:
    # -177909 is the id of room E1c-F2-11 and the *name* of structure -177957.
    assert fixid.areas["-177909"].name == "E1c-F2-11"
    assert len(fixid.children("-177957")) == 24
    assert fixid.children("-177909") == ()
    assert "-177909" in fixid.leaf_ids
    assert sum(1 for a in fixid.areas.values() if a.parent) == 98 - 2
    assert len(fixid.leaf_ids) == 266


def test_fixid_cross_level_passages(fixid: OsmAGMap) -> None:
    cross = {
        p.name: tuple(fixid.areas[a].label for a in p.areas)
        for p in fixid.passages.values()
        if len({fixid.areas[a].level for a in p.areas}) == 2
    }
    assert cross == {"23": ("E1d-F2-COR-01", "E2-P4"), "24": ("E1d-F2-COR-01", "E2-P3")}


def test_fixid_line_numbers(fixid: OsmAGMap) -> None:
    p = fixid.passages["-179103"]
    text = FIXID.read_text(encoding="utf-8").splitlines()
    assert p.line is not None and "id='-179103'" in text[p.line - 1]
    assert fixid.areas["-177794"].name == "E1-ST-09"
    assert fixid.areas["-177794"].area_type == "stairs"


def test_semantic_counts(semantic: OsmAGMap) -> None:
    # 56 area ways, one of them a copy of E1d-F2-COR-03 (kept aside in ``duplicates``).
    assert len(semantic.areas) == 56 - 1 and len(semantic.duplicates) == 1
    assert len(semantic.passages) == 64 - 3
    assert semantic.reference_style == "semantic"
    assert semantic.levels == ("0", "1")
    assert len(semantic.leaf_ids) == 55  # no osmAG:parent tags at all
    assert Counter(a.area_type for a in semantic.areas.values()) == {
        "room": 43,
        "stairs": 6,
        "elevator": 4,
        "structure": 2,
    }
    assert len(semantic.nodes) == 560  # 561 node elements, the root id twice


def test_semantic_diagnostics_match_reference_table(semantic: OsmAGMap) -> None:
    assert kinds(semantic) == {
        "dangling_reference": 3,
        "isolated_area": 4,  # the fifth passage-less area of the table is the copy
        "passage_nodes_not_on_polygon": 3,
        "duplicate_node": 1,
        "duplicate_area": 1,
        "cross_level_passage": 1,
    }
    values = Counter(d.value for d in semantic.diagnostics if d.kind == "dangling_reference")
    assert values == {"E1-ST-09": 2, "OS-01": 1}
    dup = next(d for d in semantic.diagnostics if d.kind == "duplicate_node")
    assert dup.element_id == "-164221" and dup.line == 4


def test_semantic_duplicate_area_is_one_place(semantic: OsmAGMap) -> None:
    # Issue 13 item 3: the copy -125430 used to win the point lookup and had no passage.
    (kept,) = [a for a in semantic.areas.values() if a.name == "E1d-F2-COR-03"]
    assert kept.id == "-125429" and len(semantic.passages_of(kept.id)) == 7
    dup = semantic.duplicates["-125430"]
    assert dup.kept == "-125429" and dup.area.name == "E1d-F2-COR-03" and dup.area.level == "1"
    assert semantic.find_area("E1d-F2-COR-03").id == "-125429"
    assert semantic.find_area("-125430").id == "-125429"
    assert semantic.area("-125430").id == "-125429"
    assert semantic.canonical_id("-125430") == "-125429"
    x, y = kept.centroid
    hit = semantic.area_at(x, y, "1")
    assert hit is not None and hit.id == "-125429"
    assert semantic.area_at(-48.97, -0.84, "1").id == "-125429"  # type: ignore[union-attr]
    diag = next(d for d in semantic.diagnostics if d.kind == "duplicate_area")
    assert diag.element_id == "-125430" and diag.value == "-125429" and diag.line == 1959


def test_duplicate_copy_referenced_by_id_resolves_to_the_kept_area() -> None:
    nodes, ring = square("-a", 0, 0)
    other, ring2 = square("-b", 4, 0)
    xml = osm(
        node("-1", 0, 0, "root='true'"),
        *nodes,
        *other,
        way("-10", ring, area_tags("A", "1")),
        way("-11", ring, area_tags("A", "1")),
        way("-12", ring2, area_tags("B", "1")),
        way("-13", list(ring), area_tags("C", "1")),  # same nodes, another name: both kept
        way(
            "-30",
            ["-a1", "-a2"],
            {"osmAG:type": "passage", "osmAG:from": "-11", "osmAG:to": "-12", "level": "1"},
        ),
    )
    m = parse_osm(xml)
    assert list(m.areas) == ["-10", "-12", "-13"] and set(m.duplicates) == {"-11"}
    assert m.passage("-30").areas == ("-10", "-12")
    assert kinds(m)["duplicate_area"] == 1 and kinds(m)["duplicate_polygon"] == 1
    assert m.area_at(1, 1, "1").id in {"-10", "-13"}  # type: ignore[union-attr]
    assert "-11" not in {a.id for a in m.leaf_areas()}


def test_semantic_level_settles_repeated_names(semantic: OsmAGMap) -> None:
    for p in semantic.passages.values():
        if p.name is None and len({semantic.areas[a].level for a in p.areas}) == 1:
            assert semantic.areas[p.areas[0]].level == p.level
    stairs = [a for a in semantic.areas.values() if a.name == "E1-ST-08"]
    assert {a.level for a in stairs} == {"0", "1"}
    for a in stairs:
        assert all(p.level == a.level for p in semantic.passages_of(a.id))


def test_real_maps_strict_raise_with_element_and_line() -> None:
    with pytest.raises(MapError) as info:
        load_map(FIXID, strict=True)
    assert info.value.element_id == "-179333" and info.value.line == 17611
    assert "placeholder_area" in str(info.value) and "out1" in str(info.value)
    with pytest.raises(MapError) as info:
        load_map(SEMANTIC, strict=True)
    assert info.value.element_id == "-125384" and info.value.line == 2247


# ---- crafted files ---------------------------------------------------------------------------


def test_minimal_map_geometry_and_passage() -> None:
    m = parse_osm(two_rooms(), strict=True)
    assert list(m.areas) == ["-10", "-20"]
    p = m.passage("-30")
    assert p.areas == ("-10", "-20")
    assert p.segment[0] == pytest.approx((4.0, 0.0), abs=1e-6)
    assert p.segment[1] == pytest.approx((4.0, 4.0), abs=1e-6)
    assert m.diagnostics == ()
    assert m.areas["-10"].polygon[1] == pytest.approx((4.0, 0.0), abs=1e-6)


def test_closed_passage_status() -> None:
    m = parse_osm(two_rooms(**{"osmAG:passage_status": "closed"}))
    assert m.passage("-30").closed
    assert not parse_osm(two_rooms()).passage("-30").closed


def test_root_by_tag_only_and_missing_root() -> None:
    xml = two_rooms().replace("root='true'", "")
    m = parse_osm(xml)
    assert kinds(m) == {"no_root": 1}  # first node used as origin
    assert m.nodes["-1"].x == 0.0
    with pytest.raises(MapError, match="no_root"):
        parse_osm(xml, strict=True)
    tagged = xml.replace(
        "<node id='-5'",
        "<node id='-99' lat='31.0' lon='121.0'><tag k='name' v='root'/></node><node id='-5'",
    )
    m2 = parse_osm(tagged, strict=True)
    assert m2.origin == (31.0, 121.0)


def test_semantic_references_and_draft_areatype_spelling() -> None:
    xml = two_rooms(**{"osmAG:from": "A", "osmAG:to": "B"}).replace(
        "osmAG:areaType' v='room'/><tag k='name' v='B'",
        "osmAG:areatype' v='stairs'/><tag k='name' v='B'",
    )
    m = parse_osm(xml, strict=True)
    assert m.reference_style == "semantic"
    assert m.passage("-30").areas == ("-10", "-20")
    assert m.areas["-20"].area_type == "stairs"


def test_name_classification_rules() -> None:
    xml = two_rooms().replace("v='A'", "v='E1-P1'").replace("v='B'", "v='E1d-ST-03'")
    m = parse_osm(xml)
    assert (m.areas["-10"].area_type, m.areas["-20"].area_type) == ("elevator", "stairs")
    import re

    rules = ClassifyRules(elevator_name=re.compile(r"^LIFT"))
    assert parse_osm(xml, rules=rules).areas["-10"].area_type == "room"


@pytest.mark.parametrize(
    ("mutate", "kind"),
    [
        (
            lambda s: s.replace("<way id='-30'>", "<way id='-30'><nd ref='-4'/>"),
            "passage_node_count",
        ),
        (lambda s: s.replace("<nd ref='-4'/><nd ref='-1'/>", "<nd ref='-4'/>"), "unclosed_area"),
        (
            lambda s: s.replace("v='-20'/><tag k='level'", "v='-77'/><tag k='level'"),
            "dangling_reference",
        ),
        (
            lambda s: s.replace("v='-20'/><tag k='level'", "v='out1'/><tag k='level'"),
            "placeholder_area",
        ),
        (lambda s: s.replace("<nd ref='-5'/>", "<nd ref='-55'/>"), "missing_node"),
        (lambda s: s.replace("v='-20'/><tag k='level'", "v='-10'/><tag k='level'"), "self_loop"),
    ],
)
def test_error_defects_tolerant_and_strict(mutate: object, kind: str) -> None:
    xml = mutate(two_rooms())  # type: ignore[operator]
    m = parse_osm(xml)
    assert kind in kinds(m)
    d = next(d for d in m.diagnostics if d.kind == kind)
    assert d.severity == "error" and d.line is not None
    with pytest.raises(MapError) as info:
        parse_osm(xml, strict=True)
    assert kind in str(info.value) and info.value.line is not None
    assert info.value.element_id == d.element_id


def test_untyped_ways_silent_but_mislabelled_warn() -> None:
    plain = way("-40", ["-1", "-2"], {"level": "1"})
    bare = way("-41", ["-1", "-2"], {})
    mislabelled = way("-42", ["-2", "-3"], {"osmAG:areaType": "passage", "osmAG:from": "-10"})
    base = two_rooms()
    m = parse_osm(base.replace("</osm>", plain + bare + mislabelled + "</osm>"))
    assert kinds(m) == {"untyped_way": 1}
    assert [w[0] for w in m.extra_ways] == ["-40", "-41", "-42"]


def test_ambiguous_reference_reported() -> None:
    # Two different areas named X on the same level, and a passage whose nodes neither holds.
    n_a, ring_a = square("-a", 0, 0)
    n_b, ring_b = square("-b", 10, 0)
    n_c, ring_c = square("-c", 20, 0)
    xml = osm(
        node("-1", 0, 0, "root='true'"),
        *n_a,
        *n_b,
        *n_c,
        way("-10", ring_a, area_tags("X", "1")),
        way("-11", ring_b, area_tags("X", "1")),
        way("-12", ring_c, area_tags("C", "1")),
        way(
            "-30",
            ["-c0", "-c3"],
            {"osmAG:type": "passage", "osmAG:from": "X", "osmAG:to": "C", "level": "1"},
        ),
    )
    m = parse_osm(xml)
    assert "ambiguous_reference" in kinds(m)
    assert m.passages == {}


def test_name_ambiguity_settled_by_passage_nodes() -> None:
    n_a, ring_a = square("-a", 0, 0)
    n_b, ring_b = square("-b", 4, 0)  # shares the edge x=4 with a
    n_c, ring_c = square("-c", 20, 0)
    ring_b = ["-a1", "-b1", "-b2", "-a2", "-a1"]
    xml = osm(
        node("-1", 0, 0, "root='true'"),
        *n_a,
        *n_b,
        *n_c,
        way("-10", ring_a, area_tags("X", "1")),
        way("-11", ring_c, area_tags("X", "1")),
        way("-12", ring_b, area_tags("C", "1")),
        way(
            "-30",
            ["-a1", "-a2"],
            {"osmAG:type": "passage", "osmAG:from": "X", "osmAG:to": "C", "level": "1"},
        ),
    )
    m = parse_osm(xml, strict=True)
    assert m.passage("-30").areas == ("-10", "-12")
    assert "duplicate_name" in kinds(m)


def test_standard_vertical_passage_uses_node_levels() -> None:
    n1, ring1 = square("-a", 0, 0)
    n2, ring2 = square("-b", 10, 0)
    xml = osm(
        node("-1", 0, 0, "root='true'"),
        *n1,
        *n2,
        way("-10", ring1, area_tags("E1-ST-01", "1")),
        way("-11", ring1, area_tags("E1-ST-01", "2")),
        way("-12", ring2, area_tags("E1-F2-COR-01", "2")),
        node("-v1", 2, 2, tags={"level": "1"}),
        node("-v2", 2, 2, tags={"level": "2"}),
        way(
            "-30",
            ["-v1", "-v2"],
            {
                "osmAG:type": "passage",
                "osmAG:from": "E1-ST-01",
                "osmAG:to": "E1-ST-01",
                "level": "2",
            },
        ),
    )
    m = parse_osm(xml, strict=True)
    p = m.passage("-30")
    assert p.vertical and p.areas == ("-10", "-11")
    assert m.areas["-10"].area_type == "stairs"
    assert "cross_level_passage" not in kinds(m)


def test_fix_id_vertical_passage_between_same_named_stairs() -> None:
    def doc(node_levels: bool) -> str:
        nodes, ring = square("-a", 0, 0)
        return osm(
            node("-1", 0, 0, "root='true'"),
            *nodes,
            way("-10", ring, area_tags("ST-1", "1", "stairs")),
            way("-11", ring, area_tags("ST-1", "2", "stairs")),
            node("-v1", 2, 2, tags={"level": "1"} if node_levels else None),
            node("-v2", 2, 2, tags={"level": "2"} if node_levels else None),
            way(
                "-30",
                ["-v1", "-v2"],
                {"osmAG:type": "passage", "osmAG:from": "-10", "osmAG:to": "-11", "level": "2"},
            ),
        )

    m = parse_osm(doc(node_levels=True), strict=True)
    assert m.passage("-30").vertical and m.passage("-30").areas == ("-10", "-11")
    assert m.diagnostics == ()
    # The same ids without per-node levels: an ordinary passage, and a suspect one.
    plain = parse_osm(doc(node_levels=False))
    assert not plain.passage("-30").vertical
    assert "cross_level_passage" in kinds(plain)


def test_parent_resolution_and_cycles() -> None:
    n1, ring1 = square("-a", 0, 0, 20)
    n2, ring2 = square("-b", 1, 1, 2)
    xml = osm(
        node("-1", 0, 0, "root='true'"),
        *n1,
        *n2,
        way("-10", ring1, area_tags("E1-F1", "1", "structure", **{"osmAG:parent": "-11"})),
        way("-11", ring2, area_tags("R1", "1", **{"osmAG:parent": "E1-F1"})),
    )
    m = parse_osm(xml)
    assert "parent_cycle" in kinds(m)
    parents = {a.id: a.parent for a in m.areas.values()}
    assert list(parents.values()).count(None) == 1  # the cycle is cut once


def test_unknown_tags_and_attrs_kept() -> None:
    xml = two_rooms(**{"haltnav:objects": "cup;mug"}).replace(
        "<way id='-10'", "<way id='-10' foo='bar'"
    )
    m = parse_osm(xml)
    assert m.areas["-10"].attrs == {"foo": "bar"}
    assert m.passage("-30").tags["haltnav:objects"] == "cup;mug"


def test_duplicate_tag_keeps_first() -> None:
    xml = two_rooms().replace("<tag k='name' v='A'/>", "<tag k='name' v='A'/><tag k='name' v='Z'/>")
    m = parse_osm(xml)
    assert m.areas["-10"].name == "A"
    assert kinds(m) == {"duplicate_tag": 1}


# ---- hostile and unreadable input ------------------------------------------------------------

XXE = """<?xml version="1.0"?>
<!DOCTYPE osm [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
<osm version="0.6"><node id="-1" lat="0" lon="0"><tag k="name" v="&xxe;"/></node></osm>
"""

LAUGHS = (
    '<?xml version="1.0"?>\n<!DOCTYPE lolz [\n<!ENTITY lol "lol">\n'
    + "\n".join(
        f'<!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">'
        for i in range(1, 10)
    )
    + '\n]>\n<osm version="0.6"><node id="-1" lat="0" lon="0">'
    + '<tag k="n" v="&lol9;"/></node></osm>\n'
)


@pytest.mark.parametrize("payload", [XXE, LAUGHS], ids=["xxe", "billion_laughs"])
def test_hostile_dtd_refused_fast(payload: str) -> None:
    t0 = time.perf_counter()
    with pytest.raises(MapError, match="DOCTYPE"):
        parse_osm(payload.encode())
    assert time.perf_counter() - t0 < 2.0


def test_external_entity_in_utf16_refused() -> None:
    with pytest.raises(MapError, match="DOCTYPE"):
        parse_osm(XXE.replace('"1.0"?>', '"1.0" encoding="UTF-16"?>').encode("utf-16"))


def test_undeclared_entity_is_not_xml() -> None:
    with pytest.raises(MapError, match="not well-formed"):
        parse_osm(b"<osm><node id='-1' lat='0' lon='0'><tag k='a' v='&foo;'/></node></osm>")


def test_size_limit_and_unreadable(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="byte limit"):
        parse_osm(two_rooms().encode(), max_bytes=100)
    with pytest.raises(MapError, match="cannot read"):
        load_map(tmp_path / "missing.osm")
    bad = tmp_path / "bad.osm"
    bad.write_text("<osm><node></osm>")
    with pytest.raises(MapError) as info:
        load_map(bad)
    assert info.value.path == str(bad) and info.value.line == 1
    with pytest.raises(MapError, match="expected <osm>"):
        parse_osm("<gpx/>")


def test_empty_osm_is_readable_but_unusable() -> None:
    m = parse_osm("<osm version='0.6'/>")
    assert set(kinds(m)) == {"no_root", "no_areas"}
    with pytest.raises(MapError):
        parse_osm("<osm version='0.6'/>", strict=True)


@pytest.mark.parametrize(
    "payload",
    [
        b"<osm>" + b"<a>" * 5000 + b"</a>" * 5000 + b"</osm>",
        b"<osm><node id='1' lat='0' lon='0'><tag k='a' v='"
        + b"x" * 12_000_000
        + b"'/></node></osm>",
    ],
    ids=["deep_nesting", "huge_text"],
)
def test_resource_limits_give_map_error(payload: bytes) -> None:
    t0 = time.perf_counter()
    with pytest.raises(MapError, match="not well-formed"):
        parse_osm(payload)
    assert time.perf_counter() - t0 < 2.0


def test_untyped_door_with_area_type_passage_is_recovered() -> None:
    # Issue 13 item 5: osmAG:areaType=passage without osmAG:type (a door as the author meant it).
    nodes, ring = square("-a", 0, 0)
    other, ring2 = square("-b", 4, 0)
    door = {"osmAG:areaType": "passage", "osmAG:from": "-10", "osmAG:to": "-12", "level": "1"}
    loose = {"osmAG:areaType": "passage", "level": "1"}  # no from/to: not a usable door
    xml = osm(
        node("-1", 0, 0, "root='true'"),
        *nodes,
        *other,
        way("-10", ring, area_tags("A", "1")),
        way("-12", ring2, area_tags("B", "1")),
        way("-30", ["-a1", "-a2"], door),
        way("-31", ["-a1", "-a2"], loose),
    )
    m = parse_osm(xml)
    assert set(m.passages) == {"-30"} and m.passage("-30").areas == ("-10", "-12")
    (warn,) = [d for d in m.diagnostics if d.kind == "untyped_passage"]
    assert warn.element_id == "-30" and warn.severity == "warning"
    assert [d.element_id for d in m.diagnostics if d.kind == "untyped_way"] == ["-31"]
    assert "isolated_area" not in kinds(m)
    # Written back, the door carries osmAG:type and reads without the warning.
    from haltnav_agent.osmag import to_xml_bytes

    again = parse_osm(to_xml_bytes(m))
    assert again.passage("-30").tags["osmAG:type"] == "passage"
    assert "untyped_passage" not in kinds(again)


def test_vertical_link_between_names_that_differ_by_a_level_token() -> None:
    nodes, ring = square("-a", 0, 0)
    xml = osm(
        node("-1", 0, 0, "root='true'"),
        *nodes,
        way("-10", ring, area_tags("E1-F1-ST-01", "1", "stairs")),
        way("-11", ring, area_tags("E1-F2-ST-01", "2", "stairs")),
        node("-v1", 2, 2, tags={"level": "1"}),
        node("-v2", 2, 2, tags={"level": "2"}),
        way(
            "-30",
            ["-v1", "-v2"],
            {
                "osmAG:type": "passage",
                "osmAG:from": "E1-F1-ST-01",
                "osmAG:to": "E1-F2-ST-01",
                "level": "2",
            },
        ),
    )
    m = parse_osm(xml, strict=True)
    assert m.passage("-30").vertical and m.passage("-30").areas == ("-10", "-11")
    assert m.diagnostics == ()
