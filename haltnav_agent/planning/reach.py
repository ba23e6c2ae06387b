"""Costs from one start to every passage it can reach (for the dispatcher's subgraph view)."""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

from haltnav_agent.planning.costs import quantise_cost
from haltnav_agent.planning.graph import PassageGraph
from haltnav_agent.planning.search import End

__all__ = ["passage_costs"]


def passage_costs(
    g: PassageGraph,
    enter_blocked: Sequence[bool],
    pair_blocked: Sequence[bool],
    starts: Sequence[End],
) -> dict[str, float]:
    """Route cost in metres from the start to each reachable passage's midpoint.

    A closed passage still gets the cost of walking up to it; it is the crossing that is closed.
    """
    best: dict[int, float] = {}
    dist = [math.inf] * g.n_states
    heap: list[tuple[float, int]] = []

    def note(q: int, c: float) -> None:
        if c < best.get(q, math.inf):
            best[q] = c

    for e in starts:
        for q, c in e.links.items():
            note(q, c)
            t = g.exit_state.get((e.area, q))
            if t is not None and not enter_blocked[t] and c < dist[t]:
                dist[t] = c
                heapq.heappush(heap, (c, t))
    while heap:
        d, s = heapq.heappop(heap)
        if d > dist[s]:
            continue
        # Every passage of the area just entered, dead-end rooms' included.
        for q, (c, pair) in g.cost_to[s].items():
            if not pair_blocked[pair]:
                note(q, d + c)
        for t, c, pair in g.adj[s]:
            nd = d + c
            if nd < dist[t] and not enter_blocked[t] and not pair_blocked[pair]:
                dist[t] = nd
                heapq.heappush(heap, (nd, t))
    return {g.pids[q]: quantise_cost(c) for q, c in best.items()}
