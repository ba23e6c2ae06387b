"""Route results (the legs through each area, the whole route) and what a route planner does."""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any, Literal, Protocol, runtime_checkable

from haltnav_agent.errors import NoRoute
from haltnav_agent.grounding import Place
from haltnav_agent.planning.costs import quantise_cost

__all__ = [
    "Leg",
    "PlaceLike",
    "Route",
    "RoutePlanner",
    "RoutePoint",
    "chain_routes",
    "detour_exists",
]

PlaceLike = Place | str | tuple[float, float] | tuple[float, float, str | None]
"""A place as route queries take it: a grounded place, text, or a point."""

RoutePoint = tuple[float, float, str | None]
"""``(x, y, level)`` in map metres."""


@dataclass(frozen=True)
class Leg:
    """The part of a route inside one area.

    Attributes:
        area: The area walked through.
        entry_passage: The passage the leg starts at (``None`` for the first leg).
        exit_passage: The passage the leg ends at (``None`` for the last leg).
        cost_m: Length of the leg in metres.
        polyline: The leg's metric path.
        fallback: True when the leg is a straight line because the grid had no path (or it
            changes level).
    """

    area: str
    entry_passage: str | None
    exit_passage: str | None
    cost_m: float
    polyline: tuple[RoutePoint, ...]
    fallback: bool = False


@dataclass(frozen=True)
class Route:
    """A route over the passage graph.

    Attributes:
        status: Always ``"ok"`` (no route raises :class:`~haltnav_agent.errors.NoRoute`).
        start: Where the route starts.
        goal: Where it ends.
        areas: Area ids in order, start area first.
        passages: Passage ids crossed, in order.
        cost_m: Total length in metres (the sum of the legs).
        polyline: The whole path, ``(x, y, level)`` points.
        legs: One leg per area.
        fallback_edges: How many legs are straight-line fallbacks.
    """

    status: Literal["ok"]
    start: Place
    goal: Place
    areas: tuple[str, ...]
    passages: tuple[str, ...]
    cost_m: float
    polyline: tuple[RoutePoint, ...]
    legs: tuple[Leg, ...]
    fallback_edges: int = 0

    def to_json(self) -> dict[str, Any]:
        """``{"areas", "passages", "cost_m", "polyline"}`` as printed by ``haltnav plan --json``."""
        return {
            "areas": list(self.areas),
            "passages": list(self.passages),
            "cost_m": round(self.cost_m, 3),
            "polyline": [[round(x, 3), round(y, 3), lv] for x, y, lv in self.polyline],
        }


def chain_routes(routes: Sequence[Route]) -> Route:
    """One route from routes that each start where the one before ends (at a place passed).

    The last leg of one and the first leg of the next lie in the same area; they become one
    leg from the first's entry to the second's exit through the place's point, so the legs
    chain as in any route and snippets follow them.

    Raises:
        ValueError: No routes, or two that do not meet in one area.
    """
    if not routes:
        raise ValueError("chain_routes needs at least one route")
    if len(routes) == 1:
        return routes[0]
    legs = list(routes[0].legs)
    for r in routes[1:]:
        last, first = legs[-1], r.legs[0]
        if last.area != first.area:
            raise ValueError(
                f"routes do not meet: one ends in {last.area}, the next starts in {first.area}"
            )
        poly = last.polyline + (
            first.polyline[1:] if first.polyline[:1] == last.polyline[-1:] else first.polyline
        )
        legs[-1] = Leg(
            last.area,
            last.entry_passage,
            first.exit_passage,
            quantise_cost(last.cost_m + first.cost_m),
            poly,
            last.fallback or first.fallback,
        )
        legs.extend(r.legs[1:])
    poly_all: list[RoutePoint] = []
    for leg in legs:
        for pt in leg.polyline:
            if not poly_all or poly_all[-1] != pt:
                poly_all.append(pt)
    return Route(
        status="ok",
        start=routes[0].start,
        goal=routes[-1].goal,
        areas=tuple(leg.area for leg in legs),
        passages=tuple(p for r in routes for p in r.passages),
        cost_m=quantise_cost(sum(r.cost_m for r in routes)),
        polyline=tuple(poly_all),
        legs=tuple(legs),
        fallback_edges=sum(leg.fallback for leg in legs),
    )


@runtime_checkable
class RoutePlanner(Protocol):
    """What code that probes routes needs of a planner (:class:`~.planner.Planner` is one)."""

    def route(self, start: PlaceLike, goal: PlaceLike) -> Route:
        """The cheapest route under the current belief; raises NoRoute when there is none."""
        ...

    def invalidate_passage(self, passage: str, reason: str = "", at: float | None = None) -> None:
        """Mark a passage closed."""
        ...

    def restore_passage(self, passage: str, reason: str = "", at: float | None = None) -> bool:
        """Open a passage again; True when it was closed."""
        ...

    def hypothetical(self) -> AbstractContextManager[None]:
        """Belief updates inside the block are undone at its end and shared with no one."""
        ...


def detour_exists(planner: RoutePlanner, passage: str, start: PlaceLike, goal: PlaceLike) -> bool:
    """True when ``start`` still reaches ``goal`` with ``passage`` closed.

    The belief is as it was afterwards, whatever the outcome: the probe leaves no entry.
    """
    with planner.hypothetical():
        planner.invalidate_passage(passage, "probe")
        try:
            planner.route(start, goal)
        except NoRoute:
            return False
    return True
