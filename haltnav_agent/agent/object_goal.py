"""Object goals on the dispatcher's map: which object the words ask for, which rooms to search.

Shared by the dispatcher's tools (``find_places`` lists the rooms, ``dispatch_snippet`` in
search mode records what it found) and by the model-free reference episode
(:func:`~haltnav_agent.agent.object_search.find_object`), so both order and record alike.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from functools import lru_cache
from typing import TYPE_CHECKING

from haltnav_agent.grounding import Candidate, Grounding, default_prior, ground
from haltnav_agent.grounding.prior import query_stems
from haltnav_agent.osmag.model import Area, MapObject, OsmAGMap
from haltnav_agent.osmag.objects import object_classes
from haltnav_agent.planning.route_cost import route_cost_from
from haltnav_agent.types import Pose

if TYPE_CHECKING:
    from haltnav_agent.executor.search import SearchResult
    from haltnav_agent.planning.planner import Planner

__all__ = [
    "distance_to_object",
    "level_number",
    "object_reach",
    "named_areas",
    "object_asked",
    "rank_by_cost",
    "record_found",
    "search_candidates",
]


def rank_by_cost(candidates: Sequence[Candidate]) -> list[Candidate]:
    """Best score first; among equal scores the nearest by route (unreachable ones last).

    Equal scores are the grounder's way of saying "any of these": a generic facility in
    several rooms. A person means the nearest one.
    """
    return sorted(
        candidates,
        key=lambda c: (-c.score, c.cost_m is None, c.cost_m if c.cost_m is not None else 0.0),
    )


def distance_to_object(objects: Sequence[MapObject], name: str, pose: Pose) -> float | None:
    """Planar distance from ``pose`` to the nearest of ``objects`` called ``name`` on its level."""
    key = name.casefold()
    same = [
        o
        for o in objects
        if o.name.casefold() == key
        and (o.level is None or pose.level is None or o.level == pose.level)
    ]
    return min((math.hypot(o.x - pose.x, o.y - pose.y) for o in same), default=None)


def object_reach(
    m: OsmAGMap, objects: Sequence[MapObject], name: str, near: tuple[float, float]
) -> tuple[tuple[float, float, str | None], float, MapObject] | None:
    """Where the object ``name`` nearest ``near`` is reached: ``(stand point, gap, object)``.

    An object's own point lies inside its footprint, off the free floor, so distances to it
    are measured to the free floor in front of it (where the dispatcher drives to a mapped
    object) plus the ``gap`` from there to the object. None when ``objects`` hold no ``name``.
    """
    from haltnav_agent.agent.placement import object_stand_point

    key = name.casefold()
    same = [o for o in objects if o.name.casefold() == key]
    if not same:
        return None
    o = min(same, key=lambda o: math.hypot(o.x - near[0], o.y - near[1]))
    sx, sy = object_stand_point(m, o)
    level = m.areas[o.area].level if o.area in m.areas else o.level
    return (sx, sy, level), math.hypot(o.x - sx, o.y - sy), o


def level_number(level: str | None) -> int:
    """A level as the belief stores it: its number, 0 where it has none."""
    try:
        return int(float(level)) if level is not None else 0
    except ValueError:
        return 0


# "find the X", "where is my X", "look for a X": the words name a thing to look for.
_FIND = re.compile(
    r"\b(?:find|locate|look(?:ing)?\s+for|search(?:ing)?\s+for|where(?:'s|\s+is|\s+are)|"
    r"bring\s+me\s+to)\s+(?:me\s+)?(?:the\s+|a\s+|an\s+|my\s+|our\s+|some\s+)?"
    r"(?P<what>[a-z][a-z' -]*?)\s*(?=[.,;:!?]|$|\s+(?:in|on|at|near|please)\b)",
    re.IGNORECASE,
)
_FIND_WORDS = 4
# Evidence that the words name the area itself ("the kitchen"): then it is a place goal.
_AREA_NAMED = frozenset({"name", "id", "word"})


@lru_cache(maxsize=1)
def _object_words() -> dict[tuple[str, ...], str]:
    """Every object name the package knows (object classes, the prior), by its stemmed words."""
    names = set(object_classes()) | {o for e in default_prior().entries for o in e.objects}
    names.discard("object")
    return {tuple(query_stems(n)): n for n in names if query_stems(n)}


def object_asked(m: OsmAGMap, query: str, grounding: Grounding | None = None) -> str | None:
    """The object ``query`` asks for when the dispatcher's map does not place it, else None.

    None when the words ground to a mapped object (the route goes straight to it). Otherwise
    the longest known object name in the words ("microwave" in "heat my lunch in the
    microwave"); else, unless the words name an area ("find the kitchen"), what follows "find
    the", "where is my", "look for a" (up to four words): "find the umbrella stand" asks for an
    ``umbrella stand``.
    ``grounding``: the words grounded on ``m`` already (grounded here when not given).
    """
    g = grounding if grounding is not None else ground(m, query)
    if g.place is not None and g.place.kind == "object":
        return None
    stems = query_stems(query)
    best: tuple[int, str] | None = None
    for words, name in _object_words().items():
        n = len(words)
        hit = any(tuple(stems[i : i + n]) == words for i in range(len(stems) - n + 1))
        if hit and (best is None or n > best[0]):
            best = (n, name)
    if best is not None:
        # A mapped object is never searched for: the words went to the area they name, beside it.
        placed = {name.casefold() for name in m.object_index}
        return None if best[1].casefold() in placed else best[1]
    if named_areas(g):
        return None
    mt = _FIND.search(query)
    what = mt.group("what").strip().casefold() if mt else ""
    return what if what and len(what.split()) <= _FIND_WORDS else None


def named_areas(g: Grounding) -> list[str]:
    """The areas the words name themselves ("the kitchen"), best first."""
    return [
        c.place.area_id for c in g.candidates if any(e.source in _AREA_NAMED for e in c.evidence)
    ]


def record_found(
    planner: Planner, name: str, area: Area, res: SearchResult
) -> tuple[float, float, str | None] | None:
    """Write a found object into the planner's belief; its position, None when not found."""
    d = res.detection
    if res.status != "found" or d is None or d.x is None or d.y is None:
        return None
    planner.belief.see_object(
        name,
        area.id,
        d.x,
        d.y,
        level_number(area.level),
        evidence=f"seen searching {area.label} ({res.detections} sightings)",
        confidence=d.confidence,
    )
    return (d.x, d.y, area.level)


def search_candidates(m: OsmAGMap, planner: Planner, start: Pose, name: str) -> list[str]:
    """Rooms to search for ``name``: the prior's candidates, then every other room, nearest first.

    Structures (a floor's outline) are never searched; corridors are, last among equals.
    """
    cost = route_cost_from(planner, (start.x, start.y, start.level))
    g = ground(m, name, route_cost=cost)
    ranked = [c.place.area_id for c in rank_by_cost(g.candidates) if c.cost_m is not None]
    order = list(dict.fromkeys(a for a in ranked if a in m.areas))
    rest = [
        a.id
        for a in m.leaf_areas()
        if a.id not in order and a.area_type != "structure" and cost(a.id) is not None
    ]
    rest.sort(key=lambda a: (cost(a) or 0.0, a))
    return order + rest
