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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Literal

from haltnav_agent.errors import AmbiguousArea, UnknownArea, UserError
from haltnav_agent.grounding.levels import parse_level
from haltnav_agent.grounding.place import Place
from haltnav_agent.grounding.prior import Cue, Prior, default_prior, query_stems
from haltnav_agent.grounding.rank import LM_WEIGHT, Ranker
from haltnav_agent.grounding.words import normalise, query_words, word_evidence
from haltnav_agent.osmag.kinds import (
    AreaKind,
    KindTable,
    area_kinds,
    default_kinds,
    name_parts,
    stem,
)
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
# The phrase stage: the query names the room's kind ("restroom" for a room coded WR), or a need
# the prior links to it (weighted by the prior's 0..1 weight).
KIND_WEIGHT = 2.0
# Below a word: what a name says outright beats what common sense infers.
PRIOR_WEIGHT = 1.5
# Instances of a facility this close in route cost, on different floors, are a real choice.
NEAR_EQUAL_M = 3.0
NEAR_EQUAL_FRACTION = 0.15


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
        kind: The area's room kind (``toilet``, ``meeting_room``; see
            :mod:`haltnav_agent.osmag.kinds`), where the phrase stage read it.
    """

    place: Place
    score: float
    evidence: tuple[Evidence, ...]
    cost_m: float | None = None
    kind: str | None = None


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
        interchangeable: The best candidates are instances of one facility (any will do): the
            nearest is taken where route costs are known, and routes may take any of them.
    """

    status: GroundStatus
    query: str
    place: Place | None = None
    candidates: tuple[Candidate, ...] = ()
    message: str = ""
    problem: Problem | None = None
    interchangeable: bool = False

    @property
    def top(self) -> tuple[Candidate, ...]:
        """The best-scoring candidates (several when ambiguous)."""
        if not self.candidates:
            return ()
        best = self.candidates[0].score
        return tuple(c for c in self.candidates if c.score == best)

    def to_json(self) -> dict[str, object]:
        """The grounding as ``haltnav ground --json`` prints it.

        ``{"status", "goal": {"area", "name", "object", "level"} | null, "message",
        "candidates": [{"area", "name", "level", "score", "cost_m", "why"}, ...]}``.
        """
        p = self.place
        goal = (
            None
            if p is None
            else {"area": p.area_id, "name": p.name, "object": p.object_name, "level": p.level}
        )
        return {
            "status": self.status,
            "goal": goal,
            "message": self.message,
            "candidates": [
                {
                    "area": c.place.area_id,
                    "name": c.place.name,
                    "level": c.place.level,
                    "score": c.score,
                    "cost_m": None if c.cost_m is None else round(c.cost_m, 2),
                    "why": "; ".join(f"{e.source}: {e.detail}" for e in c.evidence),
                }
                for c in self.candidates
            ],
        }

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

        ``None`` unless the best candidates are all the same object in different areas, or
        instances of one facility.
        """
        top = self.top
        objs = {c.place.object_name for c in top}
        if len(top) < 2 or len(objs) != 1 or (None in objs and not self.interchangeable):
            return None
        first = top[0].place
        return Place(
            first.kind,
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


@dataclass(frozen=True)
class _Opts:
    """What the phrase stage needs besides the map and the words."""

    cost: Callable[[str], float | None] | None
    here: str | None
    prior: Prior
    kinds: KindTable
    ranker: Ranker | None


def _level_word(level: str | None, here_level: str | None) -> str:
    if level is None:
        return ""
    return "on this floor" if level == here_level else f"on level {level}"


def _decide(
    m: OsmAGMap,
    query: str,
    cands: list[Candidate],
    o: _Opts,
    what: str,
    other: bool,
) -> Grounding:
    """Rank candidates; among equals, the nearest of a generic facility, else ask back."""
    cands = [replace(c, cost_m=o.cost(c.place.area_id)) if o.cost else c for c in cands]
    ranked = sorted(cands, key=lambda c: -c.score)  # stable: ties keep map order
    top = [c for c in ranked if c.score == ranked[0].score]
    here_level = m.areas[o.here].level if o.here is not None and o.here in m.areas else None
    if other and len(top) > 1:
        # "The other meeting room": not the one the robot is in (or, failing that, the nearest).
        drop = next((c for c in top if c.place.area_id == o.here), None)
        if drop is None and o.cost is not None:
            costed = [c for c in top if c.cost_m is not None]
            drop = min(costed, key=lambda c: c.cost_m or 0.0) if costed else None
        if drop is not None:
            ranked = [c for c in ranked if c is not drop] + [drop]
            top = [c for c in top if c is not drop]
    if len(top) == 1:
        c = top[0]
        return Grounding("resolved", query, c.place, tuple(ranked), _why(c, what))
    objs = {c.place.object_name for c in top}
    kinds = {c.kind for c in top}
    same_object = len(objs) == 1 and None not in objs
    # Equal evidence for facilities that all serve the need (a cafe or a dining hall for "I am
    # hungry"): any will do, so the nearest is taken. Named rooms (offices, meeting rooms) are
    # a real choice.
    generic = same_object or all(o.kinds.is_generic(k or "") for k in kinds)
    first_kind = top[0].kind or ""
    label = (
        (next(iter(objs)) or "") if same_object else o.kinds.label(first_kind) if generic else ""
    )
    if generic and o.cost is not None:
        # Equal costs: the instance on the robot's floor (one shaft's stairs on two levels).
        reach = sorted(
            (c for c in top if c.cost_m is not None),
            key=lambda c: (c.cost_m or 0.0, c.place.level != here_level),
        )
        rest = [c for c in ranked if c not in reach]
        if not reach:
            return _choice(
                query,
                ranked,
                f"{len(top)} places match {query!r} ({_describe([c.place for c in top])}) "
                "but none can be reached from here",
            )
        best = reach[0]
        ordered = (*reach, *rest)
        if len(reach) > 1:
            nxt = reach[1]
            c0, c1 = best.cost_m or 0.0, nxt.cost_m or 0.0
            # A real choice: another facility (not the same shaft) on another floor.
            if (
                c1 - c0 <= max(NEAR_EQUAL_M, NEAR_EQUAL_FRACTION * c0)
                and nxt.place.level != best.place.level
                and nxt.place.name != best.place.name
            ):
                return _choice(
                    query,
                    ordered,
                    f"two {_plural(label)} are about as near: {best.place.name} ({c0:.0f} m, "
                    f"{_level_word(best.place.level, here_level)}) and {nxt.place.name} "
                    f"({c1:.0f} m, {_level_word(nxt.place.level, here_level)}); which one?",
                )
        others = "; ".join(f"{c.place.name} {c.cost_m:.0f} m" for c in reach[1:4])
        msg = (
            f"the nearest {label}, {best.place.name}, {best.cost_m:.0f} m, "
            f"{_level_word(best.place.level, here_level)}"
            + (f" (others: {others})" if others else "")
        )
        return Grounding("resolved", query, best.place, ordered, msg, interchangeable=True)
    if generic:
        return _choice(
            query,
            ranked,
            f"{len(top)} {_plural(label)} match {query!r}: {_describe([c.place for c in top])}; "
            "say which one (with a start, the nearest is taken)",
        )
    return _ask(
        query,
        ranked,
        f"{query!r} matches {_describe([c.place for c in top])}; which one?",
    )


def _ask(query: str, cands: Sequence[Candidate], message: str) -> Grounding:
    """Ambiguous: the person must say which (named rooms, equal evidence)."""
    return Grounding("ambiguous", query, None, tuple(cands), message)


def _choice(query: str, cands: Sequence[Candidate], message: str) -> Grounding:
    """Ambiguous among places that all serve (any will do; a start would pick the nearest)."""
    return Grounding("ambiguous", query, None, tuple(cands), message, interchangeable=True)


def _plural(word: str) -> str:
    return (
        word if word.endswith("s") else f"{word}es" if word.endswith(("sh", "ch")) else f"{word}s"
    )


def _why(c: Candidate, what: str) -> str:
    if c.place.object_name:
        return f"{c.place.object_name} in {c.place.name}"
    if what:
        return f"area {c.place.name} ({what})"
    return f"area {c.place.name}"


def _phrase(m: OsmAGMap, query: str, ref: str, level: str | None, o: _Opts) -> Grounding:
    here_level = m.areas[o.here].level if o.here is not None and o.here in m.areas else None
    lref = parse_level(ref, m.levels, here_level)
    if lref.missing:
        return _unknown(
            query,
            "no_level",
            f"{query!r}: the map has no {lref.phrase} (levels: {', '.join(m.levels)})",
        )
    level = level or lref.level
    text = lref.text
    words = query_words(text)
    stems = query_stems(text)
    if not words and level is None:
        return _unknown(query, "no_match", f"no room or object in {query!r}")
    kinds = area_kinds(m, o.kinds)
    leaves = [a for a in m.leaf_areas() if level is None or a.level == level]
    leaf_ids = {a.id for a in leaves}
    where = f" on level {level}" if level is not None else ""
    # An object named in the query, longest name first ("coffee machine" before "machine");
    # the other words then pick among the rooms holding one ("the fridge in the kitchen").
    low = normalise(text)
    for name, holders in sorted(m.object_index.items(), key=lambda kv: -len(kv[0])):
        norm = normalise(name)
        held = [h for h in holders if h in leaf_ids]
        if not (norm and held and re.search(rf"\b{re.escape(norm)}\b", low)):
            continue
        cands = []
        for aid in held:
            a = m.areas[aid]
            ev = [
                Evidence("object", name, OBJECT_WEIGHT),
                *(Evidence(src, w, wt) for src, w, wt in word_evidence(words, a, o.kinds)),
            ]
            place = Place("object", query, (aid,), None, a.level, name, a.label)
            cands.append(_cand(place, ev, kinds[aid].kind))
        return _decide(m, query, cands, o, "", lref.other)
    direct = o.kinds.kinds_named(stems)
    cues = o.prior.cues_in(stems)
    # A kind the map lacks ("the canteen" where there is only a cafe) stands for the needs it
    # serves, so the places that serve them too are found.
    present = {kinds[a.id].kind for a in leaves}
    cues += o.prior.cues_for_kinds(
        {k: phrase for k, (_, phrase) in direct.items() if k not in present}, cues
    )
    scored: list[Candidate] = []
    for a in leaves:
        ev = [Evidence(src, w, wt) for src, w, wt in word_evidence(words, a, o.kinds)]
        k = kinds[a.id].kind
        if k in direct:
            # A kind named in several words ("nurse's office") weighs as that many words.
            n, phrase = direct[k]
            ev.append(Evidence("kind", f"{phrase} -> {o.kinds.label(k)}", KIND_WEIGHT * n))
            # The need may still pick among rooms of that kind ("somewhere quiet to study").
            ev.extend(_best_prior(cues, a, k, o.kinds, kinds=False))
        else:
            ev.extend(_best_prior(cues, a, k, o.kinds))
        if ev:
            place = Place("area", query, (a.id,), None, a.level, None, a.label)
            scored.append(_cand(place, ev, k))
    if o.ranker is not None:
        scored = _lm_rank(
            text,
            scored,
            leaves,
            o.ranker,
            lambda a: _cand_for(query, a, kinds[a.id]),
        )
    if not scored:
        names = {a.name for a in m.areas.values() if a.name} | set(m.object_index)
        close = difflib.get_close_matches(ref, sorted(names), n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        return _unknown(
            query,
            "no_match",
            f"nothing on the map{where} matches {query!r}; name a room or an object in a room"
            + hint,
        )
    what = ", ".join(
        dict.fromkeys(e.detail for e in max(scored, key=lambda c: c.score).evidence
                      if e.source in ("kind", "prior"))
    )  # fmt: skip
    return _decide(m, query, scored, o, what, lref.other)


def _cand_for(query: str, a: Area, k: AreaKind) -> Candidate:
    return Candidate(
        Place("area", query, (a.id,), None, a.level, None, a.label), 0.0, (), kind=k.kind
    )


def _cand(place: Place, ev: list[Evidence], kind: str) -> Candidate:
    # Rounded so that equal evidence ties exactly whatever order the weights were added in.
    return Candidate(place, round(sum(e.weight for e in ev), 6), tuple(ev), kind=kind)


def _best_prior(
    cues: list[Cue], a: Area, kind: str, table: KindTable, *, kinds: bool = True
) -> list[Evidence]:
    """The strongest prior evidence of each sort (kind, name word, object) for one area.

    ``kinds=False`` leaves out the kind sort (for an area whose kind the request names).
    """
    name_stems = {stem(p) for p in name_parts(a.name or "")}
    name_stems |= {m for w in name_stems if (m := table.compound_modifier(w))}
    objects = {o.casefold() for o in a.objects}
    best: dict[str, Evidence] = {}

    def note(sort: str, ev: Evidence) -> None:
        if sort not in best or ev.weight > best[sort].weight:
            best[sort] = ev

    for c in cues:
        w = c.entry.kinds.get(kind) if kinds else None
        if w and w >= c.floor:
            note("kind", Evidence("prior", f"{c.cue} -> {table.label(kind)}", PRIOR_WEIGHT * w))
        for word, w in c.entry.words.items():
            if word in name_stems:
                note(
                    "word", Evidence("prior", f"{c.cue} -> {word!r} in the name", PRIOR_WEIGHT * w)
                )
        for obj, w in c.entry.objects.items():
            if obj in objects:
                note("object", Evidence("prior", f"{c.cue} -> {obj}", PRIOR_WEIGHT * w))
    return list(best.values())


LM_MAX_NAMES = 8
"""The most room names a ranker scores for one request where the offline stages found some."""


def _lm_rank(
    request: str,
    scored: list[Candidate],
    leaves: Sequence[Area],
    ranker: Ranker,
    make: Callable[[Area], Candidate],
) -> list[Candidate]:
    """``scored`` with the ranker's evidence added (all named rooms where ``scored`` is empty).

    Only candidates the ranker could lift to the top are scored (within :data:`LM_WEIGHT`
    of the best). Rooms of one kind get the same weight (their best), so the ranker never
    decides between two restrooms (the route cost's job) or two meeting rooms (the person's).
    """
    if scored:
        best = max(c.score for c in scored)
        near = sorted((c for c in scored if c.score >= best - LM_WEIGHT), key=lambda c: -c.score)
        names = list(dict.fromkeys(c.place.name for c in near))[:LM_MAX_NAMES]
        pool = [c for c in scored if c.place.name in names]
        if len({c.kind if c.kind not in (None, "room") else c.place.name for c in pool}) < 2:
            return scored  # nothing for the ranker to decide
    else:
        pool = [make(a) for a in leaves if a.name and a.area_type == "room" and not a.is_vertical]
        names = list(dict.fromkeys(c.place.name for c in pool))
    if not pool:
        return scored
    raw = list(ranker.score(request, names))
    if len(raw) != len(names):
        raise ValueError(f"ranker gave {len(raw)} scores for {len(names)} names")
    top = max(raw)
    exp = [math.exp(r - top) for r in raw]
    total = sum(exp)
    prob = {n: e / total for n, e in zip(names, exp, strict=True)}
    # One weight per kind: the ranker judges what kind of room serves the request, not which
    # of two meeting rooms (a real choice, asked back) or two restrooms (the nearest).
    by_kind: dict[str, float] = {}
    for c in pool:
        if c.kind and c.kind != "room":
            by_kind[c.kind] = max(by_kind.get(c.kind, 0.0), prob[c.place.name])
    lifted = {}
    for c in pool:
        p = by_kind.get(c.kind or "", prob[c.place.name])
        w = round(LM_WEIGHT * p, 2)
        ev = Evidence("lm", f"p={p:.2f}", w)
        lifted[id(c)] = replace(c, score=round(c.score + w, 6), evidence=(*c.evidence, ev))
    if not scored:
        return list(lifted.values())
    return [lifted.get(id(c), c) for c in scored]


RouteCost = Callable[[str], "float | None"]
"""Route cost in metres from the robot to an area id; ``None`` where it cannot be reached."""


def _with_costs(g: Grounding, route_cost: RouteCost | None) -> Grounding:
    if route_cost is None or not g.candidates:
        return g
    cands = tuple(
        c if c.cost_m is not None else replace(c, cost_m=route_cost(c.place.area_id))
        for c in g.candidates
    )
    return replace(g, candidates=cands)


def ground(
    m: OsmAGMap,
    query: str,
    *,
    tolerance_m: float = 0.5,
    route_cost: RouteCost | None = None,
    here: str | None = None,
    prior: Prior | None = None,
    kinds: KindTable | None = None,
    ranker: Ranker | None = None,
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
            carries its ``cost_m`` and a generic facility ("the toilet") grounds to its
            nearest reachable instance.
        here: The area the robot is in, for "this floor", "upstairs" and "the other ...".
        prior: The commonsense prior (default: the shipped ``prior.toml``).
        kinds: The room-kind vocabulary (default: the shipped ``osmag/kinds.toml``).
        ranker: An optional likelihood ranker (a language model) for the phrase stage.
    """
    cost = _memo(route_cost) if route_cost is not None else None
    opts = _Opts(cost, here, prior or default_prior(), kinds or default_kinds(), ranker)
    return _with_costs(_ground(m, query, tolerance_m, opts), cost)


