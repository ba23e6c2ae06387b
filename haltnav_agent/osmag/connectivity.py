"""How a map hangs together: passage-graph components, links between levels, stair/lift shafts.

Real files are rarely one graph (osmag.md §12): a wing can touch the main corridor along an edge
with no passage, and floors are often joined by nothing but the same-named stairs and elevator
areas drawn on each level. This module reports that, finds the stairs and elevators that look like
one shaft over several levels, and builds the vertical passages the draft standard prescribes for
them (osmag.md §7) so that :func:`with_vertical_links` gives a map whose floors are joined.

A *shaft* is a set of stairs (or elevator) areas on different levels whose names match once a
level token is dropped (``E1-ST-09`` on F1 and F2, or ``E1-F1-ST-01`` above ``E1-F2-ST-01``) and
whose footprints overlap in x/y. Links are proposed only between areas of a shaft on adjacent
levels of the map: a shaft with no area on a level in between is reported, not bridged.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import shapely
from shapely.geometry import Polygon
from shapely.ops import polylabel

from haltnav_agent.osmag.model import Area, Node, OsmAGMap, Passage, Point, level_sort_key
from haltnav_agent.osmag.projection import LocalProjection
from haltnav_agent.osmag.resolve import AreaIndex, Probe

__all__ = [
    "INFERRED_KEY",
    "VERTICAL_LINK",
    "Component",
    "ConnectivityReport",
    "LevelJoin",
    "LinkSuggestion",
    "Shaft",
    "analyse_connectivity",
    "shaft_key",
    "with_vertical_links",
]

INFERRED_KEY = "haltnav:inferred"
VERTICAL_LINK = "vertical_link"

DEFAULT_MIN_OVERLAP = 0.5

# Tokens that name a floor: F2, L3, B1, 2F, level2, floor2 (after splitting on - _ . / space).
_LEVEL_TOKEN = re.compile(r"^(?:[flb]\d+|\d+[fl]|(?:level|floor|lvl|etage)\d+)$")
_SPLIT = re.compile(r"[\s_\-./]+")
_POLYLABEL_TOL_M = 0.05


def shaft_key(name: str) -> str:
    """A stair or elevator name with its level tokens removed, case-folded.

    ``E1-ST-09`` and ``e1 st 09`` give ``e1-st-09``; ``E1-F1-ST-01`` and ``E1-F2-ST-01`` both give
    ``e1-st-01``. A name that is nothing but level tokens gives ``""`` (it matches nothing).
    """
    tokens = [t for t in _SPLIT.split(name.casefold().strip()) if t]
    return "-".join(t for t in tokens if not _LEVEL_TOKEN.match(t))


@dataclass(frozen=True)
class Component:
    """One connected piece of the passage graph.

    Attributes:
        areas: Its area ids, in file order.
        levels: The levels its areas are on.
    """

    areas: tuple[str, ...]
    levels: tuple[str, ...]

    @property
    def size(self) -> int:
        """Number of areas."""
        return len(self.areas)


@dataclass(frozen=True)
class LevelJoin:
    """Passages that join an area on one level to an area on another.

    Attributes:
        levels: The two levels, lower first.
        passages: The passage ids.
    """

    levels: tuple[str, str]
    passages: tuple[str, ...]


@dataclass(frozen=True)
class Shaft:
    """Stairs or elevator areas on several levels that look like one shaft.

    Attributes:
        kind: ``stairs`` or ``elevator``.
        name: The shared name (names joined with `` / `` where they differ).
        areas: The area ids, lowest level first.
        levels: The levels it has an area on, lowest first.
        linked: Adjacent level pairs whose areas a passage already joins.
        gaps: Map levels between its lowest and highest where it has no area.
    """

    kind: Literal["stairs", "elevator"]
    name: str
    areas: tuple[str, ...]
    levels: tuple[str, ...]
    linked: tuple[tuple[str, str], ...] = ()
    gaps: tuple[str, ...] = ()


@dataclass(frozen=True)
class LinkSuggestion:
    """A vertical passage to add between two areas of a shaft on adjacent levels.

    Attributes:
        shaft: The shaft's name.
        lower: The area on the lower level.
        upper: The area on the upper level.
        levels: ``(lower level, upper level)``.
        point: Where both nodes go: the point of the two footprints' overlap furthest from its
            edges.
        overlap: The overlap's area over the smaller footprint's (0-1).
        dead_ends: Ends with no other passage on their own floor: the link reaches nothing
            there until that area gets a door.
    """

    shaft: str
    lower: str
    upper: str
    levels: tuple[str, str]
    point: Point
    overlap: float
    dead_ends: tuple[str, ...] = ()


@dataclass(frozen=True)
class ConnectivityReport:
    """Components, level links and shafts of one map.

    Attributes:
        status: ``connected`` (one component and every level linked) or ``split``.
        components: The passage graph's components, largest first. Its nodes are the leaf areas
            (structures only where a passage enters them); every passage is an edge, closed ones
            included (a closed door still joins the building).
        cut_off: Areas outside the largest component.
        isolated: Areas without any passage.
        level_joins: The level pairs some passage joins.
        level_groups: Levels that reach each other through those passages.
        unlinked_levels: Levels no passage joins to another level (maps with several levels).
        shafts: Stairs and elevators that look like one shaft on several levels.
        suggestions: The vertical links the shafts lack.
        sizes_with_links: Component sizes once the suggested links are added.
    """

    status: Literal["connected", "split"]
    components: tuple[Component, ...]
    cut_off: tuple[str, ...]
    isolated: tuple[str, ...]
    level_joins: tuple[LevelJoin, ...]
    level_groups: tuple[tuple[str, ...], ...]
    unlinked_levels: tuple[str, ...]
    shafts: tuple[Shaft, ...]
    suggestions: tuple[LinkSuggestion, ...]
    sizes_with_links: tuple[int, ...]

    def to_json(self, m: OsmAGMap) -> dict[str, Any]:
        """A JSON-ready form; areas are given as ``{id, name, level}``."""

        def ref(aid: str) -> dict[str, Any]:
            a = m.areas[aid]
            return {"id": a.id, "name": a.name, "level": a.level}

        return {
            "status": self.status,
            "components": len(self.components),
            "sizes": [c.size for c in self.components],
            "pieces": [
                {
                    "size": c.size,
                    "levels": list(c.levels),
                    "areas": [ref(a) for a in c.areas] if i else None,
                }
                for i, c in enumerate(self.components)
            ],
            "cut_off": [ref(a) for a in self.cut_off],
            "isolated": [ref(a) for a in self.isolated],
            "level_joins": [
                {"levels": list(j.levels), "passages": list(j.passages)} for j in self.level_joins
            ],
            "level_groups": [list(g) for g in self.level_groups],
            "unlinked_levels": list(self.unlinked_levels),
            "shafts": [
                {
                    "kind": s.kind,
                    "name": s.name,
                    "areas": [ref(a) for a in s.areas],
                    "levels": list(s.levels),
                    "linked": [list(p) for p in s.linked],
                    "gaps": list(s.gaps),
                }
                for s in self.shafts
            ],
            "suggested_links": [
                {
                    "shaft": g.shaft,
                    "lower": ref(g.lower),
                    "upper": ref(g.upper),
                    "levels": list(g.levels),
                    "point": [round(g.point[0], 3), round(g.point[1], 3)],
                    "overlap": round(g.overlap, 3),
                    "dead_ends": list(g.dead_ends),
                }
                for g in self.suggestions
            ],
            "sizes_with_links": list(self.sizes_with_links),
        }


# ---- components ------------------------------------------------------------------------------


class _Union:
    def __init__(self, items: Iterable[str]) -> None:
        self.up = {i: i for i in items}

    def find(self, x: str) -> str:
        while self.up[x] != x:
            self.up[x] = self.up[self.up[x]]
            x = self.up[x]
        return x

    def join(self, a: str, b: str) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.up[rb] = ra

    def groups(self) -> list[list[str]]:
        out: dict[str, list[str]] = {}
        for x in self.up:  # insertion (file) order within each group
            out.setdefault(self.find(x), []).append(x)
        return list(out.values())


def _graph_nodes(m: OsmAGMap) -> list[str]:
    # Leaf structures are outlines unless a passage enters one (osmag.md §6); a passage into
    # a non-leaf area still makes that area a place.
    touched = {a for p in m.passages.values() for a in p.areas}
    leaves = set(m.leaf_ids)
    return [
        aid
        for aid in m.areas
        if (aid in leaves and m.areas[aid].area_type != "structure") or aid in touched
    ]


def _components(m: OsmAGMap, extra_edges: Sequence[tuple[str, str]] = ()) -> list[Component]:
    uf = _Union(_graph_nodes(m))
    for p in m.passages.values():
        a, b = p.areas
        if a in uf.up and b in uf.up:
            uf.join(a, b)
    for a, b in extra_edges:
        uf.join(a, b)
    comps = []
    for g in uf.groups():
        levels = {lv for a in g if (lv := m.areas[a].level) is not None}
        comps.append(Component(tuple(g), tuple(sorted(levels, key=level_sort_key))))
    order = {a: i for i, a in enumerate(m.areas)}
    comps.sort(key=lambda c: (-c.size, order.get(c.areas[0], 0)))
    return comps


# ---- levels ----------------------------------------------------------------------------------


def _level_pair(a: str, b: str) -> tuple[str, str]:
    lo, hi = sorted((a, b), key=level_sort_key)
    return (lo, hi)


def _level_joins(m: OsmAGMap) -> list[LevelJoin]:
    joins: dict[tuple[str, str], list[str]] = {}
    for p in m.passages.values():
        la, lb = (m.areas[a].level for a in p.areas)
        if la is not None and lb is not None and la != lb:
            joins.setdefault(_level_pair(la, lb), []).append(p.id)
    keys = sorted(joins, key=lambda k: (level_sort_key(k[0]), level_sort_key(k[1])))
    return [LevelJoin(k, tuple(joins[k])) for k in keys]


# ---- shafts ----------------------------------------------------------------------------------


def _footprint(a: Area) -> shapely.Geometry:
    poly = Polygon(a.polygon)
    return poly if poly.is_valid else shapely.make_valid(poly)


def _overlap(fa: shapely.Geometry, fb: shapely.Geometry) -> tuple[float, shapely.Geometry | None]:
    smaller = min(fa.area, fb.area)
    if smaller <= 0.0 or not fa.intersects(fb):
        return 0.0, None
    inter = fa.intersection(fb)
    return float(inter.area / smaller), inter


def _inner_point(inter: shapely.Geometry) -> Point:
    polys = [g for g in getattr(inter, "geoms", [inter]) if isinstance(g, Polygon)]
    if not polys:
        c = inter.representative_point()
        return (float(c.x), float(c.y))
    biggest = max(polys, key=lambda g: g.area)
    p = polylabel(biggest, tolerance=_POLYLABEL_TOL_M)
    return (float(p.x), float(p.y))


@dataclass(frozen=True)
class _Pair:
    a: str
    b: str
    overlap: float
    inter: Any


def _shafts(
    m: OsmAGMap, min_overlap: float
) -> tuple[list[Shaft], list[LinkSuggestion], list[tuple[str, str]]]:
    groups: dict[tuple[str, str], list[Area]] = {}
    for aid in m.leaf_ids:
        a = m.areas[aid]
        if not a.is_vertical or a.name is None or a.level is None:
            continue
        key = shaft_key(a.name)
        if key:
            groups.setdefault((a.area_type, key), []).append(a)
    level_rank = {lv: i for i, lv in enumerate(m.levels)}
    shafts: list[Shaft] = []
    suggestions: list[LinkSuggestion] = []
    edges: list[tuple[str, str]] = []
    for (kind, _key), members in groups.items():
        if len({a.level for a in members}) < 2:
            continue
        feet = {a.id: _footprint(a) for a in members}
        pairs: list[_Pair] = []
        uf = _Union(a.id for a in members)
        for i, a in enumerate(members):
            for b in members[i + 1 :]:
                if a.level == b.level:
                    continue
                ov, inter = _overlap(feet[a.id], feet[b.id])
                if inter is not None and ov >= min_overlap:
                    lo, hi = (a, b) if level_sort_key(a.level) < level_sort_key(b.level) else (b, a)
                    pairs.append(_Pair(lo.id, hi.id, ov, inter))
                    uf.join(a.id, b.id)
        for group in uf.groups():
            if len(group) < 2:
                continue
            shaft, found = _one_shaft(m, kind, group, pairs, level_rank)
            shafts.append(shaft)
            suggestions += found
            edges += [(g.lower, g.upper) for g in found]
    return shafts, suggestions, edges


def _one_shaft(
    m: OsmAGMap,
    kind: str,
    group: list[str],
    pairs: list[_Pair],
    level_rank: Mapping[str, int],
) -> tuple[Shaft, list[LinkSuggestion]]:
    members = set(group)
    areas = sorted(group, key=lambda a: level_sort_key(m.areas[a].level))
    levels = sorted({str(m.areas[a].level) for a in group}, key=level_sort_key)
    names = list(dict.fromkeys(str(m.areas[a].name) for a in areas))
    name = " / ".join(names)
    inside = {
        p.id
        for a in members
        for p in m.passages_of(a)
        if p.areas[0] in members and p.areas[1] in members
    }
    joined = {frozenset(m.passage(pid).areas) for pid in inside}
    ranks = [level_rank[lv] for lv in levels]
    gaps = tuple(
        m.levels[r] for r in range(min(ranks), max(ranks) + 1) if m.levels[r] not in levels
    )
    linked: list[tuple[str, str]] = []
    found: list[LinkSuggestion] = []
    for lo, hi in zip(levels, levels[1:], strict=False):
        if level_rank[hi] != level_rank[lo] + 1:
            continue  # a gap in the shaft: reported, not bridged
        on_pair = [
            p
            for p in pairs
            if p.a in members and m.areas[p.a].level == lo and m.areas[p.b].level == hi
        ]
        if any({m.areas[x].level for x in pair} == {lo, hi} for pair in joined):
            linked.append((lo, hi))
            continue
        if not on_pair:
            continue
        best = max(on_pair, key=lambda p: p.overlap)
        dead = tuple(
            x for x in (best.a, best.b) if not any(p.id not in inside for p in m.passages_of(x))
        )
        found.append(
            LinkSuggestion(
                name, best.a, best.b, (lo, hi), _inner_point(best.inter), best.overlap, dead
            )
        )
    shaft = Shaft(
        "elevator" if kind == "elevator" else "stairs",
        name,
        tuple(areas),
        tuple(levels),
        tuple(linked),
        gaps,
    )
    return shaft, found


# ---- the report ------------------------------------------------------------------------------


def analyse_connectivity(
    m: OsmAGMap, *, min_overlap: float = DEFAULT_MIN_OVERLAP
) -> ConnectivityReport:
    """Components, level links and shafts of ``m``, and the vertical links its shafts lack.

    Args:
        m: The map.
        min_overlap: How much two footprints must overlap (over the smaller one's area) to be
            one shaft.
    """
    comps = _components(m)
    cut_off = tuple(a for c in comps[1:] for a in c.areas)
    touched = {a for p in m.passages.values() for a in p.areas}
    isolated = tuple(a for c in comps if c.size == 1 for a in c.areas if a not in touched)
    joins = _level_joins(m)
    uf = _Union(m.levels)
    for j in joins:
        uf.join(*j.levels)
    groups = tuple(tuple(sorted(g, key=level_sort_key)) for g in uf.groups())
    linked_levels = {lv for j in joins for lv in j.levels}
    unlinked = tuple(lv for lv in m.levels if lv not in linked_levels) if len(m.levels) > 1 else ()
    shafts, suggestions, edges = _shafts(m, min_overlap)
    after = tuple(c.size for c in _components(m, edges)) if edges else tuple(c.size for c in comps)
    status: Literal["connected", "split"] = (
        "connected" if len(comps) <= 1 and not unlinked and len(groups) <= 1 else "split"
    )
    return ConnectivityReport(
        status=status,
        components=tuple(comps),
        cut_off=cut_off,
        isolated=isolated,
        level_joins=tuple(joins),
        level_groups=groups,
        unlinked_levels=unlinked,
        shafts=tuple(shafts),
        suggestions=tuple(suggestions),
        sizes_with_links=after,
    )


# ---- writing the links -----------------------------------------------------------------------


def _numeric_ids(m: OsmAGMap) -> Iterable[int]:
    ids: list[str] = [*m.nodes, *m.areas, *m.passages, *m.duplicates]
    ids += [w[0] for w in m.extra_ways]
    ids += [r for w in m.extra_ways for r in w[1]]
    for i in ids:
        try:
            yield int(i)
        except ValueError:
            continue


def _reference(m: OsmAGMap, index: AreaIndex, area: Area, level: str, at: Point) -> str:
    """The area's name where the file uses names and the name finds it again, else its id."""
    if m.reference_style != "semantic" or area.name is None:
        return area.id
    res = index.resolve(area.name, level=level, probes=[Probe(None, at)])
    return area.name if res.status == "resolved" and res.area_id == area.id else area.id


def with_vertical_links(m: OsmAGMap, suggestions: Sequence[LinkSuggestion]) -> OsmAGMap:
    """``m`` plus one standard vertical passage per suggestion (osmag.md §7).

    Each link gets two new nodes at the suggestion's point, one tagged with each floor's
    ``level``, and a passage whose ``level`` (and ``height``, where the upper area has one) is
    the upper floor's. References are names in a semantic file (one shared name gives the
    standard ``osmAG:from = osmAG:to`` form) and way ids otherwise. Every new element carries
    ``haltnav:inferred=vertical_link``; new ids are negative and below every id in the file.
    """
    if not suggestions:
        return m
    next_id = min([0, *_numeric_ids(m)]) - 1
    proj = LocalProjection(*m.origin)
    index = AreaIndex(
        m.areas.values(), aliases={d: m.areas[x.kept] for d, x in m.duplicates.items()}
    )
    nodes = dict(m.nodes)
    passages = dict(m.passages)
    jos = {"action": "modify", "visible": "true"}
    for s in suggestions:
        lower, upper = m.areas[s.lower], m.areas[s.upper]
        x, y = s.point
        lat, lon = proj.to_wgs84(x, y)
        ends: list[Node] = []
        for area in (lower, upper):
            nid = str(next_id)
            next_id -= 1
            tags = {"level": str(area.level), INFERRED_KEY: VERTICAL_LINK}
            ends.append(Node(nid, x, y, lat, lon, tags, dict(jos)))
        for n in ends:
            nodes[n.id] = n
        src = _reference(m, index, lower, s.levels[0], s.point)
        dst = _reference(m, index, upper, s.levels[1], s.point)
        tags = {
            "osmAG:type": "passage",
            "osmAG:from": src,
            "osmAG:to": dst,
            "level": s.levels[1],
            INFERRED_KEY: VERTICAL_LINK,
        }
        if "height" in upper.tags:
            tags["height"] = upper.tags["height"]
        pid = str(next_id)
        next_id -= 1
        passages[pid] = Passage(
            id=pid,
            areas=(lower.id, upper.id),
            node_ids=(ends[0].id, ends[1].id),
            segment=((x, y), (x, y)),
            level=s.levels[1],
            tags=tags,
            attrs=dict(jos),
            vertical=True,
        )
    return replace(m, nodes=nodes, passages=passages)
