"""Snippet instructions in English, worded by the templates in ``prompts/snippet.txt``.

The file holds two voices. The dispatcher's (``door``, ``opening``, ``stairs``, ``elevator``,
``stairs_level``, ``elevator_level``, ``toward_object``, ``to_object``, ``to_area``) is what the
LLM and the prompt snapshots see; it names areas bare.
The planner's (``route_*``) words fixed-route drives and synthesized data; it names areas with
an article or a kind ("the kitchen", "corridor E1d-F2-COR-01").
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from typing import Literal

from haltnav_agent.osmag.classify import is_corridor, is_door
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage, level_sort_key
from haltnav_agent.osmag.text import area_kind
from haltnav_agent.resources import load_template, render_template

__all__ = ["area_phrase", "phrase_leg", "phrase_snippet", "snippet_templates"]

# Words of letters, optionally numbered at the end: "kitchen", "living room", "bedroom 2".
_PLAIN_NAME = re.compile(r"^[^\W\d_]+(?:['-][^\W\d_]+)*(?: [^\W\d_]+(?:['-][^\W\d_]+)*)*(?: \d+)?$")


@lru_cache(maxsize=32)
def _templates(directory: Path | None) -> tuple[tuple[str, str], ...]:
    out: list[tuple[str, str]] = []
    for line in load_template("snippet.txt", directory).splitlines():
        line = line.strip()
        if not line or line.startswith("#") or "=" not in line:
            continue
        key, _, value = line.partition("=")
        out.append((key.strip(), value.strip()))
    return tuple(out)


def snippet_templates(directory: Path | None = None) -> dict[str, str]:
    """The snippet phrasing templates by case (``door``, ``opening``, ``route_door`` ...)."""
    return dict(_templates(directory))


def _render(case: str, directory: Path | None, **values: object) -> str:
    return render_template(snippet_templates(directory)[case], case, **values)


def _name(m: OsmAGMap, area_id: str) -> str:
    a = m.areas[area_id]
    return (a.name or area_kind(a)).replace("_", " ")


def phrase_snippet(
    m: OsmAGMap,
    from_area: str,
    passage: Passage | None,
    *,
    to_area: str | None = None,
    target: str | None = None,
    directory: Path | None = None,
) -> str:
    """The dispatcher's instruction for one snippet.

    Args:
        m: The map.
        from_area: Where the snippet starts.
        passage: The passage it crosses, or None for the last leg to a goal.
        to_area: The goal area of a last leg.
        target: The object the episode goes to, if any: the last leg goes to it, and every
            other snippet says it is on the way there.
        directory: Another prompts folder (for prompt experiments).
    """
    if passage is None:
        dest = to_area or from_area
        case = "to_object" if target else "to_area"
        return _render(case, directory, **{"from": _name(m, from_area), "to": _name(m, dest),
                                           "target": target or ""})  # fmt: skip
    other = passage.other(from_area)
    src, dst = m.areas[from_area], m.areas[other]
    kind = area_kind(dst)
    values: dict[str, object] = {"from": _name(m, from_area), "to": _name(m, other)}
    if src.level != dst.level and dst.level is not None:
        # A change of floor: both ends are often the same shaft ("ST-1" to "ST-1"), so the
        # snippet says which way and where to, not the names.
        how = area_kind(src) if area_kind(src) in ("stairs", "elevator") else kind
        case = "elevator_level" if how == "elevator" else "stairs_level"
        up = level_sort_key(dst.level) > level_sort_key(src.level)
        values |= {"direction": "up" if up else "down", "level": dst.level}
    elif kind in ("stairs", "elevator"):
        case = kind
    elif not is_door(passage):
        case = "opening"
    else:
        case = "door"
    step = _render(case, directory, **values, target=target or "")
    if not target:
        return step
    # An object goal stays in every snippet, so the local policy and the reader keep it in mind.
    return _render("toward_object", directory, step=step.rstrip(". "), target=target)


def area_phrase(area: Area) -> str:
    """How the planner names an area: "the kitchen", "corridor E1d-F2-COR-01"."""
    name = area.name.replace("_", " ").strip() if area.name else None
    if name and _PLAIN_NAME.match(name):
        return f"the {name}"
    kind = {"stairs": "staircase", "elevator": "elevator", "structure": "area"}.get(
        area.area_type, "corridor" if is_corridor(area) else "room"
    )
    return f"{kind} {area.label}"


def phrase_leg(
    kind: Literal["passage", "goal"],
    from_area: Area,
    to_area: Area,
    *,
    passage: Passage | None = None,
    level_change: tuple[str | None, str | None] | None = None,
    goal_object: str | None = None,
    goal_point: tuple[float, float] | None = None,
    directory: Path | None = None,
) -> str:
    """The planner's instruction for one leg of a route.

    Args:
        kind: ``passage`` (through a door) or ``goal`` (the final approach).
        from_area: The area the leg starts in.
        to_area: The area it ends in.
        passage: The door crossed.
        level_change: ``(from_level, to_level)`` when the leg before the door changes floor.
        goal_object: The object a goal leg goes to.
        goal_point: The point a goal leg goes to (when there is no object).
        directory: Another prompts folder.
    """
    names = {"from": area_phrase(from_area), "to": area_phrase(to_area)}
    if kind == "passage":
        if level_change is None:
            return _render("route_door", directory, **names)
        how = "elevator" if from_area.area_type == "elevator" else "stairs"
        vertical = passage is not None and passage.vertical
        same = vertical or from_area.label == to_area.label
        case = "route_floor" if same else "route_floor_door"
        return _render(case, directory, how=how, level=level_change[1], **names)
    if goal_object:
        return _render("route_to_object", directory, target=goal_object, **names)
    if goal_point is not None:
        x, y = f"{goal_point[0]:.1f}", f"{goal_point[1]:.1f}"
        return _render("route_to_point", directory, x=x, y=y, **names)
    return _render("route_to_area", directory, **names)
