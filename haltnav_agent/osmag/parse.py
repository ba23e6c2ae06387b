"""Reading osmAG files into an :class:`OsmAGMap`, tolerantly or strictly.

Tolerant mode (the default) keeps every usable area and passage and reports each defect of the
file as a :class:`Diagnostic` (osmag.md §9). Strict mode raises :class:`MapError` at the first
``error``-severity defect, naming the element id and its source line. Unusable osmAG ways are kept
verbatim in :attr:`OsmAGMap.extra_ways`, so writing the map back loses nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from haltnav_agent.osmag.classify import (
    AREA_TYPE_KEYS,
    DEFAULT_RULES,
    ClassifyRules,
    classify_area,
)
from haltnav_agent.osmag.diagnostics import Reporter
from haltnav_agent.osmag.model import (
    OBJECT_CLASS_TAG,
    OBJECT_TAG,
    Area,
    DuplicateArea,
    MapObject,
    Node,
    OsmAGMap,
    Passage,
)
from haltnav_agent.osmag.passages import build_passages
from haltnav_agent.osmag.projection import LocalProjection
from haltnav_agent.osmag.resolve import AreaIndex, Probe
from haltnav_agent.osmag.xmlload import DEFAULT_MAX_VALUE_CHARS, RawNode, RawWay, load_xml

__all__ = ["load_map", "parse_osm"]

ExtraWay = tuple[str, tuple[str, ...], Mapping[str, str], Mapping[str, str]]

_MIN_AREA_M2 = 1e-6


def load_map(
    path: str | Path,
    strict: bool = False,
    *,
    max_bytes: int | None = None,
    max_elements: int | None = None,
    rules: ClassifyRules = DEFAULT_RULES,
) -> OsmAGMap:
    """Read an osmAG file from ``path`` (see :func:`parse_osm`); a ``str`` is always a path."""
    return parse_osm(
        Path(path), strict=strict, max_bytes=max_bytes, max_elements=max_elements, rules=rules
    )


def parse_osm(
    source: str | Path | bytes,
    *,
    strict: bool = False,
    max_bytes: int | None = None,
    max_elements: int | None = None,
    max_value_chars: int = DEFAULT_MAX_VALUE_CHARS,
    rules: ClassifyRules = DEFAULT_RULES,
) -> OsmAGMap:
    """Parse an osmAG map.

    Args:
        source: A path, XML text (a ``str`` starting with ``<``), or bytes.
        strict: Raise at the first error-severity defect instead of reporting it.
        max_bytes: Refuse inputs larger than this (default ``$HALTNAV_MAX_MAP_BYTES`` or 64 MiB).
        max_elements: Refuse documents with more XML elements, every start tag counted
            (default ``$HALTNAV_MAX_MAP_ELEMENTS`` or 1,000,000); see :mod:`.xmlload`.
        max_value_chars: Refuse attribute values longer than this.
        rules: Name patterns for typing areas and recognising placeholder references.

    Returns:
        The map, with :attr:`OsmAGMap.diagnostics` listing every defect found.

    Raises:
        MapError: The input is unreadable, over a size limit, not XML, declares a DTD or
            entities (XXE), or (strict mode) has a defect that makes an element unusable.
    """
    path = None if isinstance(source, bytes) else str(source)
    if isinstance(source, str) and source.lstrip().startswith("<"):
        path = None
    report = Reporter(strict=strict, path=path)
    doc = load_xml(
        source,
        max_bytes=max_bytes,
        max_elements=max_elements,
        max_value_chars=max_value_chars,
        report=report,
    )
    origin, nodes = _build_nodes(doc.nodes, report)
    extra: list[ExtraWay] = []
    area_ways: list[RawWay] = []
    passage_ways: list[RawWay] = []
    seen_ways: set[str] = set()
    for way in doc.ways:
        if way.id in seen_ways:
            report.add(
                "duplicate_way",
                way.id,
                "way id used twice; the later way is ignored",
                error=True,
                line=way.line,
            )
            continue
        seen_ways.add(way.id)
        wtype = way.tags.get("osmAG:type")
        if wtype == "area":
            area_ways.append(way)
        elif wtype == "passage":
            passage_ways.append(way)
        elif wtype is None and _untyped_door(way):
            # A door its author meant (osmag.md §9): dropping it can cut a stairwell off.
            report.add(
                "untyped_passage",
                way.id,
                "two-node way with osmAG:areaType=passage and osmAG:from/osmAG:to but no "
                "osmAG:type; read as a passage (add osmAG:type=passage to the way)",
                line=way.line,
            )
            passage_ways.append(way)
        else:
            _note_other_way(way, wtype, report)
            extra.append(_raw(way))

    duplicates: dict[str, DuplicateArea] = {}
    areas = _build_areas(area_ways, nodes, rules, report, extra, duplicates)
    aliases = {d: areas[dup.kept] for d, dup in duplicates.items()}
    index = AreaIndex(areas.values(), rules, aliases=aliases)
    areas = _resolve_parents(areas, index, report)
    objects = _build_objects(nodes, areas, report)
    areas = _locate_objects(areas, objects)
    index = AreaIndex(areas.values(), rules, aliases={d: areas[a.id] for d, a in aliases.items()})
    passages, style = build_passages(passage_ways, nodes, index, report, extra)
    _report_isolated(areas, passages, report)
    if not areas:
        report.add("no_areas", "map", "the map has no usable area", error=True)
    return OsmAGMap(
        areas=areas,
        passages=passages,
        nodes=nodes,
        origin=origin,
        reference_style=style,
        diagnostics=tuple(report.items),
        source=path,
        header=dict(doc.header),
        extra_ways=tuple(extra),
        extra_xml=tuple(doc.extra_xml),
        duplicates=duplicates,
        objects=objects,
    )


def _raw(way: RawWay) -> ExtraWay:
    return (way.id, way.refs, dict(way.tags), dict(way.attrs))


def _coord(text: str | None, limit: float) -> float | None:
    if text is None:
        return None
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) and abs(v) <= limit else None


def _is_root(n: RawNode) -> bool:
    return n.attrs.get("root", "").strip().lower() == "true" or n.tags.get("name") == "root"


def _build_nodes(
    raw: list[RawNode], report: Reporter
) -> tuple[tuple[float, float], dict[str, Node]]:
    valid: list[tuple[RawNode, float, float]] = []
    for n in raw:
        lat, lon = _coord(n.lat, 90.0), _coord(n.lon, 180.0)
        if lat is None or lon is None:
            report.add(
                "bad_node",
                n.id,
                f"node has no valid lat/lon (lat={n.lat!r}, lon={n.lon!r}); ignored",
                error=True,
                line=n.line,
            )
            continue
        valid.append((n, lat, lon))
    root = next((v for v in valid if _is_root(v[0])), None)
    if root is None:
        root = valid[0] if valid else None
        report.add(
            "no_root",
            root[0].id if root else "map",
            "no node has root='true' or name=root"
            + ("; using the first node as the origin" if root else ""),
            error=True,
            line=root[0].line if root else None,
        )
    origin = (root[1], root[2]) if root else (0.0, 0.0)
    proj = LocalProjection(*origin)
    nodes: dict[str, Node] = {}
    for n, lat, lon in valid:
        if n.id in nodes:
            first = nodes[n.id]
            same = first.lat == lat and first.lon == lon
            report.add(
                "duplicate_node",
                n.id,
                "node id used twice"
                + (" with identical coordinates" if same else " with different coordinates")
                + f"; keeping the first (line {first.line})",
                line=n.line,
            )
            continue
        x, y = proj.to_local(lat, lon)
        nodes[n.id] = Node(n.id, x, y, lat, lon, dict(n.tags), dict(n.attrs), n.line)
    return origin, nodes


def _build_objects(
    nodes: Mapping[str, Node], areas: Mapping[str, Area], report: Reporter
) -> tuple[MapObject, ...]:
    parents = {a.parent for a in areas.values() if a.parent is not None}
    leaves = [a for a in areas.values() if a.id not in parents]
    out: list[MapObject] = []
    for n in nodes.values():
        name = n.tags.get(OBJECT_TAG, "").strip()
        if not name:
            if OBJECT_TAG in n.tags:
                report.add("empty_object", n.id, f"{OBJECT_TAG} is empty; ignored", line=n.line)
            continue
        level = n.tags.get("level")
        holders = [
            a
            for a in leaves
            if (level is None or a.level is None or a.level == level) and a.contains(n.x, n.y)
        ]
        if not holders:
            report.add(
                "object_outside_areas",
                n.id,
                f"object {name!r} is not inside any area"
                + (f" on level {level}" if level is not None else "")
                + "; move the node into its room (it is kept but not used)",
                line=n.line,
                value=name,
            )
            continue
        area = min(holders, key=lambda a: a.area_m2)
        # OSM writes direction in degrees clockwise from north; yaw is from east, anticlockwise.
        yaw = _coord(n.tags.get("direction"), 360.0)
        out.append(
            MapObject(
                name=name,
                area=area.id,
                x=n.x,
                y=n.y,
                level=level if level is not None else area.level,
                object_class=n.tags.get(OBJECT_CLASS_TAG, "").strip() or name,
                node_id=n.id,
                yaw=math.radians(90.0 - yaw) if yaw is not None else 0.0,
            )
        )
    return tuple(out)


def _locate_objects(areas: dict[str, Area], objects: tuple[MapObject, ...]) -> dict[str, Area]:
    from dataclasses import replace

    held: dict[str, list[str]] = {}
    for o in objects:
        held.setdefault(o.area, []).append(o.name)
    return {
        aid: replace(a, located=tuple(held[aid])) if aid in held else a for aid, a in areas.items()
    }


def _untyped_door(way: RawWay) -> bool:
    tags = way.tags
    kind = next((tags[k] for k in AREA_TYPE_KEYS if k in tags), "")
    return (
        kind.strip().lower() == "passage"
        and len(way.refs) == 2
        and bool(tags.get("osmAG:from", "").strip())
        and bool(tags.get("osmAG:to", "").strip())
    )


def _note_other_way(way: RawWay, wtype: str | None, report: Reporter) -> None:
    if wtype is None:
        # Plain auxiliary ways (untagged, or only ``level``) are skipped silently; a way that
        # carries osmAG keys without osmAG:type looks like a mislabelled area or passage.
        keys = [k for k in way.tags if k.startswith("osmAG:")]
        if keys:
            report.add(
                "untyped_way",
                way.id,
                f"way has osmAG tags ({', '.join(sorted(keys))}) but no osmAG:type; ignored",
                line=way.line,
            )
        return
    report.add(
        "unknown_way_type",
        way.id,
        f"osmAG:type={wtype!r} is neither 'area' nor 'passage'; kept but not used",
        line=way.line,
        value=wtype,
    )


def _polygon_problem(way: RawWay, nodes: Mapping[str, Node]) -> tuple[str, str] | None:
    missing = [r for r in way.refs if r not in nodes]
    if missing:
        return "missing_node", f"area uses unknown node(s) {', '.join(missing[:5])}"
    if len(way.refs) < 2 or way.refs[0] != way.refs[-1]:
        return "unclosed_area", f"area way is not closed ({len(way.refs)} nd refs)"
    if len(set(way.refs)) < 3:
        return "degenerate_area", "area has fewer than 3 distinct vertices"
    return None


def _build_areas(
    ways: list[RawWay],
    nodes: Mapping[str, Node],
    rules: ClassifyRules,
    report: Reporter,
    extra: list[ExtraWay],
    duplicates: dict[str, DuplicateArea],
) -> dict[str, Area]:
    areas: dict[str, Area] = {}
    by_key: dict[tuple[str | None, str], Area] = {}
    by_polygon: dict[tuple[str | None, frozenset[str]], Area] = {}
    for way in ways:
        problem = _polygon_problem(way, nodes)
        if problem is None:
            poly = tuple((nodes[r].x, nodes[r].y) for r in way.refs[:-1])
            area_type, unknown = classify_area(way.tags, rules)
            area = Area(
                id=way.id,
                name=way.tags.get("name"),
                level=way.tags.get("level"),
                area_type=area_type,
                polygon=poly,
                node_ids=way.refs,
                tags=dict(way.tags),
                attrs=dict(way.attrs),
                line=way.line,
            )
            if area.area_m2 < _MIN_AREA_M2:
                problem = ("degenerate_area", "area polygon has zero area")
        if problem is not None:
            report.add(problem[0], way.id, problem[1] + "; area ignored", error=True, line=way.line)
            extra.append(_raw(way))
            continue
        if unknown is not None:
            report.add(
                "unknown_area_type",
                way.id,
                f"osmAG:areaType={unknown!r} is not room/structure/stairs/elevator; "
                f"typed {area_type!r}",
                line=way.line,
                value=unknown,
            )
        if area.level is None:
            report.add("missing_level", way.id, "area has no level tag", line=way.line)
        if "height" not in way.tags:
            report.add("missing_height", way.id, "area has no height tag", line=way.line)
        pkey = (area.level, frozenset(area.node_ids))
        first = by_polygon.get(pkey)
        if first is not None and first.name == area.name:
            # One rule for copies (osmag.md §9): the first is the area; the copy is only kept
            # to be written back, so no lookup can land in it.
            report.add(
                "duplicate_area",
                way.id,
                f"copy of area {first.id} ({first.label!r}, level {area.level}): same name and "
                f"polygon; every lookup uses {first.id}",
                line=way.line,
                value=first.id,
            )
            duplicates[way.id] = DuplicateArea(area, first.id)
            continue
        if first is not None:
            report.add(
                "duplicate_polygon",
                way.id,
                f"same polygon (node set) as area {first.id} ({first.label!r}) on level "
                f"{area.level} under another name; both kept",
                line=way.line,
                value=first.id,
            )
        else:
            by_polygon[pkey] = area
        if area.name is not None:
            key = (area.level, area.name)
            if key in by_key:
                report.add(
                    "duplicate_name",
                    way.id,
                    f"name {area.name!r} already used on level {area.level} by {by_key[key].id}",
                    line=way.line,
                    value=area.name,
                )
            else:
                by_key[key] = area
        areas[way.id] = area
    return areas


def _resolve_parents(areas: dict[str, Area], index: AreaIndex, report: Reporter) -> dict[str, Area]:
    from dataclasses import replace

    parents: dict[str, str] = {}
    for area in areas.values():
        value = area.tags.get("osmAG:parent")
        if value is None or not value.strip():
            continue
        res = index.resolve(
            value,
            level=area.level,
            probes=[Probe(None, area.centroid)],
            prefer_structure=True,
        )
        if res.status != "resolved" or res.area_id is None:
            report.add(
                "dangling_parent" if res.status != "ambiguous" else "ambiguous_reference",
                area.id,
                f"osmAG:parent={value!r} "
                + (
                    f"matches several areas ({', '.join(res.candidates)})"
                    if res.status == "ambiguous"
                    else "is not an area"
                )
                + "; no parent",
                line=area.line,
                value=value,
            )
            continue
        pid = res.area_id
        if areas[pid].area_type != "structure":
            # The -177909 quirk (osmag.md §9): the value is a room's id, but also the *name* of
            # a structure; the structure is what the author meant.
            named = [a for a in index.by_name.get(value.strip(), ()) if a.area_type == "structure"]
            if named:
                report.add(
                    "parent_not_structure",
                    area.id,
                    f"osmAG:parent={value!r} is the id of {areas[pid].area_type} "
                    f"{areas[pid].label!r} but the name of structure {named[0].id}; "
                    f"using the structure",
                    line=area.line,
                    value=value,
                )
                pid = named[0].id
            else:
                report.add(
                    "parent_not_structure",
                    area.id,
                    f"parent {pid} ({areas[pid].label!r}) is a {areas[pid].area_type}, "
                    f"not a structure",
                    line=area.line,
                    value=value,
                )
        if pid == area.id:
            report.add("parent_cycle", area.id, "area is its own parent; ignored", line=area.line)
            continue
        parents[area.id] = pid
    _break_cycles(parents, areas, report)
    return {aid: replace(a, parent=parents.get(aid)) for aid, a in areas.items()}


def _break_cycles(parents: dict[str, str], areas: Mapping[str, Area], report: Reporter) -> None:
    for start in list(parents):
        seen: list[str] = []
        cur: str | None = start
        while cur is not None and cur in parents and cur not in seen:
            seen.append(cur)
            cur = parents[cur]
        if cur is not None and cur in seen:
            report.add(
                "parent_cycle",
                cur,
                f"osmAG:parent links form a cycle ({' -> '.join([*seen, cur])}); link cut",
                line=areas[cur].line,
            )
            del parents[cur]


def _report_isolated(
    areas: Mapping[str, Area], passages: Mapping[str, Passage], report: Reporter
) -> None:
    touched = {a for p in passages.values() for a in p.areas}
    for a in areas.values():
        if a.area_type != "structure" and a.id not in touched:
            report.add(
                "isolated_area",
                a.id,
                f"{a.area_type} {a.label!r} has no usable passage",
                line=a.line,
            )
