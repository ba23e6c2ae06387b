"""The passage-level planner: route queries from any place to any place, and belief updates.

Costs come from the per-area grids (cached on disk); the passage graph is built once. Belief
updates flip entries of two flat arrays that the search reads, so they are O(degree) and the
next query is as fast as the first: nothing is rebuilt.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Unpack

from haltnav_agent.errors import MapError, NoRoute, UnknownPassage, UserError
from haltnav_agent.grounding import Place, ground, ground_point
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.planning.assemble import assemble_route, describe_no_route
from haltnav_agent.planning.attach import Attacher, Attachment
from haltnav_agent.planning.belief import (
    BLOCK_KINDS,
    BeliefPolicy,
    BeliefState,
    Entry,
    EntryKind,
    Evidence,
    How,
    default_policy,
    pair_key,
)
from haltnav_agent.planning.belief_tags import belief_from_map
from haltnav_agent.planning.constraints import (
    PROFILES,
    RobotProfile,
    RouteConstraints,
    RoutePlan,
    Unmet,
    area_has_kind,
    area_kind,
)
from haltnav_agent.planning.costs import CostTable, build_costs
from haltnav_agent.planning.graph import PassageGraph
from haltnav_agent.planning.grid import GridParams
from haltnav_agent.planning.route import PlaceLike, Route, chain_routes
from haltnav_agent.planning.search import End, search

if TYPE_CHECKING:
    from haltnav_agent.protocols import BeliefStore

__all__ = ["PlaceLike", "Planner"]

MAP_CLOSED = "closed in the map file"


@dataclass(frozen=True)
class _Cut:
    """What one constraint takes out of a search, and how to say so.

    Attributes:
        label: The constraint (``avoid stairs``, ``profile wheelchair``).
        head: The start of its no-route reason.
        noun: What it avoids, before names in the reason (``stairs``, ``door``).
        areas: Area indices it keeps the route out of.
        passages: Passage indices it closes.
        relax: Whether a dispatcher may drop it.
    """

    label: str
    head: str
    noun: str
    areas: frozenset[int] = frozenset()
    passages: frozenset[int] = frozenset()
    relax: bool = True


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
        profile: What the robot can pass (stairs, door width); every route honours it. It
            changes no cost, so it may be replaced between queries.
        policy: How long belief entries are trusted (default: the packaged ``belief.toml``).

    Raises:
        MapError: An area's grid would be over the cell budget.

    Attributes:
        map: The map.
        params: Grid parameters.
        costs: The per-area cost table (``costs.status`` says whether it came from the cache).
        graph: The passage graph.
        profile: The robot profile routes honour.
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
        profile: RobotProfile | None = None,
        policy: BeliefPolicy | None = None,
    ) -> None:
        self.map = map
        self.profile = profile or PROFILES["default"]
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
        self._pass_pen = [0.0] * len(g.pids)
        self._area_pen = [0.0] * len(g.aids)
        self._enter_pen = [0.0] * g.n_states
        self._pair_pen = [0.0] * len(g.pairs)
        self._next_expiry = math.inf
        self._store: BeliefStore | None = None
        self._seq = 0
        self._belief = BeliefState(policy=policy or default_policy())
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
        for e in belief.entries():
            self._check_target(e)
        belief.sink = self._belief.sink
        self._belief = belief
        self._sync()

    def _check_target(self, e: Entry) -> None:
        g = self.graph
        subject = e.kind.split("_")[0]
        if subject == "passage":
            g.passage_index(e.target)
        elif subject == "area":
            self.map.area(e.target)
        elif subject == "pair":
            key = pair_key(*e.target.split("|"))
            if key not in g.pair_index:
                raise UnknownPassage(f"belief blocks unknown pair {key}", element_id=key[1])
        else:
            self.map.area(e.target.split("|", 1)[0])

    def attach_store(self, store: BeliefStore) -> int:
        """Share the belief through ``store``: fold in what it holds, then write every update.

        Returns how many of the store's entries changed the belief.
        """
        self._store, self._seq = store, 0

        def write(entry: Entry) -> None:
            store.write([entry])

        self._belief.sink = write
        return self.pull()

    @property
    def policy(self) -> BeliefPolicy:
        """How long entries are trusted and what an uncertain one costs."""
        return self._belief.policy

    @policy.setter
    def policy(self, value: BeliefPolicy) -> None:
        # Times-to-live are fixed when an entry is recorded; the penalty applies from now on.
        self._belief.policy = value
        self._sync()

    @property
    def store(self) -> BeliefStore | None:
        """The shared store the belief is written to, if any."""
        return self._store

    def pull(self) -> int:
        """Fold in what other robots wrote to the attached store since the last pull.

        Entries this map does not have (another map's) are skipped. Returns how many changed
        the belief.
        """
        if self._store is None:
            return 0
        batch = self._store.read(self._seq)
        self._seq = batch.last_seq
        n = 0
        for e in batch.entries:
            try:
                self._check_target(e)
            except (UnknownPassage, MapError):
                continue
            if self._belief.merge(e):
                self._apply(e.kind, e.target)
                n += 1
        return n

    def _tick(self) -> None:
        """Before a query: other robots' news, and entries whose trust ran out since."""
        self.pull()
        if time.time() >= self._next_expiry:
            self._sync()

    def _penalty(self, ev: Evidence) -> float:
        return self._belief.policy.uncertain_penalty_m * ev.confidence

    def _state_of(self, kind: str, target: str, now: float) -> tuple[bool, float]:
        """(blocked, penalty) for a subject: a trusted block walls it, an uncertain one costs."""
        cur = self._belief.current(kind, target)
        if cur is None or cur.kind not in BLOCK_KINDS:
            return False, 0.0
        ev = cur.evidence
        if ev.uncertain(now):
            return False, self._penalty(ev)
        if ev.expires is not None:
            self._next_expiry = min(self._next_expiry, ev.expires)
        return True, 0.0

    def _apply(self, kind: str, target: str, now: float | None = None) -> None:
        """Bring the search arrays for one subject in step with the belief: O(degree)."""
        g = self.graph
        t = time.time() if now is None else now
        subject = kind.split("_")[0]
        blocked, pen = self._state_of(kind, target, t)
        if subject == "passage":
            i = g.pindex[target]
            self._closed[i], self._pass_pen[i] = blocked, pen
            self._refresh(2 * i)
            self._refresh(2 * i + 1)
        elif subject == "pair":
            j = g.pair_index[pair_key(*target.split("|"))]
            self._pair_blocked[j], self._pair_pen[j] = blocked, pen
        elif subject == "area":
            ai = g.aindex[target]
            self._area_blocked[ai], self._area_pen[ai] = blocked, pen
            for s in self._entering[ai]:
                self._refresh(s)

    def _sync(self) -> None:
        g = self.graph
        n = len(g.pids)
        self._closed, self._pass_pen = [False] * n, [0.0] * n
        self._area_blocked, self._area_pen = [False] * len(g.aids), [0.0] * len(g.aids)
        self._pair_blocked, self._pair_pen = [False] * len(g.pairs), [0.0] * len(g.pairs)
        self._next_expiry = math.inf
        now = time.time()
        for e in self._belief.entries():
            if e.kind in BLOCK_KINDS:
                self._apply(e.kind, e.target, now)
        for s in range(g.n_states):
            self._refresh(s)

    def _refresh(self, s: int) -> None:
        g = self.graph
        a, p = g.state_area[s], g.state_pass[s]
        self._enter_blocked[s] = self._closed[p] or (a >= 0 and self._area_blocked[a])
        self._enter_pen[s] = self._pass_pen[p] + (self._area_pen[a] if a >= 0 else 0.0)

    def _penalties(self) -> tuple[list[float] | None, list[float] | None]:
        ep = self._enter_pen if any(self._enter_pen) else None
        return ep, (self._pair_pen if any(self._pair_pen) else None)

    @contextmanager
    def hypothetical(self) -> Iterator[None]:
        """Belief updates inside the block are undone at its end and written to no store."""
        saved, store = self._belief, self._store
        # No store inside: a pull would fold news into the trial belief and lose it with it.
        self._belief, self._store = saved.copy(), None
        self._sync()
        try:
            yield
        finally:
            self._belief, self._store = saved, store
            self._sync()

    def trusted_closed(self, passage: str) -> bool:
        """Whether the belief holds ``passage`` closed and still trusts that (not yet expired)."""
        ev = self._belief.closed.get(passage)
        return ev is not None and not ev.uncertain(time.time())

    def uncertain(self) -> list[Entry]:
        """Blocks past their time-to-live: routes may re-probe them."""
        now = time.time()
        return [
            e for e in self._belief.entries() if e.kind in BLOCK_KINDS and e.evidence.uncertain(now)
        ]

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

    def _update(
        self, kind: EntryKind, target: str, reason: str, at: float | None, how: How
    ) -> bool:
        was = self._belief.note(kind, target, reason, at, **how)
        self._apply(kind, target)
        return was

    def invalidate_passage(
        self, passage: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> None:
        """Close a passage (by id, or a unique name); ``how``: the evidence's source, confidence."""
        self._update("passage_closed", self._passage_id(passage), reason, at, how)

    def restore_passage(
        self, passage: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> bool:
        """Reopen a passage (or record it seen open); False if it was not closed."""
        return self._update("passage_open", self._passage_id(passage), reason, at, how)

    def block_pair(
        self,
        area: str,
        p1: str,
        p2: str,
        reason: str = "",
        at: float | None = None,
        **how: Unpack[How],
    ) -> None:
        """Make moving between doors ``p1`` and ``p2`` inside ``area`` impossible (cost = inf)."""
        self._update("pair_blocked", "|".join(self._pair(area, p1, p2)), reason, at, how)

    def restore_pair(
        self,
        area: str,
        p1: str,
        p2: str,
        reason: str = "",
        at: float | None = None,
        **how: Unpack[How],
    ) -> bool:
        """Undo :meth:`block_pair`; False if the pair was not blocked."""
        return self._update("pair_open", "|".join(self._pair(area, p1, p2)), reason, at, how)

    def _pair(self, area: str, p1: str, p2: str) -> tuple[str, str, str]:
        aid = self._area_id(area)
        key = pair_key(aid, self._passage_id(p1), self._passage_id(p2))
        if key not in self.graph.pair_index:
            raise UnknownPassage(
                f"passages {p1} and {p2} are not two doors of area {self.map.areas[aid].label}",
                element_id=p1,
            )
        return key

    def block_area(
        self, area: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> None:
        """Make an area impassable (routes may still leave it if they start there)."""
        self._update("area_blocked", self._area_id(area), reason, at, how)

    def restore_area(
        self, area: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> bool:
        """Undo :meth:`block_area`; False if the area was not blocked."""
        return self._update("area_open", self._area_id(area), reason, at, how)

    def expire(self, older_than_s: float, now: float | None = None) -> list[Entry]:
        """Make entries observed at least ``older_than_s`` ago uncertain (they are re-probed)."""
        marked = self._belief.expire(older_than_s, now)
        if self._store is not None and marked:
            self._store.write(marked)
        self._sync()
        return marked

    def reset_belief(self, reason: str = "", *, record: bool = True) -> None:
        """Back to the map file's state: passages closed in the file, and the belief it carries.

        The reset is local: a shared store keeps its entries (``haltnav belief clear`` clears
        them for every robot).
        """
        if record:
            self._belief.clear(reason)
        else:
            self._belief = BeliefState(policy=self._belief.policy, sink=self._belief.sink)
        now = time.time()
        for p in self.map.passages.values():
            if p.closed:
                self._belief.closed[p.id] = Evidence(MAP_CLOSED, now, "map")
        # A map written with its belief (--write-map) carries it in haltnav:belief: tags.
        belief_from_map(self.map, into=self._belief)
        for e in self._belief.entries():
            self._check_target(e)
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

    def route(
        self, start: PlaceLike, goal: PlaceLike, constraints: RouteConstraints | None = None
    ) -> Route:
        """The cheapest route from ``start`` to ``goal`` under the current belief.

        Args:
            start: Where the route starts.
            goal: Where it ends.
            constraints: Places to pass and areas to avoid (see :meth:`plan`); the robot's
                :attr:`profile` applies in any case.

        Raises:
            NoRoute: Nothing connects them, or no route meets the constraints; the message
                says what is cut off.
            UnknownArea, AmbiguousArea, UserError: A place cannot be resolved.
        """
        plan = self.plan(start, goal, constraints)
        if plan.route is None:
            raise NoRoute(
                plan.message,
                start=self._text(start),
                goal=self._text(goal),
                blocked=tuple(self._belief.closed),
                reachable_areas=plan.reachable_areas,
            )
        return plan.route

    @staticmethod
    def _text(where: PlaceLike) -> str:
        return where.text if isinstance(where, Place) else str(where)

    def plan(
        self, start: PlaceLike, goal: PlaceLike, constraints: RouteConstraints | None = None
    ) -> RoutePlan:
        """The cheapest route that meets the constraints, or which constraint cannot be met.

        The route passes the ``via`` places in order (it reaches each one's point, as it
        reaches a goal; leading areas the start is in and trailing ones the goal is in count as
        passed) and never enters an avoided area, an area of an avoided kind, stairs the
        :attr:`profile` does not take or a door narrower than it. Costs are the same
        per-passage costs as for any route.

        Raises:
            UnknownArea, AmbiguousArea, UserError: A place or an avoided area cannot be
                resolved.
        """
        self._tick()
        c = constraints or RouteConstraints()
        sp, gp = self.place(start, as_start=True), self.place(goal)
        vias = [self.place(v) for v in c.via]
        while vias and vias[0].kind == "area" and set(vias[0].area_ids) & set(sp.area_ids):
            vias.pop(0)  # already there: a place passed by starting in it
        while vias and vias[-1].kind == "area" and set(vias[-1].area_ids) <= set(gp.area_ids):
            vias.pop()  # the goal's own area: passed by arriving
        cuts = self._cuts(c)
        stops = [*vias, gp]
        ends = self._ends(sp)
        here = sp
        routes: list[Route] = []
        reached: list[str] = []
        for i, stop in enumerate(stops):
            leg = self._plan_leg(here, ends, stop, cuts, via=i < len(vias))
            if isinstance(leg, RoutePlan):
                if i < len(vias) and leg.status == "no_route" and not leg.unmet:
                    # The place to pass is cut off, not the goal: say so, so it can be dropped.
                    direct = self._plan_leg(here, ends, gp, cuts, via=False)
                    if not isinstance(direct, RoutePlan):
                        why = Unmet(f"via {stop.text}", leg.message)
                        return RoutePlan("unmet", unmet=(why,), message=leg.message)
                return leg
            route, end = leg
            routes.append(route)
            reached.append(self.graph.aids[end.area])
            here, ends = stop, [End(end.area, end.point, end.links)]
        return RoutePlan("ok", route=chain_routes(routes), via_areas=tuple(reached[: len(vias)]))

    def _cuts(self, c: RouteConstraints) -> list[_Cut]:
        g, m, prof = self.graph, self.map, self.profile
        cuts: list[_Cut] = []

        def of_kind(kind: str) -> frozenset[int]:
            return frozenset(i for i, aid in enumerate(g.aids) if area_has_kind(m.areas[aid], kind))

        if not prof.stairs:
            head = f"the {prof.name} profile never takes stairs"
            cuts.append(
                _Cut(f"profile {prof.name}", head, "stairs", of_kind("stairs"), relax=False)
            )
        if prof.width_m is not None:
            narrow = frozenset(
                i for i, pid in enumerate(g.pids) if prof.too_narrow(m, m.passages[pid])
            )
            head = f"the {prof.name} profile needs doors at least {prof.width_m:.2f} m wide"
            cuts.append(_Cut(f"profile {prof.name}", head, "door", passages=narrow, relax=False))
        for word in c.avoid:
            kind = area_kind(word)
            if kind is not None:
                cuts.append(
                    _Cut(f"avoid {kind}", f"no route avoids the {kind}", kind, of_kind(kind))
                )
                continue
            ids = self.avoided_areas(word)
            label = m.areas[ids[0]].label
            cuts.append(
                _Cut(
                    f"avoid {label}",
                    f"no route avoids {label}",
                    "",
                    frozenset(g.aindex[a] for a in ids),
                )
            )
        return [cut for cut in cuts if cut.areas or cut.passages]

    def avoided_areas(self, ref: str) -> list[str]:
        """Leaf areas an avoided name stands for: every area of that name, on any floor.

        Raises:
            UnknownArea, AmbiguousArea, UserError: ``ref`` names no area.
        """
        m = self.map
        if ref in m.areas or ref in m.duplicates:
            roots = [m.area(ref).id]
        else:
            roots = [a.id for a in m.areas_named(ref)] or list(ground(m, ref).require().area_ids)
        out: list[str] = []
        todo = list(roots)
        while todo:
            aid = todo.pop()
            kids = m.children(aid)
            if kids:
                todo.extend(kids)
            elif aid not in out:
                out.append(aid)
        return out

    def _mask(self, cuts: Sequence[_Cut]) -> list[bool]:
        if not cuts:
            return self._enter_blocked
        enter = list(self._enter_blocked)
        for cut in cuts:
            for ai in cut.areas:
                for s in self._entering[ai]:
                    enter[s] = True
            for i in cut.passages:
                enter[2 * i] = enter[2 * i + 1] = True
        return enter

    def _plan_leg(
        self, sp: Place, start_ends: list[End], gp: Place, cuts: list[_Cut], *, via: bool
    ) -> tuple[Route, End] | RoutePlan:
        g = self.graph
        what = f"on the way to {gp.text!r} (a place to pass)" if via else ""
        goals = self._ends(gp)
        blocked_goals = [e for e in goals if self._area_blocked[e.area]]
        goals_ok = [e for e in goals if not self._area_blocked[e.area]]
        if not goals_ok:
            aid = g.aids[blocked_goals[0].area]
            why = self._belief.blocked_areas[aid].reason
            kind = "place to pass" if via else "goal"
            msg = f"the {kind} area {self.map.areas[aid].label} is blocked"
            return RoutePlan("no_route", message=msg + (f" ({why})" if why else ""))
        cut_areas = frozenset().union(*(c.areas for c in cuts))
        free = [e for e in goals_ok if e.area not in cut_areas]
        if not free:
            hit = [c for c in cuts if any(e.area in c.areas for e in goals_ok)]
            unmet = tuple(
                Unmet(c.label, f"{c.head}: {gp.text!r} is itself {c.noun or 'avoided'}", c.relax)
                for c in hit
            )
            return self._unmet(unmet, 0)
        starts = self._with_direct(sp, start_ends, gp, free)
        res = search(g, self._mask(cuts), self._pair_blocked, starts, free, *self._penalties())
        if res.status == "ok":
            return assemble_route(self, sp, gp, starts, free, res), free[res.goal]
        base_starts = self._with_direct(sp, start_ends, gp, goals_ok)
        base = (
            search(g, self._enter_blocked, self._pair_blocked, base_starts, goals_ok)
            if cuts
            else res
        )
        if base.status != "ok":
            open_res = search(
                g, [False] * g.n_states, [False] * len(g.pairs), base_starts, goals_ok
            )
            msg = describe_no_route(self, sp, gp, base, open_res.status == "ok")
            return RoutePlan(
                "no_route",
                message=f"via {gp.text!r}: {msg}" if via else msg,
                reachable_areas=len(base.reached_areas),
            )
        culprits = [
            c
            for c in cuts
            if search(
                g, self._mask([d for d in cuts if d is not c]), self._pair_blocked, starts, free
            ).status
            == "ok"
        ] or cuts
        unmet = tuple(
            Unmet(c.label, self._why(c, sp, gp, res.reached_areas, what), c.relax) for c in culprits
        )
        return self._unmet(unmet, len(res.reached_areas))

    @staticmethod
    def _unmet(unmet: tuple[Unmet, ...], reachable: int) -> RoutePlan:
        relaxable = any(u.relaxable for u in unmet)
        return RoutePlan(
            "unmet" if relaxable else "no_route",
            unmet=unmet,
            message="; ".join(u.reason for u in unmet),
            reachable_areas=reachable,
        )

    def _why(self, cut: _Cut, sp: Place, gp: Place, reached: frozenset[int], what: str) -> str:
        """Name what a cut takes away at the edge of the region the route can still reach."""
        g, m = self.graph, self.map
        names: dict[str, None] = {}
        for ai in sorted(cut.areas):
            for s in self._entering[ai]:
                if g.state_area[s ^ 1] in reached and not self._closed[g.state_pass[s]]:
                    names[m.areas[g.aids[ai]].label] = None
        for i in sorted(cut.passages):
            if {g.state_area[2 * i], g.state_area[2 * i + 1]} & reached:
                names[f"{g.pids[i]} ({m.passages[g.pids[i]].width:.2f} m)"] = None
        head = f"{cut.head} {what}" if what else cut.head
        if not names:
            return f"{head}: every route to {gp.text!r} passes through what it avoids"
        vertical = all(m.areas[g.aids[ai]].is_vertical for ai in cut.areas) and cut.areas
        where = (
            f"level {gp.level}"
            if vertical and gp.level is not None and gp.level != sp.level
            else repr(gp.text)
        )
        noun = f"{cut.noun} " if cut.noun else ""
        return f"{head}: {where} is reachable only through {noun}{', '.join(names)}"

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

        self._tick()
        starts = self._ends(self.place(start, as_start=True))
        return passage_costs(self.graph, self._enter_blocked, self._pair_blocked, starts)

    def closed_passages(self) -> tuple[str, ...]:
        """Passage ids closed in the current belief."""
        return tuple(self._belief.closed)
