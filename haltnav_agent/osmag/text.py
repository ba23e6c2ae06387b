"""Compact text rendering of an osmAG neighbourhood for LLM prompts.

The rendering keeps what a dispatcher needs to choose the next door (area names, types, levels,
objects, passage ids, their state and costs) and drops what it does not (node coordinates, XML
syntax, JOSM attributes), which makes it far smaller than the raw XML of the same areas.
"""

from __future__ import annotations

import re
import time
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from haltnav_agent.osmag.model import Area, OsmAGMap

if TYPE_CHECKING:
    from haltnav_agent.types import Entry, Evidence

__all__ = ["SubgraphView", "area_kind", "neighbourhood", "render_subgraph"]

_CORRIDOR = re.compile(r"(^|[-_ ])(cor|corridor|hall|hallway)([-_ \d]|$)", re.IGNORECASE)


def area_kind(area: Area) -> str:
    """A human word for the area: corridor, room, stairs, elevator or structure."""
    if area.area_type != "room":
        return area.area_type
    if _CORRIDOR.search(area.name or ""):
        return "corridor"
    return "room"


def neighbourhood(m: OsmAGMap, center: str, hops: int) -> list[str]:
    """Area ids within ``hops`` passages of ``center``, nearest first (breadth-first)."""
    order = [center]
    seen = {center}
    frontier = [center]
    for _ in range(max(hops, 0)):
        nxt: list[str] = []
        for a in frontier:
            for b in m.neighbours(a):
                if b not in seen and b in m.areas:
                    seen.add(b)
                    order.append(b)
                    nxt.append(b)
        frontier = nxt
    return order


@dataclass(frozen=True)
class SubgraphView:
    """A rendered neighbourhood.

    Attributes:
        text: The compact text for the prompt.
        center: The area the neighbourhood is centred on.
        area_ids: Areas included, nearest first.
        passage_ids: Passages between included areas.
    """

    text: str
    center: str
    area_ids: tuple[str, ...]
    passage_ids: tuple[str, ...]


def _label(m: OsmAGMap, area_id: str, unique: Mapping[str, int]) -> str:
    a = m.areas[area_id]
    if a.name and unique.get(a.name, 0) == 1:
        return a.name
    return f"{a.label}#{a.id}"


def _marked(flag: str, ev: Evidence | None, verb: str, now: float) -> str:
    """``CLOSED (closed 12 min ago, visual halt)``; ``CLOSED?`` once the entry has expired."""
    if ev is None or ev.source == "map":
        return flag
    return f"{flag}{'?' if ev.uncertain(now) else ''} ({ev.describe(verb, now)})"


class _Held:
    """The entries a neighbourhood shows, by what they are about."""

    def __init__(self, entries: Sequence[Entry]) -> None:
        def of(kind: str) -> dict[str, Evidence]:
            return {e.target: e.evidence for e in entries if e.kind == kind}

        self.closed, self.areas = of("passage_closed"), of("area_blocked")
        self.pairs = {tuple(k.split("|")): v for k, v in of("pair_blocked").items()}
        self.objects = of("object_seen")


def _belief_lines(
    m: OsmAGMap, belief: _Held, inside: set[str], names: Mapping[str, int], now: float
) -> list[str]:
    out: list[str] = []
    pairs = sorted(k for k in belief.pairs if k[0] in inside)
    if pairs:
        out.append("blocked pairs: area: passage~passage (why)")
        for k in pairs:
            ev = belief.pairs[k]
            mark = "?" if ev.uncertain(now) else ""
            out.append(
                f"- {_label(m, k[0], names)}: {k[1]}~{k[2]}{mark} ({ev.describe('blocked', now)})"
            )
    seen = sorted(t for t in belief.objects if t.split("|", 1)[0] in inside)
    if seen:
        out.append("objects seen: name area (x, y) (when)")
        for target in seen:
            aid, name = target.split("|", 1)
            ev = belief.objects[target]
            x, y, _lv = ev.where or (0.0, 0.0, 0)
            out.append(
                f"- {name} {_label(m, aid, names)} ({x:.1f}, {y:.1f}) ({ev.describe('seen', now)})"
            )
    return out


def render_subgraph(
    m: OsmAGMap,
    center: str,
    hops: int = 2,
    *,
    robot_area: str | None = None,
    closed_passages: Collection[str] = (),
    blocked_areas: Collection[str] = (),
    passage_costs: Mapping[str, float] | None = None,
    goal_area: str | None = None,
    belief: Sequence[Entry] | None = None,
    now: float | None = None,
) -> SubgraphView:
    """Render the areas within ``hops`` of ``center`` and the passages between them.

    Args:
        m: The map.
        center: Area id to centre on.
        hops: Passage hops to include.
        robot_area: Marks the robot's area.
        closed_passages: Passages the belief holds closed.
        blocked_areas: Areas the belief holds blocked.
        passage_costs: Route cost in metres from the robot to each passage, where known.
        goal_area: Marks the goal area.
        belief: The belief's entries: closed passages and blocked areas are marked with their age
            and source ("closed 12 min ago, visual halt"), an expired one with ``?``, and its
            blocked pairs and objects seen inside the neighbourhood are listed.
        now: The time ages are counted to (default: now).
    """
    t = time.time() if now is None else now
    b = _Held(belief or ())
    closed_passages = set(closed_passages) | set(b.closed)
    blocked_areas = set(blocked_areas) | set(b.areas)
    ids = neighbourhood(m, center, hops)
    inside = set(ids)
    names: dict[str, int] = {}
    for aid in ids:
        nm = m.areas[aid].name
        if nm:
            names[nm] = names.get(nm, 0) + 1
    # Names that repeat elsewhere in the map (stairs on every floor) also need the id.
    for a in m.areas.values():
        if a.name in names and a.id not in inside:
            names[a.name] += 1

    lines = [f"osmAG around {_label(m, center, names)} ({hops} hops)"]
    lines.append("areas: name kind level [objects] flags")
    for aid in ids:
        a = m.areas[aid]
        flags = []
        if aid == robot_area:
            flags.append("ROBOT")
        if aid == goal_area:
            flags.append("GOAL")
        if aid in blocked_areas:
            flags.append(_marked("BLOCKED", b.areas.get(aid), "blocked", t))
        objs = f" [{', '.join(a.objects)}]" if a.objects else ""
        flag = f" {' '.join(flags)}" if flags else ""
        lines.append(f"- {_label(m, aid, names)} {area_kind(a)} L{a.level}{objs}{flag}")

    pids: list[str] = []
    lines.append("passages: id: area<->area width state [cost from robot]")
    for p in m.passages.values():
        pa, pb = p.areas
        if pa not in inside or pb not in inside:
            continue
        pids.append(p.id)
        state = "CLOSED" if (p.id in closed_passages or p.closed) else "open"
        if p.id in b.closed:
            state = _marked("CLOSED", b.closed[p.id], "closed", t)
        cost = ""
        if passage_costs is not None and p.id in passage_costs:
            c = passage_costs[p.id]
            cost = f" {c:.0f}m" if c != float("inf") else " unreachable"
        la, lb = _label(m, pa, names), _label(m, pb, names)
        lines.append(f"- {p.id}: {la}<->{lb} {p.width:.1f}m {state}{cost}")
    lines += _belief_lines(m, b, inside, names, t)
    return SubgraphView(
        text="\n".join(lines), center=center, area_ids=tuple(ids), passage_ids=tuple(pids)
    )
