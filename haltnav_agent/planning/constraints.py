"""Route constraints: areas to pass, areas and area kinds to avoid, and the robot's profile.

Constraints never change a passage's cost (so they share the planner's cost cache); they only
take passages and areas out of one query's search. A constraint that cannot be met is reported
in a :class:`RoutePlan` with the reason, never dropped silently.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.classify import is_corridor
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage

if TYPE_CHECKING:
    from haltnav_agent.planning.route import PlaceLike, Route

__all__ = [
    "AREA_KINDS",
    "PROFILES",
    "RobotProfile",
    "RouteConstraints",
    "RoutePlan",
    "Unmet",
    "area_has_kind",
    "area_kind",
    "is_level_link",
    "parse_profile",
]

AREA_KINDS: tuple[str, ...] = ("stairs", "elevator", "corridor")
"""The area kinds a route can avoid."""

_KIND_WORDS: Mapping[str, str] = {
    "stair": "stairs",
    "staircase": "stairs",
    "stairway": "stairs",
    "stairwell": "stairs",
    "steps": "stairs",
    "lift": "elevator",
    "lifts": "elevator",
    "elevators": "elevator",
    "corridors": "corridor",
    "hallway": "corridor",
}


def area_kind(word: str) -> str | None:
    """The area kind a word names (``"the lift"`` -> ``elevator``), or ``None``."""
    w = word.strip().casefold()
    w = w[4:] if w.startswith("the ") else w
    if w in AREA_KINDS:
        return w
    return _KIND_WORDS.get(w)


def area_has_kind(area: Area, kind: str) -> bool:
    """True when ``area`` is of ``kind`` (one of :data:`AREA_KINDS`), as the map classifies it.

    The one place a kind is checked: the types come from :mod:`haltnav_agent.osmag.classify`
    (tags, then name patterns), so what it learns to recognise, routes avoid.
    """
    if kind == "corridor":
        return is_corridor(area)
    return area.area_type == kind


def is_level_link(m: OsmAGMap, p: Passage) -> bool:
    """True for a passage between two floors: its segment is no door, so it has no width."""
    if p.vertical:
        return True
    a, b = (m.areas.get(x) for x in p.areas)
    return a is not None and b is not None and a.level != b.level


@dataclass(frozen=True)
class RobotProfile:
    """What the robot (or the person it guides) can pass.

    Attributes:
        name: The profile's name, as shown in messages.
        width_m: Doors narrower than this are never used (``None``: no limit).
        stairs: Whether the profile takes stairs.
    """

    name: str = "default"
    width_m: float | None = None
    stairs: bool = True

    @property
    def restricts(self) -> bool:
        """True when the profile takes anything out of a search."""
        return self.width_m is not None or not self.stairs

    def too_narrow(self, m: OsmAGMap, p: Passage) -> bool:
        """True when ``p`` is a door narrower than the profile (compared in whole mm)."""
        if self.width_m is None or is_level_link(m, p):
            return False
        return round(p.width * 1000) < round(self.width_m * 1000)


PROFILES: Mapping[str, RobotProfile] = {
    "default": RobotProfile(),
    # A wheeled base cannot climb steps; its width is its footprint plus a little clearance.
    "wheeled": RobotProfile("wheeled", width_m=0.6, stairs=False),
    # 0.8 m is the clear door width accessibility codes require for a wheelchair.
    "wheelchair": RobotProfile("wheelchair", width_m=0.8, stairs=False),
}
"""The named profiles ``--profile`` takes."""


def parse_profile(text: str) -> RobotProfile:
    """A profile from ``NAME``, ``NAME:WIDTH`` or ``WIDTH`` (metres; the default profile's rules).

    Raises:
        UserError: An unknown name or a width that is not a positive number.
    """
    name, _, width = text.strip().partition(":")
    if not width and _is_number(name):
        name, width = "default", name
    base = PROFILES.get(name.strip().lower())
    if base is None:
        raise UserError(
            f"unknown robot profile {text!r}: use one of {', '.join(PROFILES)}, "
            "NAME:WIDTH or a width in metres"
        )
    if not width:
        return base
    if not _is_number(width) or not 0 < float(width) < 10:
        raise UserError(f"robot profile {text!r}: the width must be metres between 0 and 10")
    return RobotProfile(base.name, float(width), base.stairs)


def _is_number(s: str) -> bool:
    try:
        return math.isfinite(float(s))
    except ValueError:
        return False


@dataclass(frozen=True)
class RouteConstraints:
    """What one route query must pass and avoid.

    Attributes:
        via: Places to pass, in order (names, ids, objects, grounded places).
        avoid: Area names or ids, or area kinds (:data:`AREA_KINDS` and their words), to keep
            out of the route.
    """

    via: tuple[PlaceLike, ...] = ()
    avoid: tuple[str, ...] = ()

    @classmethod
    def of(cls, via: Sequence[PlaceLike] = (), avoid: Sequence[str] = ()) -> RouteConstraints:
        """Constraints from any sequences (empty strings dropped)."""
        return cls(
            tuple(v for v in via if not (isinstance(v, str) and not v.strip())),
            tuple(a.strip() for a in avoid if a.strip()),
        )

    def __bool__(self) -> bool:
        return bool(self.via or self.avoid)


@dataclass(frozen=True)
class Unmet:
    """A constraint no route meets.

    Attributes:
        constraint: Which one (``avoid stairs``, ``via kitchen``, ``profile wheelchair``).
        reason: Why, naming what cuts the route off.
        relaxable: False for the robot profile, which a dispatcher cannot lift.
    """

    constraint: str
    reason: str
    relaxable: bool = True


@dataclass(frozen=True)
class RoutePlan:
    """The result of a constrained route query.

    Attributes:
        status: ``ok`` (``route`` meets every constraint); ``unmet`` (a route exists, but not
            one that meets the constraints in ``unmet``: relax them to get it); ``no_route``
            (nothing a dispatcher could relax gives a route).
        route: The route, for ``ok``.
        unmet: The constraints that no route meets, with the reasons.
        message: One line saying why there is no route (empty for ``ok``).
        via_areas: The area ids of the places passed, in order.
        reachable_areas: Without a route, how many areas the start still reaches.
    """

    status: Literal["ok", "unmet", "no_route"]
    route: Route | None = None
    unmet: tuple[Unmet, ...] = ()
    message: str = ""
    via_areas: tuple[str, ...] = field(default_factory=tuple)
    reachable_areas: int = 0
