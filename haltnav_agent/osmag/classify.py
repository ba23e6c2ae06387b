"""Area typing: explicit osmAG tags first, then free OSM tags, then name patterns.

Real files rarely say ``stairs`` or ``elevator``: merge_2.fixid marks them only by name
(``*-ST-*`` stairs, ``E1-P1``/``E1-S1``/``E2-P3`` elevators) and merge_v1.semantic through
``room=stairs``/``highway=steps``/``room=elevator``. The name patterns are configurable.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from haltnav_agent.osmag.model import AREA_TYPES, Area, AreaType, Passage

__all__ = [
    "AREA_TYPE_KEYS",
    "DOOR_MAX_WIDTH_M",
    "ClassifyRules",
    "classify_area",
    "is_corridor",
    "is_door",
]

# Real door frames are 0.8-1.2 m (double doors about 1.5 m); anything wider is an archway or a
# corridor join, which instructions call an opening and which never carries a closable leaf.
DOOR_MAX_WIDTH_M = 1.6

# The draft standard spells it ``osmAG:areatype``; every real file uses ``osmAG:areaType``.
AREA_TYPE_KEYS = ("osmAG:areaType", "osmAG:areatype")


@dataclass(frozen=True)
class ClassifyRules:
    """Name patterns used where tags do not give an area's type.

    Attributes:
        stairs_name: Names of stairwells (default: ``E1-ST-09``, ``E1d-ST-01``, ``ST-2``).
        elevator_name: Names of elevators (default: ``E1-P1``, ``E1-S1``, ``E2-P3``).
        corridor_name: Names of corridors, which are ``room`` areas (``*-COR-*``, ``*-cor-*``).
        placeholder_ref: Reference values that stand for "outside the map" (``out``, ``out1``),
            reported as ``placeholder_area`` instead of ``dangling_reference``.
    """

    stairs_name: re.Pattern[str] = field(default=re.compile(r"(?:^|-)ST-\d+\b"))
    elevator_name: re.Pattern[str] = field(default=re.compile(r"^E\d+-[PS]\d+$"))
    corridor_name: re.Pattern[str] = field(default=re.compile(r"(?:^|-)(?:COR|cor)(?:-|\d|$)"))
    placeholder_ref: re.Pattern[str] = field(
        default=re.compile(r"^(?:out|outside|exit)\d*$", re.IGNORECASE)
    )


DEFAULT_RULES = ClassifyRules()

_TAG_ALIASES: dict[str, AreaType] = {"corridor": "room", "area": "room"}


def classify_area(
    tags: Mapping[str, str], rules: ClassifyRules = DEFAULT_RULES
) -> tuple[AreaType, str | None]:
    """Return ``(area_type, unknown_value)`` for an area's tags.

    ``unknown_value`` is the ``osmAG:areaType`` value when it is not one the model knows (the
    area is then typed from its other tags and name, and the caller may warn).
    """
    raw = next((tags[k] for k in AREA_TYPE_KEYS if k in tags), None)
    value = raw.strip().lower() if raw is not None else None
    unknown: str | None = None
    explicit: AreaType | None = None
    if value is not None:
        if value in AREA_TYPES:
            explicit = value
        elif value in _TAG_ALIASES:
            explicit = _TAG_ALIASES[value]
        else:
            unknown = raw
    if explicit in ("structure", "stairs", "elevator"):
        return explicit, unknown
    room = tags.get("room", "").strip().lower()
    if room == "stairs" or tags.get("highway", "").strip().lower() == "steps":
        return "stairs", unknown
    if room == "elevator" or tags.get("highway", "").strip().lower() == "elevator":
        return "elevator", unknown
    name = tags.get("name", "").strip()
    if name:
        if rules.elevator_name.search(name):
            return "elevator", unknown
        if rules.stairs_name.search(name):
            return "stairs", unknown
    return "room", unknown


def is_corridor(area: Area, rules: ClassifyRules = DEFAULT_RULES) -> bool:
    """True for ``room`` areas that are corridors (by ``indoor=corridor`` or by name)."""
    if area.area_type != "room":
        return False
    if area.tags.get("indoor") == "corridor" or area.tags.get("osmAG:areaType") == "corridor":
        return True
    return bool(area.name and rules.corridor_name.search(area.name))


def is_door(passage: Passage) -> bool:
    """True for a door, False for a wide opening (:data:`DOOR_MAX_WIDTH_M` or wider)."""
    return passage.width < DOOR_MAX_WIDTH_M
