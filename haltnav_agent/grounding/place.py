"""A grounded place: where a route starts or ends, as the planner and the episode carry it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["Place", "PlaceKind"]

PlaceKind = Literal["area", "point", "object"]


@dataclass(frozen=True)
class Place:
    """A resolved start or goal.

    Attributes:
        kind: ``"area"`` (an area's representative point), ``"point"`` or ``"object"``.
        text: What the caller asked for, for messages.
        area_ids: The leaf area(s) the place lies in; several only for an object that more
            than one area holds (the planner then picks the nearest).
        point: The explicit point of a ``"point"`` place (``None`` otherwise).
        level: The level of the point, or of the area.
        object_name: The object's name for ``"object"`` places.
        name: The label of the (first) area, for people.
    """

    kind: PlaceKind
    text: str
    area_ids: tuple[str, ...]
    point: tuple[float, float] | None = None
    level: str | None = None
    object_name: str | None = None
    name: str = ""

    @property
    def area_id(self) -> str:
        """The first (usually only) area of the place."""
        return self.area_ids[0]

    def same_target(self, other: Place) -> bool:
        """Whether ``other`` names the same areas, object and point (the text may differ)."""
        return (self.area_ids, self.point, self.object_name, self.kind) == (
            other.area_ids,
            other.point,
            other.object_name,
            other.kind,
        )
