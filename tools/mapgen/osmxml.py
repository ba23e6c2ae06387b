"""Write a built map as osmAG XML in the layout JOSM saves (and real fix_id files use).

Single-quoted attributes, two-space indent, negative ids, ``action='modify' visible='true'``
everywhere, the root node first with both markers (the ``root='true'`` attributes the C++
parser needs and the ``name=root`` tag the standard names), tags sorted by key as JOSM does,
all areas before all passages (the C++ parser looks up areas while reading passages).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from haltnav_agent.osmag.model import MapObject
from haltnav_agent.osmag.projection import LocalProjection

from .geometry import BuiltMap, Point

__all__ = ["ORIGIN", "to_osm_xml"]

# A fixed, fictional site; all bundled maps share it (a map is its own frame anyway).
ORIGIN = (31.17947960453, 121.59139728492)
NODE_ID0 = -100001
WAY_ID0 = -200001
_COMMON = "action='modify' visible='true'"


def _q(value: str) -> str:
    return (
        value.replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace("'", "&apos;")
        .replace('"', "&quot;")
    )


def _deg(v: float) -> str:
    return f"{v:.11f}".rstrip("0").rstrip(".")


def _num(v: float) -> str:
    return f"{v:.2f}".rstrip("0").rstrip(".")


def _tags(tags: dict[str, str], indent: str) -> list[str]:
    return [f"{indent}<tag k='{_q(k)}' v='{_q(v)}' />" for k, v in sorted(tags.items())]


def to_osm_xml(m: BuiltMap, objects: Sequence[MapObject] = ()) -> str:
    """The file text of ``m`` (deterministic: ids follow file order).

    ``objects`` (with ``area`` the way ids this function gives) are written as object nodes after
    every other node, and their names leave the areas' ``haltnav:objects`` tags.
    """
    proj = LocalProjection(*ORIGIN)
    lines = ["<?xml version='1.0' encoding='UTF-8'?>", "<osm version='0.6' generator='JOSM'>"]
    node_lines: list[str] = []
    node_ids: dict[tuple[str, Point], int] = {}
    next_node = NODE_ID0

    def new_node(x: float, y: float, tags: dict[str, str] | None = None) -> int:
        nonlocal next_node
        nid, next_node = next_node, next_node - 1
        lat, lon = proj.to_wgs84(x, y)
        head = f"  <node id='{nid}' {_COMMON} lat='{_deg(lat)}' lon='{_deg(lon)}'"
        if tags:
            node_lines.extend([head + ">", *_tags(tags, "    "), "  </node>"])
        else:
            node_lines.append(head + " />")
        return nid

    root = f"  <node id='{next_node}' {_COMMON} lat='{_deg(ORIGIN[0])}' lon='{_deg(ORIGIN[1])}'"
    root += " root='true' alt='0.00' x='0' y='0' z='0' qx='0' qy='0' qz='0'>"
    node_lines += [root, "    <tag k='name' v='root' />", "  </node>"]
    next_node -= 1

    way_ids = {a.key: WAY_ID0 - i for i, a in enumerate(m.areas)}
    way_lines: list[str] = []
    for a in m.areas:
        refs = []
        for q in a.ring:
            key = (a.key[0], q)
            if key not in node_ids:
                node_ids[key] = new_node(*q)
            refs.append(node_ids[key])
        s = a.spec
        tags = {
            "osmAG:type": "area",
            "osmAG:areaType": s.area_type,
            "name": s.name,
            "level": s.level,
            "height": _num(s.height),
            "indoor": "area" if s.area_type == "structure" else "room",
        }
        if s.corridor:
            # Real files say indoor=room and rely on *-COR-* names; "hallway" needs the
            # Simple Indoor Tagging value so that is_corridor() still finds it.
            tags["indoor"] = "corridor"
        if a.parent is not None:
            tags["osmAG:parent"] = str(way_ids[a.parent])
        placed = {o.name for o in objects if o.area == str(way_ids[a.key])}
        listed = [o for o in s.objects if o not in placed]
        if listed:
            tags["haltnav:objects"] = ";".join(listed)
        way_lines.append(f"  <way id='{way_ids[a.key]}' {_COMMON}>")
        way_lines += [f"    <nd ref='{r}' />" for r in [*refs, refs[0]]]
        way_lines += [*_tags(tags, "    "), "  </way>"]

    for i, p in enumerate(m.passages):
        if p.vertical:
            x, y = p.segment[0]
            refs = [new_node(x, y, {"level": p.a[0]}), new_node(x, y, {"level": p.b[0]})]
        else:
            refs = [node_ids[(p.level, q)] for q in p.segment]
        tags = {
            "osmAG:type": "passage",
            "osmAG:from": str(way_ids[p.a]),
            "osmAG:to": str(way_ids[p.b]),
            "level": p.level,
            "name": p.name,
        }
        if p.vertical and p.height is not None:
            tags["height"] = _num(p.height)
        else:
            tags["door"] = "no" if p.opening else "hinged"
        way_lines.append(f"  <way id='{WAY_ID0 - len(m.areas) - i}' {_COMMON}>")
        way_lines += [f"    <nd ref='{r}' />" for r in refs]
        way_lines += [*_tags(tags, "    "), "  </way>"]

    for o in objects:
        # OSM's direction is clockwise from north; the model's yaw is anticlockwise from east.
        direction = (90.0 - math.degrees(o.yaw)) % 360.0
        tags = {"haltnav:object": o.name, "direction": _num(direction)}
        if o.level is not None:
            tags["level"] = o.level
        new_node(o.x, o.y, tags)
    return "\n".join([*lines, *node_lines, *way_lines, "</osm>", ""])