def _memo(route_cost: RouteCost) -> RouteCost:
    seen: dict[str, float | None] = {}

    def cost(area_id: str) -> float | None:
        if area_id not in seen:
            seen[area_id] = route_cost(area_id)
        return seen[area_id]

    return cost


def _ground(m: OsmAGMap, query: str, tolerance_m: float, opts: _Opts) -> Grounding:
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
    dest = _destination(m, ref, level)
    if dest is not None:
        named = m.areas_named(dest, level)
        if len(named) != 1:
            return _phrase(m, raw, dest, level, opts)
        if _names_object(m, normalise(ref), named[0].id):
            # "... into the guest room, and stop at the ironing board": the object in it.
            return _phrase(m, raw, ref, level, opts)
        return _area_grounding(m, named[0], raw, Evidence("name", dest, NAME_WEIGHT))
    return _phrase(m, raw, ref, level, opts)


# Words before a place that make it one to pass or to leave, not the goal ("go past the A",
# "leave the A", "through the A", "from the A").
_NOT_GOAL = re.compile(
    r"\b(?:past|through|via|by way of|along|avoid|avoiding|without|leave|leaving|from|out of|"
    r"exit|exiting)(?: the| a| an)?\s*$"
)
# What may stand between two places of one list ("the A, the B and the C").
_LIST_JOIN = re.compile(r"^(?:\s|the|and|or|then)*$")


