"""Resolve ``osmAG:from``/``osmAG:to``/``osmAG:parent`` values to areas (osmag.md §5).

Both reference styles go through the same five steps: (1) the value is an area's way id;
(2) it is the name of exactly one area; (3) keep the candidates on the referencing element's
level; (4) keep those whose polygon holds the given points, and treat identical polygons (same node
set) as one, keeping the first; (5) otherwise the reference is unresolved.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from haltnav_agent.osmag.classify import DEFAULT_RULES, ClassifyRules
from haltnav_agent.osmag.model import Area, Point

__all__ = ["AreaIndex", "Probe", "Resolution"]

_EDGE_TOL_M = 1e-3


@dataclass(frozen=True)
class Probe:
    """A point the reference must lie in: a node id (matched as a vertex) and its position."""

    node_id: str | None
    xy: Point


@dataclass(frozen=True)
class Resolution:
    """The outcome of resolving one reference value.

    Attributes:
        status: ``resolved``; ``placeholder`` (a stand-in such as ``out1``); ``dangling`` (no
            area has that id or name); ``ambiguous`` (several candidates remain).
        area_id: The resolved area, when ``status == "resolved"``.
        step: The resolver step (1-4) that settled it; 0 when unresolved.
        by: ``"id"`` or ``"name"``: how the value matched.
        candidates: Candidate area ids that remained when it failed as ambiguous.
    """

    status: Literal["resolved", "placeholder", "dangling", "ambiguous"]
    area_id: str | None = None
    step: int = 0
    by: Literal["id", "name", ""] = ""
    candidates: tuple[str, ...] = ()


def _on_segment(p: Point, a: Point, b: Point, tol: float) -> bool:
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    seg2 = dx * dx + dy * dy
    t = 0.0 if seg2 == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / seg2))
    cx, cy = ax + t * dx, ay + t * dy
    return (px - cx) ** 2 + (py - cy) ** 2 <= tol * tol


def holds(area: Area, probe: Probe) -> bool:
    """True if the probe's node is a vertex of the area, or its point is inside or on an edge."""
    if probe.node_id is not None and probe.node_id in area.node_ids:
        return True
    x, y = probe.xy
    if area.contains(x, y):
        return True
    pts = area.polygon
    return any(
        _on_segment(probe.xy, pts[i], pts[(i + 1) % len(pts)], _EDGE_TOL_M) for i in range(len(pts))
    )


class AreaIndex:
    """Areas by id and by name, for reference resolution."""

    def __init__(
        self,
        areas: Iterable[Area],
        rules: ClassifyRules = DEFAULT_RULES,
        *,
        aliases: Mapping[str, Area] | None = None,
    ) -> None:
        """Index ``areas`` (in file order).

        Args:
            areas: The areas references may resolve to.
            rules: Placeholder patterns.
            aliases: Other ids that stand for one of ``areas`` (a duplicate copy's id).
        """
        self.by_id: dict[str, Area] = {}
        self.by_name: dict[str, list[Area]] = {}
        for a in areas:
            self.by_id[a.id] = a
            if a.name is not None:
                self.by_name.setdefault(a.name, []).append(a)
        for alias, a in (aliases or {}).items():
            self.by_id.setdefault(alias, a)
        self.rules = rules

    def resolve(
        self,
        value: str,
        *,
        level: str | None,
        probes: Sequence[Probe] = (),
        prefer_structure: bool = False,
    ) -> Resolution:
        """Resolve ``value`` seen on an element at ``level`` (see the module docstring).

        Args:
            value: The tag value (a way id or an area name).
            level: The level to prefer where a name repeats.
            probes: Points that the right area must hold (passage nodes, a child's centroid).
            prefer_structure: For parents: among tied candidates, keep structures.
        """
        value = value.strip()
        if value in self.by_id:
            return Resolution("resolved", self.by_id[value].id, 1, "id")
        cands = list(self.by_name.get(value, ()))
        if not cands:
            if self.rules.placeholder_ref.match(value):
                return Resolution("placeholder")
            return Resolution("dangling")
        if len(cands) == 1:
            return Resolution("resolved", cands[0].id, 2, "name")
        on_level = [a for a in cands if a.level == level] if level is not None else []
        if len(on_level) == 1:
            return Resolution("resolved", on_level[0].id, 3, "name")
        pool = on_level or cands
        if prefer_structure:
            structures = [a for a in pool if a.area_type == "structure"]
            if len(structures) == 1:
                return Resolution("resolved", structures[0].id, 4, "name")
            pool = structures or pool
        if probes:
            holding = [a for a in pool if all(holds(a, p) for p in probes)]
            pool = holding or pool
        if len(pool) == 1:
            return Resolution("resolved", pool[0].id, 4, "name")
        first = pool[0]
        if all(
            frozenset(a.node_ids) == frozenset(first.node_ids) and a.level == first.level
            for a in pool[1:]
        ):
            return Resolution("resolved", first.id, 4, "name")
        return Resolution("ambiguous", candidates=tuple(a.id for a in pool))
