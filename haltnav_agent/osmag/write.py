"""Writing an :class:`OsmAGMap` back to OSM 0.6 XML that JOSM opens and this parser re-reads.

Ids, attributes (``action``, ``visible``, ``root`` ...) and every tag are kept, unknown ones
included, and so are the ways the parser could not use (they sit in ``extra_ways``), so a file
round-trips: parse, write, parse gives the same map. Comments and element order between ways are
not kept: ways are written areas first (the upstream C++ reader needs that), then the other ways,
then passages. Nodes keep their original lat/lon text unless their metric position was changed.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO

from haltnav_agent.errors import MapError, UnknownPassage
from haltnav_agent.osmag.classify import AREA_TYPE_KEYS
from haltnav_agent.osmag.model import Area, Node, OsmAGMap, Passage
from haltnav_agent.osmag.passages import CLOSED_VALUES, STATUS_KEY
from haltnav_agent.osmag.projection import LocalProjection
from haltnav_agent.outputs import write_bytes

__all__ = ["CLOSED_REASON_KEY", "to_xml_bytes", "write_osm"]

CLOSED_REASON_KEY = "haltnav:closed_reason"

# A node whose stored x/y is further than this from its projected lat/lon was moved in memory.
_MOVED_TOL_M = 1e-7

_ESCAPES = str.maketrans(
    {"&": "&amp;", "<": "&lt;", ">": "&gt;", "'": "&apos;", '"': "&quot;"}
    | {"\n": "&#10;", "\r": "&#13;", "\t": "&#9;"}
)


def _q(value: str) -> str:
    return "'" + str(value).translate(_ESCAPES) + "'"


def _attrs(pairs: Iterable[tuple[str, str]]) -> str:
    return "".join(f" {k}={_q(v)}" for k, v in pairs)


def _tags(tags: Mapping[str, str], indent: str = "    ") -> list[str]:
    return [f"{indent}<tag k={_q(k)} v={_q(v)} />" for k, v in tags.items()]


def _fmt_coord(v: float) -> str:
    # repr gives the shortest text that reads back to the same float: the file's own digits.
    return repr(float(v))


def _node_latlon(node: Node, proj: LocalProjection) -> tuple[float, float]:
    x, y = proj.to_local(node.lat, node.lon)
    if math.hypot(x - node.x, y - node.y) <= _MOVED_TOL_M:
        return node.lat, node.lon
    return proj.to_wgs84(node.x, node.y)


def _node_xml(node: Node, proj: LocalProjection) -> list[str]:
    lat, lon = _node_latlon(node, proj)
    attrs = [("id", node.id)]
    rest = dict(node.attrs)
    for key in ("action", "visible"):
        if key in rest:
            attrs.append((key, rest.pop(key)))
    attrs += [("lat", _fmt_coord(lat)), ("lon", _fmt_coord(lon)), *rest.items()]
    if not node.tags:
        return [f"  <node{_attrs(attrs)} />"]
    return [f"  <node{_attrs(attrs)}>", *_tags(node.tags), "  </node>"]


def _way_xml(
    way_id: str, refs: Iterable[str], tags: Mapping[str, str], attrs: Mapping[str, str]
) -> list[str]:
    head = [("id", way_id), *attrs.items()]
    lines = [f"  <way{_attrs(head)}>"]
    lines += [f"    <nd ref={_q(r)} />" for r in refs]
    lines += _tags(tags)
    lines.append("  </way>")
    return lines


def _area_tags(area: Area) -> dict[str, str]:
    tags = dict(area.tags)
    tags.setdefault("osmAG:type", "area")
    if not any(k in tags for k in AREA_TYPE_KEYS):
        tags["osmAG:areaType"] = area.area_type
    if area.name is not None:
        tags.setdefault("name", area.name)
    if area.level is not None:
        tags.setdefault("level", area.level)
    if area.parent is not None:
        tags.setdefault("osmAG:parent", area.parent)
    return tags


def _area_refs(area: Area, nodes: Mapping[str, Node]) -> tuple[str, ...]:
    refs = area.node_ids
    if not refs:
        raise MapError("area has no node ids; cannot write it", element_id=area.id)
    if refs[0] != refs[-1]:
        refs = (*refs, refs[0])
    missing = [r for r in refs if r not in nodes]
    if missing:
        raise MapError(f"area uses unknown node(s) {', '.join(missing)}", element_id=area.id)
    return refs


def _passage_tags(p: Passage, closed: bool, extra: Mapping[str, str]) -> dict[str, str]:
    tags = dict(p.tags)
    tags.setdefault("osmAG:type", "passage")
    tags.setdefault("osmAG:from", p.areas[0])
    tags.setdefault("osmAG:to", p.areas[1])
    if p.level is not None:
        tags.setdefault("level", p.level)
    if closed:
        tags[STATUS_KEY] = "closed"
    elif tags.get(STATUS_KEY, "").strip().lower() in CLOSED_VALUES:
        del tags[STATUS_KEY]  # reopened in memory: the model's flag wins over the stale tag
    tags.update(extra)
    return tags


def to_xml_bytes(
    osm_map: OsmAGMap,
    *,
    closed_passages: Iterable[str] | Mapping[str, str] = (),
    extra_tags: Mapping[str, Mapping[str, str]] | None = None,
) -> bytes:
    """Serialise ``osm_map`` to OSM 0.6 XML (UTF-8).

    Args:
        osm_map: The map to write.
        closed_passages: Passage ids to write as ``osmAG:passage_status=closed`` (in addition to
            those already closed in the map). A mapping ``{id: reason}`` also writes the reason
            as ``haltnav:closed_reason``.
        extra_tags: Per-passage tags to add or override, ``{passage_id: {key: value}}``.

    Raises:
        UnknownPassage: A passage id in ``closed_passages`` or ``extra_tags`` is not in the map.
        MapError: An area or passage uses a node the map does not have.
    """
    reasons = dict(closed_passages) if isinstance(closed_passages, Mapping) else {}
    closed = set(reasons) if reasons else set(closed_passages)
    extra = {k: dict(v) for k, v in (extra_tags or {}).items()}
    for pid in [*closed, *extra]:
        if pid not in osm_map.passages:
            raise UnknownPassage(f"no passage with id {pid!r} to write", element_id=pid)
    for pid, reason in reasons.items():
        if reason:
            extra.setdefault(pid, {}).setdefault(CLOSED_REASON_KEY, str(reason))

    proj = LocalProjection(*osm_map.origin)
    header = {"version": "0.6", "generator": "haltnav_agent"} | dict(osm_map.header)
    out = ["<?xml version='1.0' encoding='UTF-8'?>", f"<osm{_attrs(header.items())}>"]
    bounds = [x for x in osm_map.extra_xml if x.lstrip().startswith("<bounds")]
    out += [f"  {x}" for x in bounds]
    for node in osm_map.nodes.values():
        out += _node_xml(node, proj)
    # Duplicate copies go back too (after the areas, so they stay the later copy on re-reading).
    copies = [d.area for d in osm_map.duplicates.values()]
    for area in [*osm_map.areas.values(), *copies]:
        out += _way_xml(area.id, _area_refs(area, osm_map.nodes), _area_tags(area), area.attrs)
    for way_id, refs, tags, attrs in osm_map.extra_ways:
        out += _way_xml(way_id, refs, tags, attrs)
    for p in osm_map.passages.values():
        missing = [r for r in p.node_ids if r not in osm_map.nodes]
        if missing:
            raise MapError(f"passage uses unknown node(s) {', '.join(missing)}", element_id=p.id)
        tags = _passage_tags(p, p.closed or p.id in closed, extra.get(p.id, {}))
        out += _way_xml(p.id, p.node_ids, tags, p.attrs)
    out += [f"  {x}" for x in osm_map.extra_xml if x not in bounds]
    out.append("</osm>")
    return ("\n".join(out) + "\n").encode("utf-8")


def write_osm(
    osm_map: OsmAGMap,
    path_or_file: str | Path | IO[bytes] | IO[str],
    *,
    closed_passages: Iterable[str] | Mapping[str, str] = (),
    extra_tags: Mapping[str, Mapping[str, str]] | None = None,
) -> None:
    """Write ``osm_map`` as osmAG XML to a path (atomically) or an open file.

    See :func:`to_xml_bytes` for the arguments; a path is written as
    :func:`haltnav_agent.outputs.write_bytes` writes (missing folders are made).

    Raises:
        OutputError: The path cannot be written (the file that was there is kept).
    """
    data = to_xml_bytes(osm_map, closed_passages=closed_passages, extra_tags=extra_tags)
    if isinstance(path_or_file, str | Path):
        write_bytes(path_or_file, data)
        return
    if isinstance(path_or_file, io.TextIOBase):
        path_or_file.write(data.decode("utf-8"))
    else:
        path_or_file.write(data)  # type: ignore[arg-type]
