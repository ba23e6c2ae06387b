"""Small osmAG maps built in code for the planning tests.

Nodes are shared by coordinate, so two polygons that list the same corner share its node id and a
passage whose ends are corners of both polygons is matched by ids, as in a well-formed file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest

from haltnav_agent.osmag.model import Area, Node, OsmAGMap, Passage

REAL_MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
MERGE_2 = REAL_MAPS / "shanghaitech_merge_2.fixid.osm"

Pt = tuple[float, float]


def shared_cache(factory: pytest.TempPathFactory) -> Path:
    """One cost-cache folder per test session, so the real map is built once for all modules."""
    path = factory.getbasetemp() / "planner-cost-cache"
    path.mkdir(exist_ok=True)
    return path


class MapBuilder:
    def __init__(self) -> None:
        self.nodes: dict[str, Node] = {}
        self._by_xy: dict[tuple[float, float], str] = {}
        self.areas: dict[str, Area] = {}
        self.passages: dict[str, Passage] = {}

    def node(self, p: Pt) -> str:
        key = (round(p[0], 6), round(p[1], 6))
        nid = self._by_xy.get(key)
        if nid is None:
            nid = str(-(len(self.nodes) + 1))
            self.nodes[nid] = Node(nid, p[0], p[1], 0.0, 0.0)
            self._by_xy[key] = nid
        return nid

    def area(
        self,
        aid: str,
        poly: Sequence[Pt],
        *,
        level: str | None = "1",
        kind: str = "room",
        objects: str | None = None,
        parent: str | None = None,
    ) -> MapBuilder:
        ids = tuple(self.node(p) for p in poly)
        tags = {"osmAG:type": "area", "name": aid, "level": str(level)}
        if objects:
            tags["haltnav:objects"] = objects
        self.areas[aid] = Area(
            aid,
            aid,
            level,
            kind,
            tuple(poly),
            (*ids, ids[0]),
            parent,
            tags,  # type: ignore[arg-type]
        )
        return self

    def door(
        self,
        pid: str,
        a: str,
        b: str,
        p0: Pt,
        p1: Pt,
        *,
        level: str | None = "1",
        closed: bool = False,
    ) -> MapBuilder:
        self.passages[pid] = Passage(
            pid, (a, b), (self.node(p0), self.node(p1)), (p0, p1), level, pid, closed
        )
        return self

    def build(self) -> OsmAGMap:
        return OsmAGMap(dict(self.areas), dict(self.passages), dict(self.nodes), (0.0, 0.0))


def strip_map(*, closed: Sequence[str] = ()) -> OsmAGMap:
    """A 12 m x 2 m corridor C with rooms A, D, B (4 m x 4 m) north of it.

    Doors: A-C ``ac``, D-C ``dc``, two parallel B-C doors ``bc1`` and ``bc2``, and the
    side doors A-D ``ad`` and D-B ``db``. Room A holds a sofa, room B a fridge.
    """
    mb = MapBuilder()
    mb.area(
        "C",
        [(0, 0), (12, 0), (12, 2), (11.8, 2), (11, 2), (10, 2), (9, 2), (6, 2), (5, 2),
         (2, 2), (1, 2), (0, 2)],
    )  # fmt: skip
    mb.area("A", [(0, 2), (1, 2), (2, 2), (4, 2), (4, 3), (4, 4), (4, 6), (0, 6)], objects="sofa")
    mb.area("D", [(4, 2), (5, 2), (6, 2), (8, 2), (8, 3), (8, 4), (8, 6), (4, 6), (4, 4), (4, 3)])
    mb.area(
        "B",
        [(8, 2), (9, 2), (10, 2), (11, 2), (11.8, 2), (12, 2), (12, 6), (8, 6), (8, 4), (8, 3)],
        objects="fridge; kettle",
    )
    mb.door("ac", "A", "C", (1, 2), (2, 2), closed="ac" in closed)
    mb.door("dc", "D", "C", (5, 2), (6, 2), closed="dc" in closed)
    mb.door("bc1", "B", "C", (9, 2), (10, 2), closed="bc1" in closed)
    mb.door("bc2", "B", "C", (11, 2), (11.8, 2), closed="bc2" in closed)
    mb.door("ad", "A", "D", (4, 3), (4, 4), closed="ad" in closed)
    mb.door("db", "D", "B", (8, 3), (8, 4), closed="db" in closed)
    return mb.build()


def move_one_vertex(
    src: Path, dst: Path, east: float = 700.0, north: float = 700.0
) -> tuple[str, str]:
    """Copy ``src`` to ``dst`` with one vertex of a room that has doors moved (about 1 km).

    The vertex is one used by no other way, so only that room changes shape. Returns
    ``(area_id, node_id)``.
    """
    from lxml import etree

    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.osmag.projection import LocalProjection

    m = load_map(src)
    tree = etree.parse(str(src))
    uses: dict[str, int] = {}
    for nd in tree.iter("nd"):
        uses[nd.get("ref")] = uses.get(nd.get("ref"), 0) + 1
    for aid in m.leaf_ids:
        area = m.areas[aid]
        if area.area_type != "room" or len(m.passages_of(aid)) < 2:
            continue
        nid = next((n for n in area.node_ids if uses.get(n) == 1), None)
        if nid is not None:
            break
    else:
        raise AssertionError(f"{src} has no room vertex used by one way only")
    node = next(n for n in tree.iter("node") if n.get("id") == nid)
    proj = LocalProjection(*m.origin)
    lat, lon = proj.to_wgs84(m.nodes[nid].x + east, m.nodes[nid].y + north)
    node.set("lat", repr(lat))
    node.set("lon", repr(lon))
    tree.write(str(dst), xml_declaration=True, encoding="UTF-8")
    return aid, nid


def two_floor_map(*, elevator: bool = True, narrow_lift_door: bool = False) -> OsmAGMap:
    """Two floors, each a 10 m x 4 m hall H with a 4 m x 4 m room R north of its east end.

    Stairs S (east end, next to the rooms) and, with ``elevator``, a lift E (west end) join
    the floors through vertical links ``s12`` and ``e12``, so the shortest way between floors
    is the stairs. Doors: ``r1`` R1-H1 and ``r2`` R2-H2, ``s1``/``s2`` into the stairs,
    ``e1``/``e2`` into the lift (0.6 m wide with ``narrow_lift_door``, else 1 m). The rooms
    hold a sofa (R1) and a desk (R2).
    """
    nodes: dict[str, Node] = {}
    areas: dict[str, Area] = {}
    passages: dict[str, Passage] = {}

    def node(p: Pt, level: str) -> str:
        nid = str(-(len(nodes) + 1))
        nodes[nid] = Node(nid, p[0], p[1], 0.0, 0.0)
        return nid

    def area(aid: str, poly: Sequence[Pt], level: str, kind: str, objects: str = "") -> None:
        ids = tuple(node(p, level) for p in poly)
        tags = {"osmAG:type": "area", "name": aid, "level": level}
        if objects:
            tags["haltnav:objects"] = objects
        areas[aid] = Area(aid, aid, level, kind, tuple(poly), (*ids, ids[0]), None, tags)  # type: ignore[arg-type]

    def door(
        pid: str, a: str, b: str, p0: Pt, p1: Pt, level: str, *, vertical: bool = False
    ) -> None:
        passages[pid] = Passage(
            pid, (a, b), (node(p0, level), node(p1, level)), (p0, p1), level, pid, vertical=vertical
        )

    lift_w = 0.6 if narrow_lift_door else 1.0
    for lv in ("1", "2"):
        area(f"H{lv}", [(0, 0), (10, 0), (10, 4), (0, 4)], lv, "room")
        area(
            f"R{lv}",
            [(6, 4), (10, 4), (10, 8), (6, 8)],
            lv,
            "room",
            "sofa" if lv == "1" else "desk",
        )
        area(f"S{lv}", [(10, 0), (12, 0), (12, 4), (10, 4)], lv, "stairs")
        door(f"r{lv}", f"R{lv}", f"H{lv}", (8, 4), (9, 4), lv)
        door(f"s{lv}", f"S{lv}", f"H{lv}", (10, 1.5), (10, 2.5), lv)
        if elevator:
            area(f"E{lv}", [(-2, 0), (0, 0), (0, 4), (-2, 4)], lv, "elevator")
            door(f"e{lv}", f"E{lv}", f"H{lv}", (0, 2 - lift_w / 2), (0, 2 + lift_w / 2), lv)
    door("s12", "S1", "S2", (11, 2), (11, 2), "2", vertical=True)
    if elevator:
        door("e12", "E1", "E2", (-1, 2), (-1, 2), "2", vertical=True)
    return OsmAGMap(areas, passages, nodes, (0.0, 0.0))
