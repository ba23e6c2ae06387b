"""Grounding accuracy on a labelled goal set: requests as people say them, by category.

A goal set is JSON Lines, one request per line::

    {"map": "school", "from": "Classroom 3", "text": "where can I wash my hands",
     "category": "activity", "expect": ["Toilets"]}

``expect`` lists the acceptable answers as area names (``NAME@LEVEL`` where a name repeats);
``status`` (default ``resolved``) may say ``ambiguous``, where asking back is the right answer
(then the tied candidates must all be acceptable). The robot stands at ``from``, so generic
facilities resolve to the nearest by route cost. The set shipped in ``maps/grounding/`` was
labelled by hand from the floor plans, after the prior was written.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from haltnav_agent.errors import HaltnavError, UserError
from haltnav_agent.grounding import Grounding, Ranker
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning.planner import Planner
from haltnav_agent.planning.route_cost import ground_from
from haltnav_agent.resources import bundled_map, maps_dir

__all__ = [
    "CATEGORIES",
    "GoalItem",
    "GoalResult",
    "GroundingEval",
    "default_goal_set",
    "evaluate_grounding",
    "load_goal_set",
]

CATEGORIES = ("name", "synonym", "activity", "object", "level")


@dataclass(frozen=True)
class GoalItem:
    """One labelled request.

    Attributes:
        map: A bundled map's stem or a path (relative to the goal set's folder).
        start: Where the robot is (``from`` in the file).
        text: The request.
        category: ``name``, ``synonym``, ``activity``, ``object`` or ``level``.
        expect: Acceptable areas, as names or ``NAME@LEVEL``.
        status: The right outcome, ``resolved`` or ``ambiguous``.
        line: The line in the file.
    """

    map: str
    start: str
    text: str
    category: str
    expect: tuple[str, ...]
    status: str = "resolved"
    line: int = 0


@dataclass(frozen=True)
class GoalResult:
    """One request's outcome.

    Attributes:
        item: The request.
        ok: Whether the grounding is right.
        status: The grounding's status.
        got: The grounded area (``NAME@LEVEL``), or the tied candidates when ambiguous.
        message: The grounding's message.
    """

    item: GoalItem
    ok: bool
    status: str
    got: tuple[str, ...]
    message: str


@dataclass(frozen=True)
class GroundingEval:
    """Accuracy over a goal set.

    Attributes:
        status: ``ok`` when every request was graded.
        results: Per request, in file order.
        ranker: The ranker's name, or ``offline``.
    """

    status: str
    results: tuple[GoalResult, ...]
    ranker: str = "offline"

    @property
    def accuracy(self) -> float:
        """The share of requests grounded right."""
        return sum(r.ok for r in self.results) / len(self.results) if self.results else 0.0

    def category_accuracy(self) -> dict[str, float]:
        """Accuracy per category (only the categories present)."""
        out = {}
        for cat in (
            *CATEGORIES,
            *sorted({r.item.category for r in self.results} - set(CATEGORIES)),
        ):
            rs = [r for r in self.results if r.item.category == cat]
            if rs:
                out[cat] = sum(r.ok for r in rs) / len(rs)
        return out

    def table(self) -> str:
        """A Markdown table: category, requests, right, accuracy; then the total."""
        rows = ["| category | requests | right | accuracy |", "| --- | ---: | ---: | ---: |"]
        for cat, acc in self.category_accuracy().items():
            rs = [r for r in self.results if r.item.category == cat]
            rows.append(f"| {cat} | {len(rs)} | {sum(r.ok for r in rs)} | {acc:.1%} |")
        n = len(self.results)
        rows.append(f"| **all** | {n} | {sum(r.ok for r in self.results)} | {self.accuracy:.1%} |")
        return "\n".join(rows)

    def to_json(self) -> dict[str, Any]:
        """Figures and the wrong answers, for ``--json``."""
        return {
            "status": self.status,
            "ranker": self.ranker,
            "requests": len(self.results),
            "accuracy": round(self.accuracy, 4),
            "by_category": {k: round(v, 4) for k, v in self.category_accuracy().items()},
            "wrong": [
                {
                    "map": r.item.map,
                    "from": r.item.start,
                    "text": r.item.text,
                    "category": r.item.category,
                    "expect": list(r.item.expect),
                    "status": r.status,
                    "got": list(r.got),
                    "message": r.message,
                }
                for r in self.results
                if not r.ok
            ],
        }


def default_goal_set() -> Path:
    """The goal set shipped with the descriptive maps."""
    return maps_dir() / "grounding" / "goals.jsonl"


def load_goal_set(path: str | Path) -> list[GoalItem]:
    """Read a goal set.

    Raises:
        UserError: The file cannot be read, or a line is not a request (the message names
            the file and line and says which field is wrong).
    """
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise UserError(f"cannot read goal set {p}: {exc}") from exc
    items = []
    for n, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        where = f"{p}:{n}"
        try:
            d = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise UserError(f"{where}: not JSON ({exc.msg})") from exc
        if not isinstance(d, dict):
            raise UserError(f"{where}: each line must be a JSON object")
        missing = [k for k in ("map", "from", "text", "category", "expect") if k not in d]
        if missing:
            raise UserError(f"{where}: missing {', '.join(missing)}")
        expect = d["expect"]
        if isinstance(expect, str):
            expect = [expect]
        if not expect or not all(isinstance(e, str) for e in expect):
            raise UserError(f"{where}: expect must be an area name or a list of them")
        status = d.get("status", "resolved")
        if status not in ("resolved", "ambiguous"):
            raise UserError(f"{where}: status must be resolved or ambiguous, not {status!r}")
        items.append(
            GoalItem(
                str(d["map"]),
                str(d["from"]),
                str(d["text"]),
                str(d["category"]),
                tuple(expect),
                status,
                n,
            )
        )
    if not items:
        raise UserError(f"goal set {p} has no requests")
    return items


def _label(m: OsmAGMap, area_id: str) -> str:
    a = m.areas[area_id]
    return f"{a.label}@{a.level}" if a.level is not None else a.label


def _accepts(expect: Sequence[str], got: str) -> bool:
    name, _, level = got.rpartition("@")
    for e in expect:
        if "@" in e:
            if e.casefold() == got.casefold():
                return True
        elif e.casefold() == (name or got).casefold():
            return True
    return False


def _grade(m: OsmAGMap, item: GoalItem, g: Grounding) -> GoalResult:
    got: tuple[str, ...]
    if g.status == "resolved" and g.place is not None:
        got = (_label(m, g.place.area_id),)
        ok = item.status == "resolved" and _accepts(item.expect, got[0])
    elif g.status == "ambiguous":
        got = tuple(_label(m, c.place.area_id) for c in g.top)
        ok = item.status == "ambiguous" and all(_accepts(item.expect, x) for x in got)
    else:
        got, ok = (), False
    return GoalResult(item, ok, g.status, got, g.message)


def evaluate_grounding(
    items: Iterable[GoalItem],
    *,
    base_dir: str | Path | None = None,
    ranker: Ranker | None = None,
    ranker_name: str = "offline",
    **options: Any,
) -> GroundingEval:
    """Ground every request from its start and grade it.

    Args:
        items: The requests.
        base_dir: Where relative map paths are found (the goal set's folder).
        ranker: An optional likelihood ranker.
        ranker_name: Its name for the report.
        options: Passed to the grounder (``prior``, ``kinds``).

    Raises:
        UserError: A map or a start cannot be found (the message names the request's line).
    """
    planners: dict[str, Planner] = {}
    results = []
    for item in items:
        if item.map not in planners:
            ref = Path(base_dir) / item.map if base_dir is not None else Path(item.map)
            path = ref if ref.suffix == ".osm" and ref.is_file() else bundled_map(item.map)
            planners[item.map] = Planner(load_map(path))
        planner = planners[item.map]
        try:
            g = ground_from(planner, item.text, item.start, ranker=ranker, **options)
        except HaltnavError as exc:
            raise UserError(f"goal set line {item.line} ({item.map}): {exc}") from exc
        results.append(_grade(planner.map, item, g))
    return GroundingEval("ok", tuple(results), ranker_name)
