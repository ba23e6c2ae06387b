"""A crafted one-floor building for the benchmark tests: rooms without objects, as real maps are.

Corridor ``Main corridor`` (0..12 x 0..2) with three rooms north of it, ``Office``, ``Lab`` and
``Store`` (4 m squares, a door each into the corridor, and a door Office-Lab for detours). A
0.3 m ``Column`` area stands at the Office's centre (its outline alone says the centre is free;
the simulator has walls there). ``Vault`` (20..24 x 0..4) has no passage at all.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tests.osm_support import area_tags, box, node, osm, passage_tags, way

ROOMS = {"-11": "Office", "-12": "Lab", "-13": "Store"}


def building_xml(*, shift_store: float = 0.0, objects: dict[str, str] | None = None) -> str:
    """The building's osmAG text.

    Args:
        shift_store: Moves the Store's far wall (a changed map).
        objects: ``haltnav:objects`` values by area id (none by default, as real maps).
    """
    nodes = [node("-1", 0, 0, "root='true'")]
    ways = []

    def area(wid: str, name: str, xy: tuple[float, float, float, float]) -> None:
        ns, ring = box(f"-{wid.strip('-')}n", *xy)
        nodes.extend(ns)
        more = {"haltnav:objects": objects[wid]} if objects and wid in objects else {}
        ways.append(way(wid, ring, area_tags(name, "1", **more)))

    def door(wid: str, a: str, b: str, p: tuple[float, float, float, float]) -> None:
        u, v = f"{wid}u", f"{wid}v"
        nodes.extend([node(u, p[0], p[1]), node(v, p[2], p[3])])
        ways.append(way(wid, [u, v], passage_tags(a, b, "1", door="hinged")))

    area("-10", "Main corridor", (0, 0, 12, 2))
    area("-11", "Office", (0, 2, 4, 6))
    area("-12", "Lab", (4, 2, 8, 6))
    area("-13", "Store", (8, 2, 12, 6 + shift_store))
    area("-14", "Column", (1.85, 3.85, 2.15, 4.15))
    area("-15", "Vault", (20, 0, 24, 4))
    door("-20", "-10", "-11", (1, 2, 2, 2))
    door("-21", "-10", "-12", (5, 2, 6, 2))
    door("-22", "-10", "-13", (9, 2, 10, 2))
    door("-23", "-11", "-12", (4, 3, 4, 4))
    return osm(*nodes, *ways)


def write_building(path: Path, **kw: Any) -> Path:
    """Write the building to ``path`` (folders made) and return it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(building_xml(**kw), encoding="utf-8")
    return path
