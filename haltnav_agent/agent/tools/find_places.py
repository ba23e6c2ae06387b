"""Tool ``find_places``: the places the user's words may mean, ranked, with evidence and cost.

It never decides: it lists candidates (areas, and objects where the map tags them) with the
grounder's evidence and the route cost from the robot, and the dispatcher chooses with
``set_goal``. The offline dispatcher takes the first; a model may use what it knows.

When the words ask for an object the map does not place (``object_asked``: hidden, or never
mapped), it lists the rooms to search for it instead, in the order
:func:`~haltnav_agent.agent.object_search.search_candidates` gives (the commonsense prior's
rooms, nearest first among equals, then the others by route cost; rooms where the belief saw it
before go first), leaving out the rooms this episode searched for it already. A search lists up
to :data:`MAX_CANDIDATES` rooms whatever ``k`` says (``k`` trims alternatives to choose among, a
search needs the rooms to try in turn) and says how many are left; asked again, it lists them.
"""

from __future__ import annotations

from collections.abc import Sequence

from pydantic import Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.object_goal import (
    named_areas,
    object_asked,
    rank_by_cost,
    search_candidates,
)
from haltnav_agent.agent.toolkit import Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.results import DispatchOutput, FindPlacesOutput, PlaceOption
from haltnav_agent.grounding import Candidate, Grounding, Place
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.planning.route_cost import ground_from_pose

__all__ = [
    "MAX_CANDIDATES",
    "QUERY_CHARS",
    "TOOL",
    "FindPlacesArgs",
    "find_places",
    "rank_by_cost",
]

MAX_CANDIDATES = 10
QUERY_CHARS = 300
"""The longest query: a request, not a document."""


class FindPlacesArgs(ToolArgs):
    """Arguments of find_places."""

    query: str = Field(
        min_length=1,
        max_length=QUERY_CHARS,
        description="The user's words for the goal (or your own: a room, an object, a need).",
    )
    k: int = Field(5, ge=1, le=MAX_CANDIDATES, description="How many candidates to list.")


def _refs(m: OsmAGMap, cands: Sequence[Candidate], query: str) -> list[str]:
    """A short reference per candidate that ``set_goal`` reads back; unique among them."""
    base = []
    for c in cands:
        p = c.place
        if p.kind == "point":
            base.append(query)
        elif p.object_name:
            base.append(f"{p.object_name} in {p.name}")
        else:
            base.append(p.name or p.area_id)
    refs = []
    for ref, c in zip(base, cands, strict=True):
        if base.count(ref) > 1:
            ref = f"{ref}@{c.place.level}" if c.place.level is not None else ref
        if ref in refs:  # same name on the same level: only the id tells them apart
            ref = f"{ref} ({c.place.area_id})"
        refs.append(ref)
    return refs


def _search_rooms(ctx: NavContext, words: Grounding, obj: str) -> FindPlacesOutput:
    """The rooms to search for ``obj``, in order, each a candidate for ``set_goal``.

    Rooms where the belief saw it go first, then rooms the words name ("the fridge in the
    kitchen"), then the prior's and the rest by route cost.
    """
    query = words.query
    m, p = ctx.map, ctx.pose
    key = obj.casefold()
    seen_in = [
        t.split("|", 1)[0]
        for t in ctx.planner.belief.objects
        if t.split("|", 1)[1].casefold() == key and t.split("|", 1)[0] in m.areas
    ]
    named = [a for a in named_areas(words) if a in m.areas]
    ranked = search_candidates(m, ctx.planner, p, obj)
    done = {s.area for s in ctx.searches if s.object.casefold() == key}
    order = [a for a in dict.fromkeys([*seen_in, *named, *ranked]) if a not in done]
    ctx.search_unlisted = max(len(order) - MAX_CANDIDATES, 0)
    order = order[:MAX_CANDIDATES]
    g = ground_from_pose(ctx.planner, obj, (p.x, p.y, p.level))
    why = {c.place.area_id: [f"{e.source}: {e.detail}" for e in c.evidence] for c in g.candidates}
    cost = {c.place.area_id: c.cost_m for c in g.candidates}
    places = [
        Place("area", query, (aid,), level=m.areas[aid].level, name=m.areas[aid].label)
        for aid in order
    ]
    cands = [Candidate(pl, 0.0, ()) for pl in places]
    refs = _refs(m, cands, query)
    ctx.candidates = dict(zip(refs, places, strict=True))
    ctx.search_object = obj
    options = [
        PlaceOption(
            ref=ref,
            area=pl.area_id,
            name=pl.name,
            level=pl.level,
            object=obj,
            cost_m=None if cost.get(pl.area_id) is None else round(cost[pl.area_id] or 0.0, 2),
            why=(["belief: seen here before"] if pl.area_id in seen_in else [])
            + why.get(pl.area_id, ["route: a room not yet searched"]),
        )
        for ref, pl in zip(refs, places, strict=True)
    ]
    return FindPlacesOutput(
        status="resolved" if options else "unknown",
        query=query,
        candidates=options,
        message=f"search for the {obj}: the map does not place it",
        search_object=obj,
        unlisted=ctx.search_unlisted,
    )


def find_places(ctx: NavContext, args: FindPlacesArgs) -> FindPlacesOutput:
    """Find the places on the map that the user's words may mean, best first.

    Each candidate has a ref for set_goal, its area, level, the evidence (name, room kind,
    object...) and the route cost from the robot. It ranks; you choose with set_goal. For an
    object the map does not place, it lists the rooms to search for it, in order.
    """
    ctx.searched += 1
    ctx.search_object = None
    p = ctx.pose
    # Costs to each area's nearest door from where the robot stands, in one search; the
    # robot's own area also answers "this floor" and "the other ...".
    g = ground_from_pose(ctx.planner, args.query, (p.x, p.y, p.level))
    obj = object_asked(ctx.map, args.query, g)
    if obj is not None:
        return _search_rooms(ctx, g, obj)
    ranked = rank_by_cost(g.candidates)[: args.k]
    refs = _refs(ctx.map, ranked, g.query)
    ctx.candidates = {ref: c.place for ref, c in zip(refs, ranked, strict=True)}
    options = [
        PlaceOption(
            ref=ref,
            area=c.place.area_id,
            name=c.place.name,
            level=c.place.level,
            object=c.place.object_name,
            score=round(c.score, 3),
            cost_m=None if c.cost_m is None else round(c.cost_m, 2),
            why=[f"{e.source}: {e.detail}" for e in c.evidence],
        )
        for ref, c in zip(refs, ranked, strict=True)
    ]
    return FindPlacesOutput(status=g.status, query=g.query, candidates=options, message=g.message)


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """Offered while no goal is set, with the user's words; not again right after a search.

    A small model given the same words again would only repeat the search it just made. Also
    offered when the rooms listed to search are all searched and more are left to list.
    """
    more = isinstance(last, DispatchOutput) and last.search == "not_found" and last.rooms_left
    if (ctx.goal is not None and not more) or isinstance(last, FindPlacesOutput):
        return None
    words = (ctx.instruction,) if ctx.instruction.strip() else ()
    return Offer({"query": words} if words else {}, drop=("k",))


TOOL: Tool[NavContext] = Tool.from_function(find_places, prepare=prepare)
