"""Instructions at three levels of detail for a route (the paper's L0, L1 and L2), and a paraphrase.

- L0 (step by step): each door in order with the turn to take and the room it leads into.
- L1 (landmarks): the rooms passed on the way and the goal room.
- L2 (goal only): the target object, and its room only where the object is not distinctive and
  the room's name is (a room named like others does not help); for a room goal, the room.
- L2p: L2 as people ask: by what they want to do there where the object or the room says it
  ("somewhere to heat my lunch"), else the same goal in other words ("Could you take me to ...").
  The words need not match the map's: that is what it tests.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence

from haltnav_agent.grounding.prior import Prior, default_prior
from haltnav_agent.osmag.classify import is_door
from haltnav_agent.osmag.kinds import name_kind
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.text import area_kind

__all__ = ["instructions_for_route", "paraphrase", "turn_word"]

_NEED_ASKS = ("I need somewhere to {}.", "Take me somewhere I can {}.", "Where can I {}?")
_PLACE_ASKS = (
    "Could you take me to the {}, please?",
    "I need to get to the {}.",
    "Bring me to the {}.",
)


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

    named_alike = sum(1 for a in m.areas.values() if _name(m, a.id).casefold() == goal.casefold())
    if goal_object and len(holders) > 1 and named_alike == 1:
        l2 = f"Go to the {goal_object} in the {goal}."
    else:
        l2 = f"Go to the {target}."
    return {"L0": l0, "L1": l1, "L2": l2, "L2p": paraphrase(target, goal)}


def _pick(options: Sequence[str], key: str) -> str:
    # A stable choice by the words (not Python's salted hash): the same task, the same text.
    return options[zlib.crc32(key.encode()) % len(options)]


def paraphrase(target: str, room: str, prior: Prior | None = None) -> str:
    """The L2 goal as people ask for it: the need where the target or the room names one.

    The need comes from the commonsense prior (its ``asks``): what the object serves, else
    what a room of the room's kind serves.

    Args:
        target: The goal object, or the goal room's name.
        room: The goal room's name.
        prior: The prior (default: the shipped one).
    """
    p = prior or default_prior()
    # An object by what it serves ("calibration board" is no boarding gate), a room by its kind.
    need = p.ask_for(target, ()) if target != room else None
    if need is None:
        need = p.ask_for(None, (name_kind(room.replace("_", " ")),))
    if need is not None:
        return _pick(_NEED_ASKS, target).format(need)
    return _pick(_PLACE_ASKS, target).format(target)
