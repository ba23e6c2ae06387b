"""A* over the passage graph from start points to goal points, skipping what the belief closes.

The heuristic is the straight-line distance from a passage midpoint to the nearest goal point.
It is admissible and consistent because every edge costs at least the straight-line distance
between its ends (grid paths include the snap to the exact midpoints; fallbacks are straight).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from haltnav_agent.planning.graph import PassageGraph

__all__ = ["End", "SearchResult", "search"]


@dataclass(frozen=True)
class End:
    """A start or goal option: a point in one area with its costs to that area's passages.

    Attributes:
        area: Area index.
        point: The point in metres.
        links: Passage index to the cost between the point and that passage.
        direct: For a start only: goal option index to the in-area cost from this start to it.
    """

    area: int
    point: tuple[float, float]
    links: dict[int, float]
    direct: dict[int, float] = field(default_factory=dict)


@dataclass(frozen=True)
class SearchResult:
    """What the search found.

    Attributes:
        status: ``"ok"`` or ``"no_route"``.
        cost_m: The route cost (``inf`` without a route).
        states: The states visited by the route, in order.
        start: Index of the start option used.
        goal: Index of the goal option reached.
        last: How the goal was reached: ``"direct"`` (same area), ``"inside"`` (from the last
            state's area) or ``"via"`` (through ``via_passage`` into the goal area).
        via_passage: For ``"via"``, the passage index crossed into the goal area.
        reached_areas: Area indices reached (filled only when there is no route).
    """

    status: Literal["ok", "no_route"]
    cost_m: float
    states: tuple[int, ...] = ()
    start: int = -1
    goal: int = -1
    last: Literal["direct", "inside", "via", ""] = ""
    via_passage: int = -1
    reached_areas: frozenset[int] = frozenset()


def search(
    g: PassageGraph,
    enter_blocked: Sequence[bool],
    pair_blocked: Sequence[bool],
    starts: Sequence[End],
    goals: Sequence[End],
    enter_penalty: Sequence[float] | None = None,
    pair_penalty: Sequence[float] | None = None,
) -> SearchResult:
    """Cheapest route from any start option to any goal option.

    Args:
        g: The passage graph.
        enter_blocked: Per state: True if that crossing is closed (door closed or area blocked).
        pair_blocked: Per pair id: True if that in-area move is blocked.
        starts: Start options (the route may leave a blocked start area).
        goals: Goal options.
        enter_penalty: Per state: metres added for making that crossing (an uncertain block);
            never negative, so the heuristic stays admissible.
        pair_penalty: Per pair id: metres added for that in-area move.
    """
    ep = enter_penalty if enter_penalty is not None else [0.0] * g.n_states
    pp = pair_penalty if pair_penalty is not None else [0.0] * len(g.pairs)
    n = g.n_states
    goal_node = n
    inf = math.inf
    dist = [inf] * (n + 1)
    pred = [-1] * (n + 1)
    pred_start = [-1] * n
    mx, my, sp, sa = g.mid_x, g.mid_y, g.state_pass, g.state_area
    gpts = [e.point for e in goals]
    hcache: dict[int, float] = {}

    def h(s: int) -> float:
        v = hcache.get(s)
        if v is None:
            p = sp[s]
            v = min(math.hypot(mx[p] - gx, my[p] - gy) for gx, gy in gpts)
            hcache[s] = v
        return v

    goals_in: dict[int, list[tuple[int, dict[int, float]]]] = {}
    goals_via: dict[int, list[tuple[int, int, float]]] = {}  # area B -> (passage, goal, link)
    for gi, e in enumerate(goals):
        goals_in.setdefault(e.area, []).append((gi, e.links))
        for q, link in e.links.items():
            a, b = g.map.passages[g.pids[q]].areas
            other = g.aindex[b] if g.aindex[a] == e.area else g.aindex[a]
            leave = g.exit_state.get((other, q))
            if leave is not None and not enter_blocked[leave]:
                goals_via.setdefault(other, []).append((q, gi, link + ep[leave]))

    heap: list[tuple[float, float, int]] = []
    best = (inf, -1, -1, "", -1)  # cost, goal, start, how, via
    for si, e in enumerate(starts):
        for gi, c in e.direct.items():
            if c < best[0]:
                best = (c, gi, si, "direct", -1)
        for q, c in e.links.items():
            t = g.exit_state.get((e.area, q))
            if t is None or enter_blocked[t]:
                continue
            c += ep[t]
            if c >= dist[t]:
                continue
            dist[t], pred_start[t] = c, si
            heapq.heappush(heap, (c + h(t), c, t))
    best_state = -1
    if best[0] < inf:
        dist[goal_node] = best[0]
        heapq.heappush(heap, (best[0], best[0], goal_node))

    adj, cost_to = g.adj, g.cost_to
    while heap:
        _, d, s = heapq.heappop(heap)
        if s == goal_node:
            if d <= dist[goal_node]:
                break
            continue
        if d > dist[s]:
            continue
        area = sa[s]
        fin = goals_in.get(area)
        if fin is not None:
            p = sp[s]
            for gi, links in fin:
                lc = links.get(p)
                if lc is not None and d + lc < dist[goal_node]:
                    dist[goal_node] = d + lc
                    best, best_state = (d + lc, gi, -1, "inside", -1), s
                    heapq.heappush(heap, (d + lc, d + lc, goal_node))
        via = goals_via.get(area)
        if via is not None:
            ct = cost_to[s]
            for q, gi, link in via:
                e2 = ct.get(q)
                if e2 is None or pair_blocked[e2[1]]:
                    continue
                c = d + e2[0] + link + pp[e2[1]]
                if c < dist[goal_node]:
                    dist[goal_node] = c
                    best, best_state = (c, gi, -1, "via", q), s
                    heapq.heappush(heap, (c, c, goal_node))
        for t, c, pair in adj[s]:
            nd = d + c + ep[t] + pp[pair]
            if nd < dist[t] and not enter_blocked[t] and not pair_blocked[pair]:
                dist[t] = nd
                pred[t] = s
                heapq.heappush(heap, (nd + h(t), nd, t))

    cost, gi, si, how, via_p = best
    if cost == inf:
        reached = {e.area for e in starts}
        for s in range(n):
            if dist[s] < inf:
                reached.add(sa[s])
                # Dead-end rooms are not expanded, but they are reachable all the same.
                for q, (_c, pair) in cost_to[s].items():
                    t = g.exit_state.get((sa[s], q))
                    if t is not None and not enter_blocked[t] and not pair_blocked[pair]:
                        reached.add(sa[t])
        return SearchResult("no_route", inf, reached_areas=frozenset(a for a in reached if a >= 0))
    if how == "direct":
        return SearchResult("ok", cost, (), si, gi, "direct")
    chain = []
    s = best_state
    while s != -1:
        chain.append(s)
        s = pred[s]
    chain.reverse()
    return SearchResult("ok", cost, tuple(chain), pred_start[chain[0]], gi, how, via_p)  # type: ignore[arg-type]
