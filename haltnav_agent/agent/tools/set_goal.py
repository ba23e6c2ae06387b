"""Tool ``set_goal``: commit the episode goal, or an ordered list of candidates to try in turn."""

from __future__ import annotations

from typing import Annotated

from pydantic import ConfigDict, Field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import IdOf, Offer, Tool, ToolArgs, ToolOutput
from haltnav_agent.agent.tools.find_places import MAX_CANDIDATES
from haltnav_agent.agent.tools.goal import commit_places
from haltnav_agent.agent.tools.ids import CandidateRef
from haltnav_agent.agent.tools.results import FindPlacesOutput, SetGoalOutput
from haltnav_agent.errors import HaltnavError, ToolRetry
from haltnav_agent.grounding import Place
from haltnav_agent.planning.route_cost import ground_from_pose

__all__ = ["TOOL", "SetGoalArgs", "set_goal"]


class SetGoalArgs(ToolArgs):
    """Arguments of set_goal."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"oneOf": [{"required": ["place"]}, {"required": ["candidates"]}]},
    )

    place: CandidateRef | None = Field(
        None, description="A ref from find_places, an area name or id, an object, or 'x,y'."
    )
    # Declared an id as a whole (its items are refs), so guided turns narrow each item.
    candidates: Annotated[list[CandidateRef] | None, IdOf("candidate")] = Field(
        None,
        min_length=1,
        max_length=MAX_CANDIDATES,
        description="Several refs to try in turn, best first.",
    )


def _place(ctx: NavContext, ref: str) -> Place:
    """A candidate as ``find_places`` listed it, else the words grounded."""
    listed = ctx.candidates.get(ref) or ctx.candidates.get(ref.strip())
    if listed is not None:
        return listed
    p = ctx.pose
    g = ground_from_pose(ctx.planner, ref, (p.x, p.y, p.level))  # as find_places grounds
    if g.place is not None:
        return g.place
    merged = g.any_holder()  # "the toilet" held by several rooms: the route takes the nearest
    if merged is not None:
        return merged
    listed_refs = ", ".join(repr(r) for r in ctx.candidates) or "none yet: call find_places"
    raise ToolRetry(f"set_goal {ref!r}: {g.message}; refs from find_places: {listed_refs}")


def set_goal(ctx: NavContext, args: SetGoalArgs) -> SetGoalOutput:
    """Commit the goal: one place, or candidates to try in turn (best first).

    Give place (a ref from find_places, or an area, object or x,y) or candidates (refs).
    """
    if (args.place is None) == (args.candidates is None):
        raise ToolRetry("give exactly one of place or candidates")
    refs = [args.place] if args.place is not None else list(args.candidates or ())
    places = [_place(ctx, r) for r in refs]
    p = ctx.pose
    cost = None
    try:
        cost = round(ctx.planner.route((p.x, p.y, p.level), places[0]).cost_m, 2)
    except HaltnavError:  # the cost is for people; an unreachable goal shows up in get_route
        cost = None
    # Rooms find_places listed to search for an object stay a search, whichever of them is set.
    search = ctx.search_object if all(r in ctx.candidates for r in refs) else None
    goal = commit_places(ctx, refs[0], places, cost_m=cost, search_object=search)
    return SetGoalOutput(
        goal=goal.query,
        area=goal.area_id,
        name=goal.place.name,
        level=goal.place.level,
        object=goal.object_name,
        alternatives=[q.name for q in goal.alternatives],
        search_object=goal.search_object,
    )


def prepare(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """Offered after find_places listed candidates, the first one expected.

    Rooms to search for an object are offered as the candidate list, in the listed order.
    """
    if (
        isinstance(last, FindPlacesOutput)
        and last.candidates
        and (ctx.goal is None or last.search_object)
    ):
        refs = tuple(c.ref for c in last.candidates)
        if last.search_object:
            return Offer({"candidates": refs}, drop=("place",))
        return Offer({"place": refs}, drop=("candidates",))
    return None


TOOL: Tool[NavContext] = Tool.from_function(set_goal, prepare=prepare)
