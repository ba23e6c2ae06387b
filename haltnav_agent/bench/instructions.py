"""Instructions at three levels of detail for a route (the paper's L0, L1 and L2).

- L0 (step by step): each door in order with the turn to take and the room it leads into.
- L1 (landmarks): the rooms passed on the way and the goal room.
- L2 (goal only): the target object, and its room only where the object is not distinctive.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from haltnav_agent.osmag.classify import is_door
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.text import area_kind

__all__ = ["instructions_for_route", "turn_word"]


def _name(m: OsmAGMap, area_id: str) -> str:
    a = m.areas[area_id]
    return (a.name or area_kind(a)).replace("_", " ")


def turn_word(heading_in: float, heading_out: float) -> str:
    """``turn left``, ``turn right`` or ``go straight`` for a change of heading (radians)."""
    d = math.atan2(math.sin(heading_out - heading_in), math.cos(heading_out - heading_in))
    if d > math.radians(35):
        return "turn left"
    if d < -math.radians(35):
        return "turn right"
    return "go straight"


def instructions_for_route(
    m: OsmAGMap,
    areas: Sequence[str],
    passages: Sequence[str],
    start_xy: tuple[float, float],
    goal_object: str | None,
) -> dict[str, str]:
    """The L0, L1 and L2 instructions for a route.

    Args:
        m: The map.
        areas: The route's areas, start first.
        passages: The passages between them.
        start_xy: The start point (for the first turn).
        goal_object: The object at the goal, if any.
    """
    goal_area = areas[-1]
    goal = _name(m, goal_area)
    holders = m.object_index.get(goal_object.casefold(), ()) if goal_object else ()
    target = goal_object or goal

    steps: list[str] = []
    prev = start_xy
    heading = None
    for i, pid in enumerate(passages):
        mid = m.passage(pid).midpoint
        h = math.atan2(mid[1] - prev[1], mid[0] - prev[0])
        into = _name(m, areas[i + 1])
        door = "door" if is_door(m.passage(pid)) else "opening"
        if heading is None:
            steps.append(f"Leave the {_name(m, areas[i])} through the {door} into the {into}")
        else:
            steps.append(f"{turn_word(heading, h)} and go through the {door} into the {into}")
        heading, prev = h, mid
    end = f"stop at the {goal_object}" if goal_object else f"stop in the {goal}"
    l0 = ", then ".join(steps) + f", and {end}." if steps else f"Go to the {target} and stop."
    l0 = l0[0].upper() + l0[1:]

    via = [_name(m, a) for a in areas[1:-1]]
    l1 = f"Go past the {', the '.join(via)} to the {goal}" if via else f"Go into the {goal}"
    l1 += f" and stop at the {goal_object}." if goal_object else " and stop there."

    if goal_object and len(holders) <= 1:
        l2 = f"Go to the {goal_object}."
    elif goal_object:
        l2 = f"Go to the {goal_object} in the {goal}."
    else:
        l2 = f"Go to the {goal}."
    return {"L0": l0, "L1": l1, "L2": l2}
