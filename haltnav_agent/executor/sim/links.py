"""How the robot passes between levels: the world's level links and the crossing rules.

Levels are joined by the map's cross-level passages, of two kinds:

- *boundary* links: a passage on the boundary between an area A on one level and an area B on
  another (merge_2's level-2 corridor into the level-1 elevators), opened on both levels.
  Crossing it on A's level from A's side moves the robot to B's level; crossing it on B's level
  out of B moves it back to A's level, except right after it came in that way: then it stays on
  B's level (if there is floor there). So riding the elevator down and walking out reaches the
  lower floor, and walking in on the lower floor and out again reaches the upper one. After
  such a ride up, stepping back over the passage on A's level keeps the robot on A's level: a
  policy that turns round in the doorway (the next door is often behind the elevator) must not
  ride down again. Either memory of a ride ends once the robot is farther from the passage than
  B's far side (``LevelLink.reach``), so a later trip can ride the other way. The geodesic grid
  links the two sides both ways.
- *vertical* links: a standard vertical passage (stairs or elevator to the same-named area on
  the next floor, a short segment inside both polygons). It changes the level when the robot's
  centre *enters* the disc of ``vertical_radius`` round the passage midpoint; the robot must
  leave the disc before it can trigger again. Several discs entered at once (a stairwell
  serving three floors) resolve in the direction of the last level change, upwards by default.

A closed door on a passage disables its link. A cross-level door whose two sides both have floor
on both levels is no link (merge_v1.semantic's -125420 joins the level-1 corridor to the level-0
copy of a lift that level 1 has too, over the level-1 door -125392): it is a door within a level
given the wrong level, and riding it took a robot walking into the lift down a floor.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from typing import Literal

from haltnav_agent.osmag.model import Area, OsmAGMap, Passage, level_sort_key

__all__ = ["LevelLink", "build_links", "level_after"]

Level = str | None


@dataclass(frozen=True)
class LevelLink:
    """A passage that joins two levels.

    Attributes:
        passage_id: The passage.
        kind: ``boundary`` (crossed like a door) or ``vertical`` (entered like a pad).
        levels: ``(level of areas[0], level of areas[1])``.
        segment: The passage segment.
        side_a: For ``boundary``: the sign of ``cross(b - a, p - a)`` on areas[0]'s side.
        reach: How far from the passage midpoint the robot can be and still be in areas[1]
            (its farthest vertex, plus half a metre); beyond it a ride is forgotten.
    """

    passage_id: str
    kind: Literal["boundary", "vertical"]
    levels: tuple[Level, Level]
    segment: tuple[tuple[float, float], tuple[float, float]]
    side_a: float = 0.0
    reach: float = 0.0


def build_links(m: OsmAGMap, levels: Collection[Level]) -> tuple[LevelLink, ...]:
    """The passages that join two levels of the world."""
    links = []
    for p in m.passages.values():
        a, b = (m.areas[i] for i in p.areas)
        if a.level == b.level or a.level not in levels or b.level not in levels:
            continue
        if not p.vertical and _doubles_a_level_door(m, p):
            continue
        (x0, y0), (x1, y1) = p.segment
        side = 0.0
        if not p.vertical and p.width > 0.3:
            side = _side_of(a, b, p.segment)
        kind: Literal["boundary", "vertical"] = "boundary" if side else "vertical"
        mx, my = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        reach = max((math.hypot(x - mx, y - my) for x, y in b.polygon), default=0.0) + 0.5
        links.append(LevelLink(p.id, kind, (a.level, b.level), p.segment, side, reach))
    return tuple(links)


def level_after(
    links: Iterable[LevelLink],
    closed: Collection[str],
    floor_at: Callable[[float, float, Level], bool],
    vertical_radius: float,
    level: Level,
    p0: tuple[float, float],
    p1: tuple[float, float],
    bias: int,
    rode: str | None,
) -> tuple[Level, str | None, str | None]:
    """``(new level, link passage or None, rode)`` after the centre moved ``p0 -> p1``.

    Args:
        links: The world's level links.
        closed: Passages closed by a door (their links do nothing).
        floor_at: Whether a level has an area at a point.
        vertical_radius: Radius of the trigger disc of vertical links.
        level: The robot's level.
        p0: Where the centre started.
        p1: Where it ended.
        bias: ``+1`` or ``-1``: the preferred direction where several links trigger.
        rode: The boundary link the robot last rode through, if any (see the module notes).
    """
    hits: list[tuple[Level, str, str | None]] = []
    links = tuple(links)
    if rode is not None:
        for link in links:
            mx = (link.segment[0][0] + link.segment[1][0]) / 2.0
            my = (link.segment[0][1] + link.segment[1][1]) / 2.0
            if link.passage_id == rode and math.hypot(p1[0] - mx, p1[1] - my) > link.reach:
                rode = None
    for link in links:
        if level not in link.levels or link.passage_id in closed:
            continue
        other = link.levels[1] if level == link.levels[0] else link.levels[0]
        (ax, ay), (bx, by) = link.segment
        if link.kind == "vertical":
            mx, my = (ax + bx) / 2.0, (ay + by) / 2.0
            r = vertical_radius
            if math.hypot(p0[0] - mx, p0[1] - my) > r >= math.hypot(p1[0] - mx, p1[1] - my):
                hits.append((other, link.passage_id, None))
            continue
        s0 = (bx - ax) * (p0[1] - ay) - (by - ay) * (p0[0] - ax)
        s1 = (bx - ax) * (p1[1] - ay) - (by - ay) * (p1[0] - ax)
        if s0 * s1 > 0.0 or not _crosses(p0, p1, link.segment):
            continue
        from_a = s0 * link.side_a > 0.0 or (s0 == 0.0 and s1 * link.side_a < 0.0)
        on_a_level = level == link.levels[0]
        if on_a_level and from_a:
            if rode == link.passage_id:
                # Back over the passage right after riding up through it: no ride down.
                return level, None, rode
            hits.append((other, link.passage_id, link.passage_id))
        elif not on_a_level and not from_a:
            # Out of the second area: back to the first area's level, unless the robot
            # came that way (then it rides on to this level's side, if there is floor).
            if rode == link.passage_id and floor_at(p1[0], p1[1], level):
                return level, None, None
            hits.append((other, link.passage_id, link.passage_id))
    if not hits:
        return level, None, rode
    here = level_sort_key(level)

    def rank(h: tuple[Level, str, str | None]) -> tuple[int, tuple[int, float, str]]:
        up = level_sort_key(h[0]) > here
        return (0 if up == (bias >= 0) else 1, level_sort_key(h[0]))

    return min(hits, key=rank)


def _doubles_a_level_door(m: OsmAGMap, p: Passage) -> bool:
    """Whether both sides of cross-level door ``p`` have floor on both its levels.

    Then the doorway is a door within each level, named once with the wrong level: a real
    cross-level door opens into an area that the other level lacks there (a lift drawn on one
    floor only, which the next floor's corridor opens into).
    """
    (x0, y0), (x1, y1) = p.segment
    w = math.hypot(x1 - x0, y1 - y0)
    if w < 1e-6:
        return False
    nx, ny = -(y1 - y0) / w, (x1 - x0) / w
    mx, my = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    a, b = (m.areas[i] for i in p.areas)
    for here, other in ((a, b), (b, a)):
        inside = [
            q
            for q in ((mx + off * nx, my + off * ny) for off in (0.3, -0.3))
            if here.contains(*q) and not other.contains(*q)
        ]
        if not inside or not any(
            c.level == other.level
            and c.id != other.id
            and c.area_type != "structure"  # a wing or floor outline is no floor there
            and c.contains(*inside[0])
            for c in m.leaf_areas()
        ):
            return False
    return True


def _crosses(
    p0: tuple[float, float],
    p1: tuple[float, float],
    seg: tuple[tuple[float, float], tuple[float, float]],
) -> bool:
    (ax, ay), (bx, by) = seg
    d3 = (p1[0] - p0[0]) * (ay - p0[1]) - (p1[1] - p0[1]) * (ax - p0[0])
    d4 = (p1[0] - p0[0]) * (by - p0[1]) - (p1[1] - p0[1]) * (bx - p0[0])
    return d3 * d4 <= 0.0


def _side_of(a: Area, b: Area, seg: tuple[tuple[float, float], tuple[float, float]]) -> float:
    """The sign of ``cross(b - a, p - a)`` for points ``p`` in area ``a`` next to ``seg``.

    Zero when the segment does not separate the two areas (it lies inside both).
    """
    (x0, y0), (x1, y1) = seg
    w = math.hypot(x1 - x0, y1 - y0)
    nx, ny = -(y1 - y0) / w, (x1 - x0) / w
    mx, my = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    for off in (0.15, 0.4, 0.8):
        plus = (mx + off * nx, my + off * ny)
        minus = (mx - off * nx, my - off * ny)
        in_a = (a.contains(*plus), a.contains(*minus))
        in_b = (b.contains(*plus), b.contains(*minus))
        if in_a[0] and not in_a[1] and not in_b[0]:
            return 1.0
        if in_a[1] and not in_a[0] and not in_b[1]:
            return -1.0
        if in_b[0] and not in_b[1] and not in_a[0]:
            return -1.0
        if in_b[1] and not in_b[0] and not in_a[1]:
            return 1.0
    return 0.0
