"""Turning a search result into a :class:`Route`, and explaining why there is none."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from haltnav_agent.osmag.model import OsmAGMap, Point
from haltnav_agent.planning.attach import Attachment
from haltnav_agent.planning.belief import BeliefState
from haltnav_agent.planning.costs import PairPath, passage_level_in, quantise_cost
from haltnav_agent.planning.graph import PassageGraph
from haltnav_agent.planning.place import Place
from haltnav_agent.planning.route import Leg, Route, RoutePoint
from haltnav_agent.planning.search import End, SearchResult

__all__ = ["PlannerView", "assemble_route", "describe_no_route"]


class PlannerView(Protocol):
    """What assembly reads from the planner; structural, so the planner's module may import this."""

    @property
    def map(self) -> OsmAGMap:
        """The map."""
        ...

    @property
    def graph(self) -> PassageGraph:
        """The passage graph."""
        ...

    @property
    def belief(self) -> BeliefState:
        """The current belief."""
        ...

    def attachment(
        self, area_id: str, point: tuple[float, float], level: str | None = None
    ) -> Attachment:
        """The attachment of a point to its area's passages."""
        ...


def _leg(
    pl: PlannerView,
    area_index: int,
    entry: int | None,
    exit_: int | None,
    path: PairPath,
    start_level: str | None = None,
    end_level: str | None = None,
) -> Leg:
    g = pl.graph
    aid = g.aids[area_index]
    level = pl.map.areas[aid].level

    def plevel(i: int | None, fallback: str | None) -> str | None:
        if i is None:
            return fallback if fallback is not None else level
        return passage_level_in(pl.map, pl.map.passages[g.pids[i]], pl.map.areas[aid])

    pts: list[Point] = list(path.polyline)
    first, last = plevel(entry, start_level), plevel(exit_, end_level)
    poly: list[RoutePoint] = [(x, y, level) for x, y in pts]
    poly[0] = (pts[0][0], pts[0][1], first)
    poly[-1] = (pts[-1][0], pts[-1][1], last)
    return Leg(
        aid,
        None if entry is None else g.pids[entry],
        None if exit_ is None else g.pids[exit_],
        path.cost_m,
        tuple(poly),
        path.fallback,
    )


def assemble_route(
    pl: PlannerView,
    sp: Place,
    gp: Place,
    starts: Sequence[End],
    goals: Sequence[End],
    res: SearchResult,
) -> Route:
    """Build the :class:`Route` for a successful search."""
    g = pl.graph
    se, ge = starts[res.start], goals[res.goal]
    s_att = pl.attachment(g.aids[se.area], se.point, sp.level)
    g_att = pl.attachment(g.aids[ge.area], ge.point, gp.level)
    legs: list[Leg] = []
    if res.last == "direct":
        legs.append(_leg(pl, se.area, None, None, s_att.path_to(ge.point), sp.level, gp.level))
    else:
        chain = res.states
        first = g.state_pass[chain[0]]
        legs.append(_leg(pl, se.area, None, first, s_att.links[g.pids[first]], sp.level))
        for a, b in zip(chain, chain[1:], strict=False):
            area, p, q = g.state_area[a], g.state_pass[a], g.state_pass[b]
            legs.append(_leg(pl, area, p, q, g.pair_path(area, p, q)))
        last = chain[-1]
        area, p = g.state_area[last], g.state_pass[last]
        if res.last == "via":
            q = res.via_passage
            legs.append(_leg(pl, area, p, q, g.pair_path(area, p, q)))
            area, p = ge.area, q
        link = g_att.links[g.pids[p]].reversed()
        legs.append(_leg(pl, area, p, None, link, None, gp.level))
    poly: list[RoutePoint] = []
    for leg in legs:
        for pt in leg.polyline:
            if not poly or poly[-1] != pt:
                poly.append(pt)
    return Route(
        status="ok",
        start=sp,
        goal=gp,
        areas=tuple(leg.area for leg in legs),
        passages=tuple(leg.exit_passage for leg in legs if leg.exit_passage is not None),
        cost_m=quantise_cost(sum(leg.cost_m for leg in legs)),
        polyline=tuple(poly),
        legs=tuple(legs),
        fallback_edges=sum(leg.fallback for leg in legs),
    )


def describe_no_route(
    pl: PlannerView, sp: Place, gp: Place, res: SearchResult, open_ok: bool
) -> str:
    """Say what cuts the start off from the goal.

    Args:
        pl: The planner.
        sp: The start place.
        gp: The goal place.
        res: The failed search under the current belief.
        open_ok: Whether a route exists with every passage open and nothing blocked.
    """
    g, m, b = pl.graph, pl.map, pl.belief
    reached = res.reached_areas
    n = len(reached)
    head = f"no route from {sp.text!r} to {gp.text!r}: "
    if not open_ok:
        return (
            head + "the goal is in another component of the map (no passages connect them even "
            f"with every door open); {n} area(s) are reachable from the start"
        )
    frontier = []
    for pid in b.closed:
        i = g.pindex.get(pid)
        if i is None:
            continue
        sides = {g.state_area[2 * i], g.state_area[2 * i + 1]}
        if sides & reached:
            frontier.append(pid)
    parts = []
    if frontier:
        shown = ", ".join(
            f"{pid} ({' <-> '.join(m.areas[a].label for a in m.passages[pid].areas)})"
            for pid in frontier[:8]
        )
        more = f" and {len(frontier) - 8} more" if len(frontier) > 8 else ""
        parts.append(f"closed passages at the edge of the reachable region: {shown}{more}")
    if b.blocked_areas:
        parts.append(
            "blocked areas: " + ", ".join(m.areas[a].label for a in list(b.blocked_areas)[:8])
        )
    if b.blocked_pairs:
        parts.append(f"{len(b.blocked_pairs)} blocked passage pair(s)")
    parts.append(f"{len(b.closed)} passage(s) closed in total")
    return head + "; ".join(parts) + f"; {n} area(s) are reachable from the start"
