"""Id arguments of the navigation tools, declared by type, and the values each may take now.

An argument typed :data:`PassageId` takes a passage id; :data:`AreaRef` an area name or id;
:data:`CenterRef` an area or ``robot``; :data:`GoalRef` ``goal`` (the episode goal) or a place;
:data:`CandidateRef` a reference ``find_places`` listed, or a place; :data:`ObjectRef` an object
to search for (the goal's, then the map's).
Constrained decoders and guided turns read the allowed values from here, so they follow the
signatures instead of a list of argument names.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Annotated, Any

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import IdOf, Tool
from haltnav_agent.planning.constraints import AREA_KINDS

__all__ = [
    "AreaRef",
    "AvoidRef",
    "CandidateRef",
    "CenterRef",
    "GoalRef",
    "ObjectRef",
    "PassageId",
    "PlaceRef",
    "allowed_values",
    "id_values",
]

PassageId = Annotated[str, IdOf("passage")]
AreaRef = Annotated[str, IdOf("area")]
CenterRef = Annotated[str, IdOf("area", keywords=("robot",))]
GoalRef = Annotated[str, IdOf("place", keywords=("goal",))]
PlaceRef = Annotated[str, IdOf("place")]
AvoidRef = Annotated[str, IdOf("area", keywords=AREA_KINDS)]
CandidateRef = Annotated[str, IdOf("candidate")]
ObjectRef = Annotated[str, IdOf("object")]


def id_values(ctx: NavContext, of: IdOf) -> tuple[str, ...]:
    """The values an id argument of kind ``of`` may take in this episode's state.

    Raises:
        ValueError: ``of.kind`` is not a kind this module knows.
    """
    m = ctx.map
    areas = tuple(dict.fromkeys(a.name or a.id for a in m.leaf_areas()))
    if of.kind == "passage":
        values: tuple[str, ...] = tuple(m.passages)
    elif of.kind == "area":
        values = areas
    elif of.kind == "place":
        goal = (ctx.goal.query,) if ctx.goal is not None else ()
        values = tuple(dict.fromkeys((*goal, *areas, *sorted(m.object_index))))
    elif of.kind == "candidate":
        values = tuple(dict.fromkeys((*ctx.candidates, *areas, *sorted(m.object_index))))
    elif of.kind == "object":
        sought = (ctx.goal.search_object,) if ctx.goal and ctx.goal.search_object else ()
        listed = (ctx.search_object,) if ctx.search_object else ()
        values = tuple(dict.fromkeys((*sought, *listed, *sorted(m.object_index))))
    else:
        raise ValueError(
            f"unknown id kind {of.kind!r}: use passage, area, place, candidate or object"
        )
    return (*of.keywords, *values)


def allowed_values(ctx: NavContext, tools: Iterable[Tool[Any]]) -> dict[str, tuple[str, ...]]:
    """Allowed values per argument name over ``tools``, for constrained decoding.

    Backends take one list per argument name; where two tools give the same name different
    kinds, the lists are joined.
    """
    out: dict[str, tuple[str, ...]] = {}
    for tool in tools:
        for name, of in tool.id_args.items():
            values = id_values(ctx, of)
            if name in out and out[name] != values:
                values = tuple(dict.fromkeys((*out[name], *values)))
            out[name] = values
    return out