def _destination(m: OsmAGMap, text: str, level: str | None) -> str | None:
    """The goal's name in a route description that names several areas, else ``None``.

    "Go past the A, the B to the C and stop there" names C; "take me to the C through the A"
    names C too: the goal is the last area named that no word marks as one to pass or leave
    (places in one list share their mark). A text naming one area by a code ("go to the
    E1d-F2-03.") names that area: a name with a digit is an identifier, not a description, and
    its words would also match its neighbours' codes. Any other text naming one area is left to
    the phrase stage, which knows kinds, objects and the nearest instance ("the fridge in the
    kitchen", "a meeting room").
    """
    low = normalise(text)
    names: dict[str, str] = {}
    for a in m.leaf_areas():
        if a.name and (level is None or a.level == level):
            n = normalise(a.name)
            # A one-character name ("A", "1") would match articles and numbers in any text.
            if len(n) >= 2 and query_words(n):
                names.setdefault(n, a.name)
    taken = [False] * len(low)
    spans: list[tuple[int, int, str]] = []
    for n in sorted(names, key=len, reverse=True):  # "kitchen 2" before "kitchen"
        for mt in re.finditer(rf"(?<![a-z0-9]){re.escape(n)}(?![a-z0-9])", low):
            if not any(taken[mt.start() : mt.end()]):
                taken[mt.start() : mt.end()] = [True] * (mt.end() - mt.start())
                spans.append((mt.start(), mt.end(), n))
    spans.sort()
    distinct = {n for _, _, n in spans}
    if len(distinct) == 1:
        (n,) = distinct
        return names[n] if _is_code(n) and not _names_object(m, low) else None
    if not distinct:
        return None
    goal: str | None = None
    end, passing = 0, False
    for start, stop, n in spans:
        gap = low[end:start]
        if not _LIST_JOIN.match(gap) or end == 0:
            passing = bool(_NOT_GOAL.search(gap))
        if not passing:
            goal = n
        end = stop
    return names[goal if goal is not None else spans[-1][2]]


def _is_code(name: str) -> bool:
    return any(ch.isdigit() for ch in name)


def _names_object(m: OsmAGMap, low: str, area_id: str | None = None) -> bool:
    """True when the (normalised) text names an object the map places (in ``area_id``)."""
    return any(
        (area_id is None or area_id in holders)
        and (n := normalise(o))
        and re.search(rf"(?<![a-z0-9]){re.escape(n)}(?![a-z0-9])", low)
        for o, holders in m.object_index.items()
    )
