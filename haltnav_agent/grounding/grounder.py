"""The one grounder: a text (or a point) to a :class:`Place`, with ranked candidates and evidence.

Every entry point grounds through here: ``run --goal`` and ``--from``, ``plan --from/--to``, the
navigation tools, MCP, ``NavSession`` and ``chat``. Stages run in a fixed order and the first
that matches decides: a point ``x,y[,level]``, an area id, an area name (``NAME@LEVEL`` where a
name repeats across floors), then a phrase (an object named in it, room words and synonyms).
Grounding never raises for what a person typed: the result says ``resolved``, ``ambiguous`` or
``unknown`` with a message, and :meth:`Grounding.require` turns that into the map errors for
callers that must have a place.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

from haltnav_agent.errors import AmbiguousArea, UnknownArea, UserError
from haltnav_agent.grounding.place import Place
from haltnav_agent.grounding.words import normalise, query_words, word_evidence
from haltnav_agent.osmag.model import Area, OsmAGMap

__all__ = [
    "Candidate",
    "Evidence",
    "GroundStatus",
    "Grounding",
    "Problem",
    "ground",
    "ground_area",
    "ground_point",
    "RouteCost",
]

GroundStatus = Literal["resolved", "ambiguous", "unknown"]
Problem = Literal["empty", "bad_point", "no_level", "structure", "no_match"]

_POINT = re.compile(
    r"^\s*\(?\s*(?P<x>[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*,\s*"
    r"(?P<y>[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*(?:,\s*(?P<level>[^,()\s]+)\s*)?\)?\s*$"
)

# Weights of the exact stages; only their order matters (a stage's candidates compete alone).
ID_WEIGHT = 10.0
NAME_WEIGHT = 8.0
OBJECT_WEIGHT = 3.0
POINT_WEIGHT = 1.0


@dataclass(frozen=True)
class Evidence:
    """One reason a candidate matches.

    Attributes:
        source: What matched: ``point``, ``near``, ``id``, ``name``, ``object``, ``word`` or
            ``synonym`` (later sources add their own names).
        detail: The matched word, name or object, or the geometry, for people.
        weight: Its contribution to the candidate's score.
    """

    source: str
    detail: str
    weight: float


@dataclass(frozen=True)
class Candidate:
    """A place the query may mean, with why.

    Attributes:
        place: The place.
        score: The sum of the evidence weights; candidates are ranked by it.
        evidence: The reasons, in the order they were found.
        cost_m: The route cost from the robot to the place in metres, when the caller gave a
            ``route_cost``; ``None`` when unknown or unreachable.
    """

    place: Place
    score: float
    evidence: tuple[Evidence, ...]
    cost_m: float | None = None


@dataclass(frozen=True)
class Grounding:
    """The outcome of grounding a query.

    Attributes:
        status: ``resolved`` (``place`` is set), ``ambiguous`` (the best candidates tie) or
            ``unknown`` (nothing matches, or the query cannot name a place).
        query: The query as given, without surrounding blanks.
        place: The grounded place, when resolved.
        candidates: Every candidate, best first (ties keep map order).
        message: A sentence for people and LLMs.
        problem: Why an unknown query failed (``empty``, ``bad_point``, ``no_level``,
            ``structure`` or ``no_match``).
    """

    status: GroundStatus
    query: str
    place: Place | None = None
    candidates: tuple[Candidate, ...] = ()
    message: str = ""
    problem: Problem | None = None

    @property
    def top(self) -> tuple[Candidate, ...]:
        """The best-scoring candidates (several when ambiguous)."""
        if not self.candidates:
            return ()
        best = self.candidates[0].score
        return tuple(c for c in self.candidates if c.score == best)

    def picked(self, candidate: Candidate) -> Grounding:
        """This grounding resolved to ``candidate`` (a person or a model chose among them)."""
        return replace(
            self,
            status="resolved",
            place=candidate.place,
            message=f"chosen: {candidate.place.name}",
        )

    def any_holder(self) -> Place | None:
        """One place for "any of these": the tied holders of one object (the planner picks).

        ``None`` unless the best candidates are all the same object in different areas.
        """
        top = self.top
        objs = {c.place.object_name for c in top}
        if len(top) < 2 or len(objs) != 1 or None in objs:
            return None
        first = top[0].place
        return Place(
            "object",
            first.text,
            tuple(c.place.area_id for c in top),
            None,
            first.level,
            first.object_name,
            first.name,
        )

    def require(self, *, any_holder: bool = False) -> Place:
        """The place, or the error that says why there is none.

        Args:
            any_holder: Accept an object several areas hold as one place (for routes, which
                take the nearest holder) instead of reporting it ambiguous.

        Raises:
            UserError: The query is empty, a coordinate is not finite, or it names a structure.
            AmbiguousArea: The best candidates tie.
            UnknownArea: Nothing on the map matches.
        """
        if self.place is not None:
            return self.place
        if self.status == "ambiguous":
            merged = self.any_holder() if any_holder else None
            if merged is not None:
                return merged
            raise AmbiguousArea(self.message, candidates=tuple(c.place.area_id for c in self.top))
        if self.problem in ("empty", "bad_point", "structure"):
            raise UserError(self.message)
        raise UnknownArea(self.message, element_id=self.query.strip())


def _describe(places: list[Place]) -> str:
    return ", ".join(f"{p.name} (level {p.level})" for p in places)


def _unknown(query: str, problem: Problem, message: str) -> Grounding:
    return Grounding("unknown", query, message=message, problem=problem)


def _ranked(query: str, cands: list[Candidate], tie_message: str, resolved: str) -> Grounding:
    ranked = tuple(sorted(cands, key=lambda c: -c.score))  # stable: ties keep map order
    top = [c for c in ranked if c.score == ranked[0].score]
    if len(top) == 1:
        return Grounding("resolved", query, top[0].place, ranked, resolved)
    return Grounding("ambiguous", query, None, ranked, tie_message)


# ---- points -----------------------------------------------------------------------------------


def _seg_dist(x: float, y: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 == 0 else max(0.0, min(1.0, ((x - a[0]) * dx + (y - a[1]) * dy) / n2))
    return math.hypot(x - a[0] - t * dx, y - a[1] - t * dy)


def _nearest_area(
    m: OsmAGMap, x: float, y: float, level: str | None, tolerance_m: float
) -> tuple[float, Area] | None:
    best: tuple[float, Area] | None = None
    for aid in m.leaf_ids:
        a = m.areas[aid]
        if level is not None and a.level is not None and a.level != level:
            continue
        x0, y0, x1, y1 = a.bounds
        if (
            x < x0 - tolerance_m
            or x > x1 + tolerance_m
            or y < y0 - tolerance_m
            or y > y1 + tolerance_m
        ):
            continue
        pts = a.polygon
        d = min(_seg_dist(x, y, pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts)))
        if d <= tolerance_m and (best is None or d < best[0]):
            best = (d, a)
    return best


def ground_point(
    m: OsmAGMap,
    x: float,
    y: float,
    level: str | None = None,
    *,
    tolerance_m: float = 0.5,
    query: str | None = None,
) -> Grounding:
    """Ground a point; ``level`` may be omitted where only one level has an area there.

    A point within ``tolerance_m`` of a leaf area's boundary (a pose on a door line) is taken
    to lie in the nearest such area.
    """
    text = f"{x:g},{y:g}" + (f",{level}" if level is not None else "")
    q = text if query is None else query
    if not (math.isfinite(x) and math.isfinite(y)):
        return _unknown(
            q, "bad_point", f"point ({x}, {y}) has a coordinate that is not a finite number"
        )
    if level is not None and m.levels and level not in m.levels:
        return _unknown(
            q,
            "no_level",
            f"point {text}: the map has no level {level!r} (levels: {', '.join(m.levels)})",
        )

    def cand(a: Area, ev: Evidence) -> Candidate:
        lvl = level if level is not None else a.level
        return Candidate(
            Place("point", text, (a.id,), (x, y), lvl, None, a.label), ev.weight, (ev,)
        )

    if level is None:
        hits = {a.level: a for a in (m.area_at(x, y, lv) for lv in m.levels or (None,)) if a}
        if len(hits) > 1:
            cands = tuple(
                cand(a, Evidence("point", f"inside {a.label}", POINT_WEIGHT)) for a in hits.values()
            )
            levels = ", ".join(sorted(map(str, hits)))
            message = f"point {text} lies in areas on levels {levels}; add the level as x,y,level"
            return Grounding("ambiguous", q, None, cands, message)
        area = next(iter(hits.values()), None)
    else:
        area = m.area_at(x, y, level)
    if area is not None:
        c = cand(area, Evidence("point", f"inside {area.label}", POINT_WEIGHT))
    else:
        # A robot pose on a door line or a wall lies just outside every polygon: take the
        # nearest leaf area on that level if it is close.
        near = _nearest_area(m, x, y, level, tolerance_m)
        if near is None:
            return _unknown(q, "no_match", f"point {text} is not inside any area of the map")
        d, area = near
        c = cand(area, Evidence("near", f"{d:.2f} m outside {area.label}", POINT_WEIGHT))
    return Grounding("resolved", q, c.place, (c,), f"point ({x:.1f}, {y:.1f}) in {area.label}")


# ---- areas, names, phrases --------------------------------------------------------------------


def ground_area(m: OsmAGMap, area_id: str, text: str | None = None) -> Grounding:
    """Ground a known area id (``unknown`` for a structure, which contains other areas)."""
    a = m.area(area_id)
    return _area_grounding(m, a, text or a.label, Evidence("id", a.id, ID_WEIGHT))


def _area_grounding(m: OsmAGMap, a: Area, query: str, ev: Evidence) -> Grounding:
    kids = m.children(a.id)
    if kids:
        some = ", ".join(sorted(m.areas[k].label for k in kids)[:5])
        return _unknown(
            query,
            "structure",
            f"area {a.label!r} is a structure containing {len(kids)} areas; "
            f"name one of them (e.g. {some})",
        )
    place = Place("area", query, (a.id,), None, a.level, None, a.label)
    return Grounding(
        "resolved", query, place, (Candidate(place, ev.weight, (ev,)),), f"area {a.label}"
    )


def _phrase(m: OsmAGMap, query: str, ref: str, level: str | None) -> Grounding:
    words = query_words(ref)
    if not words:
        return _unknown(query, "no_match", f"no room or object in {query!r}")
    leaves = [a for a in m.leaf_areas() if level is None or a.level == level]
    leaf_ids = {a.id for a in leaves}
    scored: dict[str, list[Evidence]] = {}
    for a in leaves:
        ev = [Evidence(src, w, wt) for src, w, wt in word_evidence(words, a)]
        if ev:
            scored[a.id] = ev
    # An object named in the query, longest name first ("coffee machine" before "machine");
    # the other words then pick among the rooms holding one ("the fridge in the kitchen").
    low = normalise(ref)
    for name, holders in sorted(m.object_index.items(), key=lambda kv: -len(kv[0])):
        norm = normalise(name)
        held = [h for h in holders if h in leaf_ids]
        if not (norm and held and re.search(rf"\b{re.escape(norm)}\b", low)):
            continue
        cands = []
        for aid in held:
            a = m.areas[aid]
            ev = [Evidence("object", name, OBJECT_WEIGHT), *scored.get(aid, [])]
            place = Place("object", query, (aid,), None, a.level, name, a.label)
            cands.append(Candidate(place, sum(e.weight for e in ev), tuple(ev)))
        top = [c.place for c in cands if c.score == max(x.score for x in cands)]
        return _ranked(
            query,
            cands,
            f"there is a {name} in {_describe(top)}; which one?",
            f"{name} in {top[0].name}",
        )
    if not scored:
        names = {a.name for a in m.areas.values() if a.name} | set(m.object_index)
        close = difflib.get_close_matches(ref, sorted(names), n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        return _unknown(
            query,
            "no_match",
            f"nothing on the map matches {query!r}; name a room or an object in a room{hint}",
        )
    cands = []
    for aid, ev in scored.items():
        a = m.areas[aid]
        place = Place("area", query, (aid,), None, a.level, None, a.label)
        cands.append(Candidate(place, sum(e.weight for e in ev), tuple(ev)))
    best = max(c.score for c in cands)
    top = [c.place for c in cands if c.score == best]
    return _ranked(
        query, cands, f"{query!r} matches {_describe(top)}; which one?", f"area {top[0].name}"
    )


RouteCost = Callable[[str], "float | None"]
"""Route cost in metres from the robot to an area id; ``None`` where it cannot be reached."""


def _with_costs(g: Grounding, route_cost: RouteCost | None) -> Grounding:
    if route_cost is None or not g.candidates:
        return g
    cands = tuple(replace(c, cost_m=route_cost(c.place.area_id)) for c in g.candidates)
    return replace(g, candidates=cands)


def ground(
    m: OsmAGMap,
    query: str,
    *,
    tolerance_m: float = 0.5,
    route_cost: RouteCost | None = None,
) -> Grounding:
    """Ground ``query`` in the map.

    Args:
        m: The map.
        query: A point ``x,y[,level]`` (parentheses allowed), an area id, an area name
            (``NAME@LEVEL`` where a name repeats across floors), an object name, or a phrase
            such as "the fridge in the kitchen" or "take me to the restroom".
        tolerance_m: How far outside every polygon a point may lie and still ground to the
            nearest area.
        route_cost: Route cost from the robot to an area id; when given, each candidate
            carries its ``cost_m``.
    """
    return _with_costs(_ground(m, query, tolerance_m), route_cost)


def _ground(m: OsmAGMap, query: str, tolerance_m: float) -> Grounding:
    raw = query.strip()
    if not raw:
        return _unknown(
            query, "empty", "empty place: give an area name or id, an object name, or x,y[,level]"
        )
    mt = _POINT.match(raw)
    if mt:
        x, y = float(mt["x"]), float(mt["y"])
        return ground_point(m, x, y, mt["level"], tolerance_m=tolerance_m, query=raw)
    level = None
    ref = raw
    if "@" in raw and raw not in m.areas and raw not in m.duplicates:
        ref, _, level = raw.rpartition("@")
        ref, level = ref.strip(), level.strip()
    # A duplicate's id stands for the kept copy, as everywhere in the map model.
    area: Area | None = m.area(ref) if ref in m.areas or ref in m.duplicates else None
    ev = Evidence("id", ref, ID_WEIGHT)
    if area is None:
        named = m.areas_named(ref, level)
        if len(named) > 1:
            cands = [
                Candidate(
                    Place("area", raw, (a.id,), None, a.level, None, a.label),
                    NAME_WEIGHT,
                    (Evidence("name", a.name or a.id, NAME_WEIGHT),),
                )
                for a in named
            ]
            levels = ", ".join(sorted({str(a.level) for a in named}))
            return Grounding(
                "ambiguous", raw, None, tuple(cands),
                f"{len(named)} areas are named {ref!r} (levels {levels}); give an id or a level",
            )  # fmt: skip
        if named:
            area, ev = named[0], Evidence("name", named[0].name or ref, NAME_WEIGHT)
    if area is not None:
        if level is not None and area.level != level:
            return _unknown(raw, "no_match", f"no area {ref!r} on level {level!r}")
        return _area_grounding(m, area, raw, ev)
    return _phrase(m, raw, ref, level)
