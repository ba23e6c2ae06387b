"""The passage-level planner: route queries from any place to any place, and belief updates.

Costs come from the per-area grids (cached on disk); the passage graph is built once. Belief
updates flip entries of two flat arrays that the search reads, so they are O(degree) and the
next query is as fast as the first: nothing is rebuilt.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from haltnav_agent.errors import NoRoute, UnknownPassage, UserError
from haltnav_agent.grounding import Place, ground, ground_point
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.planning.assemble import assemble_route, describe_no_route
from haltnav_agent.planning.attach import Attacher, Attachment
from haltnav_agent.planning.belief import BeliefState, Blocked, pair_key
from haltnav_agent.planning.costs import CostTable, build_costs
from haltnav_agent.planning.graph import PassageGraph
from haltnav_agent.planning.grid import GridParams
from haltnav_agent.planning.route import PlaceLike, Route
from haltnav_agent.planning.search import End, search

__all__ = ["PlaceLike", "Planner"]

MAP_CLOSED = "closed in the map file"


class Planner:
    """Plans over an osmAG map with a mutable belief.

    Args:
        map: The map.
        resolution: Grid cell size in metres.
        robot_radius: Inflation radius in metres.
        cache_dir: Where the cost cache lives (default ``$HALTNAV_CACHE`` or ``~/.cache/haltnav``).
        use_cache: Read/write the cost cache.
        max_grid_cells: Refuse areas whose grid would have more cells (default
            ``$HALTNAV_MAX_GRID_CELLS`` or 4,000,000); see :class:`GridParams`.

    Raises:
        MapError: An area's grid would be over the cell budget.

    Attributes:
        map: The map.
        params: Grid parameters.
        costs: The per-area cost table (``costs.status`` says whether it came from the cache).
        graph: The passage graph.
    """

    def __init__(
        self,
        map: OsmAGMap,
        *,
        resolution: float = 0.1,
        robot_radius: float = 0.2,
        cache_dir: str | Path | None = None,
        use_cache: bool = True,
        max_grid_cells: int | None = None,
    ) -> None:
        self.map = map
        extra = {} if max_grid_cells is None else {"max_cells": max_grid_cells}
        self.params = GridParams(resolution=resolution, robot_radius=robot_radius, **extra)
        self._attacher = Attacher(map, self.params)
        self.costs: CostTable = build_costs(
            map, self.params, cache_dir=cache_dir, use_cache=use_cache, grids=self._attacher.grids
        )
        self.graph = PassageGraph(map, self.costs)
        g = self.graph
        self._closed = [False] * len(g.pids)
        self._area_blocked = [False] * len(g.aids)
        self._enter_blocked = [False] * g.n_states
        self._pair_blocked = [False] * len(g.pairs)
        self._entering = [g.states_entering(a) for a in range(len(g.aids))]
        self._belief = BeliefState()
        self.reset_belief(record=False)

    # ---- belief ------------------------------------------------------------------------------

    @property
    def belief(self) -> BeliefState:
        """The current belief (closed passages, blocked pairs and areas, and their history)."""
        return self._belief

    def set_belief(self, belief: BeliefState) -> None:
        """Replace the belief (e.g. one loaded with :meth:`BeliefState.from_dict`).

        Raises:
            UnknownPassage: It closes a passage this map does not have.
            UnknownArea: It blocks an area this map does not have.
        """
        g = self.graph
        for pid in belief.closed:
            g.passage_index(pid)
        for aid in belief.blocked_areas:
            self.map.area(aid)
        for key in belief.blocked_pairs:
            if key not in g.pair_index:
                raise UnknownPassage(f"belief blocks unknown pair {key}", element_id=key[1])
        self._belief = belief
        self._sync()

    def _sync(self) -> None:
        g, b = self.graph, self._belief
        self._closed = [pid in b.closed for pid in g.pids]
        self._area_blocked = [aid in b.blocked_areas for aid in g.aids]
        self._pair_blocked = [False] * len(g.pairs)
        for key in b.blocked_pairs:
            self._pair_blocked[g.pair_index[key]] = True
        for s in range(g.n_states):
            self._refresh(s)

    def _refresh(self, s: int) -> None:
        g = self.graph
        a = g.state_area[s]
        self._enter_blocked[s] = self._closed[g.state_pass[s]] or (a >= 0 and self._area_blocked[a])

    def _passage_id(self, ref: str) -> str:
        if ref in self.map.passages:
            return ref
        named = [p.id for p in self.map.passages.values() if p.name == ref]
        if len(named) == 1:
            return named[0]
        extra = f" ({len(named)} passages are named so: {', '.join(named)})" if named else ""
        raise UnknownPassage(f"no passage with id {ref!r}{extra}", element_id=ref)

    def _area_id(self, ref: str) -> str:
        return ref if ref in self.map.areas else self.map.find_area(ref).id

    def invalidate_passage(self, passage: str, reason: str = "", at: float | None = None) -> None:
        """Close a passage (by id, or by a unique name)."""
        pid = self._passage_id(passage)
        self._belief.close_passage(pid, reason, at)
        i = self.graph.pindex[pid]
        self._closed[i] = True
        self._refresh(2 * i)
        self._refresh(2 * i + 1)

    def restore_passage(self, passage: str, reason: str = "", at: float | None = None) -> bool:
        """Reopen a passage; False if it was not closed."""
        pid = self._passage_id(passage)
        was = self._belief.open_passage(pid, reason, at)
        i = self.graph.pindex[pid]
        self._closed[i] = False
        self._refresh(2 * i)
        self._refresh(2 * i + 1)
        return was

    def block_pair(
        self, area: str, p1: str, p2: str, reason: str = "", at: float | None = None
    ) -> None:
        """Make moving between doors ``p1`` and ``p2`` inside ``area`` impossible (cost = inf)."""
        key = self._pair(area, p1, p2)
        self._belief.block_pair(key, reason, at)
        self._pair_blocked[self.graph.pair_index[key]] = True

    def restore_pair(
        self, area: str, p1: str, p2: str, reason: str = "", at: float | None = None
    ) -> bool:
        """Undo :meth:`block_pair`; False if the pair was not blocked."""
        key = self._pair(area, p1, p2)
        self._pair_blocked[self.graph.pair_index[key]] = False
        return self._belief.unblock_pair(key, reason, at)

    def _pair(self, area: str, p1: str, p2: str) -> tuple[str, str, str]:
        aid = self._area_id(area)
        key = pair_key(aid, self._passage_id(p1), self._passage_id(p2))
        if key not in self.graph.pair_index:
            raise UnknownPassage(
                f"passages {p1} and {p2} are not two doors of area {self.map.areas[aid].label}",
                element_id=p1,
            )
        return key

    def block_area(self, area: str, reason: str = "", at: float | None = None) -> None:
        """Make an area impassable (routes may still leave it if they start there)."""
        aid = self._area_id(area)
        self._belief.block_area(aid, reason, at)
        self._set_area(aid, True)

    def restore_area(self, area: str, reason: str = "", at: float | None = None) -> bool:
        """Undo :meth:`block_area`; False if the area was not blocked."""
        aid = self._area_id(area)
        self._set_area(aid, False)
        return self._belief.unblock_area(aid, reason, at)

    def _set_area(self, aid: str, blocked: bool) -> None:
        ai = self.graph.aindex[aid]
        self._area_blocked[ai] = blocked
        for s in self._entering[ai]:
            self._refresh(s)

    def reset_belief(self, reason: str = "", *, record: bool = True) -> None:
        """Back to the map file's state: only passages closed in the file stay closed."""
        if record:
            self._belief.clear(reason)
        else:
            self._belief = BeliefState()
        now = time.time()
        for p in self.map.passages.values():
            if p.closed:
                self._belief.closed[p.id] = Blocked(MAP_CLOSED, now, "map")
        self._sync()

    # ---- queries -----------------------------------------------------------------------------

    def place(self, where: PlaceLike, *, as_start: bool = False) -> Place:
        """A place to route from or to; a grounded :class:`Place` is used as it is.

        Text and ``(x, y[, level])`` tuples go through the grounder. For a goal, an object
        that several areas hold (or any instance of a facility) becomes one place whose nearest
        holder the route picks; a start must be one place (``as_start``), so several are
        ambiguous, as in ``run``.
        """
        if isinstance(where, Place):
            return where
        if isinstance(where, str):
            return ground(self.map, where).require(any_holder=not as_start)
        if isinstance(where, tuple) and len(where) in (2, 3):
            level = where[2] if len(where) == 3 else None
            return ground_point(self.map, float(where[0]), float(where[1]), level).require()
        raise UserError(f"cannot use {where!r} as a place: give a name, id or (x, y, level)")

    def _ends(self, place: Place) -> list[End]:
        out = []
        for aid in place.area_ids:
            pt = place.point or self._attacher.representative_point(aid)
            att = self._attacher.attach(aid, pt, place.level)
            links = {self.graph.pindex[pid]: pp.cost_m for pid, pp in att.links.items()}
            out.append(End(self.graph.aindex[aid], pt, links))
        return out

    def route(self, start: PlaceLike, goal: PlaceLike) -> Route:
        """The cheapest route from ``start`` to ``goal`` under the current belief.

        Raises:
            NoRoute: Nothing connects them; the message says what is cut off.
            UnknownArea, AmbiguousArea, UserError: A place cannot be resolved.
        """
        sp, gp = self.place(start, as_start=True), self.place(goal)
        starts, goals = self._ends(sp), self._ends(gp)
        blocked_goals = [e for e in goals if self._area_blocked[e.area]]
        goals_ok = [e for e in goals if not self._area_blocked[e.area]]
        if not goals_ok:
            aid = self.graph.aids[blocked_goals[0].area]
            why = self._belief.blocked_areas[aid].reason
            raise NoRoute(
                f"the goal area {self.map.areas[aid].label} is blocked"
                + (f" ({why})" if why else ""),
                start=sp.text,
                goal=gp.text,
                blocked=tuple(self._belief.closed),
            )
        starts = self._with_direct(sp, starts, gp, goals_ok)
        res = search(self.graph, self._enter_blocked, self._pair_blocked, starts, goals_ok)
        if res.status != "ok":
            open_res = search(
                self.graph,
                [False] * self.graph.n_states,
                [False] * len(self.graph.pairs),
                starts,
                goals_ok,
            )
            msg = describe_no_route(self, sp, gp, res, open_res.status == "ok")
            raise NoRoute(
                msg,
                start=sp.text,
                goal=gp.text,
                blocked=tuple(self._belief.closed),
                reachable_areas=len(res.reached_areas),
            )
        return assemble_route(self, sp, gp, starts, goals_ok, res)

    def _with_direct(
        self, sp: Place, starts: Sequence[End], gp: Place, goals: Sequence[End]
    ) -> list[End]:
        out = []
        for e in starts:
            direct = {}
            for gi, ge in enumerate(goals):
                if ge.area == e.area:
                    att = self._attacher.attach(self.graph.aids[e.area], e.point, sp.level)
                    direct[gi] = att.path_to(ge.point).cost_m
            out.append(End(e.area, e.point, e.links, direct) if direct else e)
        return out

    def attachment(
        self, area_id: str, point: tuple[float, float], level: str | None = None
    ) -> Attachment:
        """The (cached) attachment of a point to its area's passages."""
        return self._attacher.attach(area_id, point, level)

    def representative_point(self, area_id: str) -> tuple[float, float]:
        """The point used when a route starts or ends at an area or object."""
        return self._attacher.representative_point(area_id)

    def passage_costs_from(self, start: PlaceLike) -> dict[str, float]:
        """Route cost in metres from ``start`` to every passage it can reach."""
        from haltnav_agent.planning.reach import passage_costs

        starts = self._ends(self.place(start, as_start=True))
        return passage_costs(self.graph, self._enter_blocked, self._pair_blocked, starts)

    def closed_passages(self) -> tuple[str, ...]:
        """Passage ids closed in the current belief."""
        return tuple(self._belief.closed)
