"""The passage graph: integer-indexed, built once per cost table, never rebuilt by belief updates.

A vertex is a *passage side*: state ``2*i + s`` means "just crossed passage ``i`` into its area
``areas[s]``". An edge goes from "entered area B through p" to "left B through q" (which is the
state entering the area on q's far side), weighted by the in-area cost from p to q. So every edge
walks through one area and then crosses one door: the crossing edges are folded into the
vertices, parallel doors stay distinct, and a route never touches a door without crossing it.

Edges into dead ends (areas with a single door, or without costs) are left out of the expansion
lists; a search reaches such an area only as its goal, through :attr:`PassageGraph.cost_to`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from haltnav_agent.errors import PlanningError, UnknownPassage
from haltnav_agent.osmag.model import OsmAGMap, Point
from haltnav_agent.planning.belief import PairKey, pair_key
from haltnav_agent.planning.costs import CostTable, PairPath

__all__ = ["PassageGraph"]


@dataclass(frozen=True)
class _PairRef:
    area: int
    p: int
    q: int


class PassageGraph:
    """Vertices, edges and lookup tables for searching one map with one cost table.

    Attributes:
        pids: Passage ids by index.
        aids: Area ids by index.
        mid_x: Passage midpoint x by passage index (for the heuristic).
        mid_y: Passage midpoint y by passage index.
        state_pass: Passage index of each state.
        state_area: Area index each state enters.
        adj: Per state, ``(next_state, cost_m, pair_id)`` for every non-dead-end exit.
        cost_to: Per state, exit passage index to ``(cost_m, pair_id)`` (dead ends included).
        exit_state: ``(area_index, passage_index)`` to the state that leaves the area that way.
        area_passages: Per area index, the passage indices that have costs there.

    Raises:
        PlanningError: A pair cost is negative, NaN or infinite.
    """

    def __init__(self, m: OsmAGMap, costs: CostTable) -> None:
        self.map = m
        self.costs = costs
        self.pids: list[str] = list(m.passages)
        self.pindex = {p: i for i, p in enumerate(self.pids)}
        self.aids: list[str] = list(m.areas)
        self.aindex = {a: i for i, a in enumerate(self.aids)}
        mids: list[Point] = [m.passages[p].midpoint for p in self.pids]
        self.mid_x = [x for x, _ in mids]
        self.mid_y = [y for _, y in mids]
        n_states = 2 * len(self.pids)
        self.state_pass = [s // 2 for s in range(n_states)]
        self.state_area = [
            self.aindex.get(m.passages[self.pids[s // 2]].areas[s % 2], -1) for s in range(n_states)
        ]
        self.exit_state: dict[tuple[int, int], int] = {}
        for i, pid in enumerate(self.pids):
            a, b = m.passages[pid].areas
            if a == b:
                continue  # a door from an area into itself leads nowhere new
            self.exit_state[(self.aindex[a], i)] = 2 * i + 1
            self.exit_state[(self.aindex[b], i)] = 2 * i
        self.area_passages: list[list[int]] = [[] for _ in self.aids]
        self.pairs: list[_PairRef] = []
        self.pair_index: dict[PairKey, int] = {}
        self._pair_slot: list[tuple[str, int, int]] = []
        for aid, ac in costs.areas.items():
            ai = self.aindex[aid]
            idx = [self.pindex[p] for p in ac.passages]
            self.area_passages[ai] = idx
            for i, j in ac.pairs:
                self.pair_index[pair_key(aid, ac.passages[i], ac.passages[j])] = len(self.pairs)
                self.pairs.append(_PairRef(ai, idx[i], idx[j]))
                self._pair_slot.append((aid, i, j))
        self.adj: list[list[tuple[int, float, int]]] = [[] for _ in range(n_states)]
        self.cost_to: list[dict[int, tuple[float, int]]] = [{} for _ in range(n_states)]
        dead = [len(ps) <= 1 for ps in self.area_passages]
        for pair_id, (aid, i, j) in enumerate(self._pair_slot):
            ac = costs.areas[aid]
            ai = self.aindex[aid]
            cost = ac.pairs[(i, j)].cost_m
            if not (0.0 <= cost < math.inf):
                # A negative cost loops the search forever and NaN hides every route.
                raise PlanningError(
                    f"cost table gives {cost} m between passages {ac.passages[i]} and "
                    f"{ac.passages[j]} in area {aid}; costs must be finite and >= 0"
                )
            pi, pj = self.pindex[ac.passages[i]], self.pindex[ac.passages[j]]
            for src, dst in ((pi, pj), (pj, pi)):
                enter = self.exit_state.get((ai, src))
                leave = self.exit_state.get((ai, dst))
                if enter is None or leave is None:
                    continue
                s = enter ^ 1  # the state entering ai through src
                self.cost_to[s][dst] = (cost, pair_id)
                target_area = self.state_area[leave]
                if target_area >= 0 and not dead[target_area]:
                    self.adj[s].append((leave, cost, pair_id))
        for lst in self.adj:
            lst.sort(key=lambda e: e[1])

    @property
    def n_states(self) -> int:
        """Number of vertices (two per passage)."""
        return len(self.state_pass)

    def states_entering(self, area_index: int) -> list[int]:
        """States that enter the area (one per passage touching it)."""
        return [s for s, a in enumerate(self.state_area) if a == area_index]

    def passage_index(self, pid: str) -> int:
        """Index of a passage id; raises :class:`UnknownPassage`."""
        try:
            return self.pindex[pid]
        except KeyError:
            raise UnknownPassage(f"no passage with id {pid!r}", element_id=pid) from None

    def pair_path(self, area_index: int, p: int, q: int) -> PairPath:
        """The in-area path from passage ``p`` to passage ``q``."""
        aid = self.aids[area_index]
        path = self.costs.areas[aid].get(self.pids[p], self.pids[q])
        if path is None:
            raise UnknownPassage(
                f"passages {self.pids[p]} and {self.pids[q]} are not a pair of area {aid}",
                element_id=self.pids[p],
            )
        return path
