"""Route costs from one start to every area, for the grounder's nearest-instance ranking."""

from __future__ import annotations

from typing import Any

from haltnav_agent.errors import HaltnavError
from haltnav_agent.grounding import Grounding, Place, RouteCost, ground
from haltnav_agent.planning.planner import Planner
from haltnav_agent.planning.route import PlaceLike

__all__ = ["ground_from", "ground_from_pose", "route_cost_from"]


def route_cost_from(planner: Planner, start: PlaceLike) -> RouteCost:
    """Metres from ``start`` to each area (to its nearest reachable door; 0 for the start's).

    One search covers every area, so ranking many candidates costs one plan. ``None`` where
    no open route reaches the area.

    Raises:
        UnknownArea, AmbiguousArea, UserError: ``start`` cannot be grounded.
    """
    sp = start if isinstance(start, Place) else planner.place(start, as_start=True)
    costs = planner.passage_costs_from(sp)
    m = planner.map
    home = set(sp.area_ids)

    def cost(area_id: str) -> float | None:
        if area_id in home:
            return 0.0
        found = [costs[p.id] for p in m.passages_of(area_id) if p.id in costs]
        return min(found) if found else None

    return cost


def ground_from(
    planner: Planner,
    text: str,
    start: PlaceLike | None = None,
    **options: Any,
) -> Grounding:
    """Ground ``text`` as the robot at ``start`` would: nearest instances by route cost.

    Args:
        planner: The planner over the map.
        text: What the person asked for.
        start: Where the robot is (any place form); without it no costs are known.
        options: Passed to :func:`haltnav_agent.grounding.ground` (``prior``, ``ranker`` ...).

    Raises:
        UnknownArea, AmbiguousArea, UserError: ``start`` cannot be grounded to one place.
    """
    if start is None:
        return ground(planner.map, text, **options)
    sp = start if isinstance(start, Place) else planner.place(start, as_start=True)
    return ground(
        planner.map, text, route_cost=route_cost_from(planner, sp), here=sp.area_id, **options
    )


def ground_from_pose(
    planner: Planner, text: str, pose: tuple[float, float, str | None], **options: Any
) -> Grounding:
    """:func:`ground_from` for the robot's pose ``(x, y, level)``, which never fails the words.

    A pose no area holds (the robot pushed off the map) grounds the words without route
    costs, as a start-less query does: the words must still be answered.
    """
    try:
        sp = planner.place(pose, as_start=True)
    except HaltnavError:
        return ground(planner.map, text, **options)
    return ground_from(planner, text, sp, **options)
