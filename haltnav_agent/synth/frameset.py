"""Generates labelled simulator frames for measuring RVH scorers (a frame set; issue 5.6).

Frames are :class:`~haltnav_agent.rvh.evaluation.LabelledFrame` objects, written with
:func:`~haltnav_agent.rvh.evaluation.save_frame` and scored by the one evaluation in
:mod:`haltnav_agent.rvh.evaluation`; worlds come from :mod:`haltnav_agent.agent.compose` and
obstacles from the one placer, :mod:`haltnav_agent.executor.sim.placing`.

For every door or opening of the chosen maps (same-level passages at least ``min_width_m``
wide), the robot is placed on either side at ``distance`` metres from the passage midpoint and
``approach`` degrees off the passage normal, facing the midpoint give or take a random heading
offset. A placement is kept only when the static map leaves the straight way free for the
robot's width: discs of ``clearance_m`` radius every 10 cm from the robot to 0.4 m past the
midpoint touch no wall (so a *clear* label is true of the scene itself).

Labels are fixed by construction, before any scorer runs:

- **blocked**: ``closed_door`` (a door leaf in the passage), or a ``box``, ``people`` group or
  ``wet_floor_sign`` centred on the straight line to the midpoint (within 8 cm), at least
  0.9 m ahead of the robot and 0.5 m before the passage;
- **clear**: ``clear`` (nothing injected), or ``clear_clutter``: the same kinds of obstacles
  placed beside the way (their nearest edge at least 0.35 m outside the robot's corridor),
  or on the axis 1.5 m or more beyond the passage.

Scenes between the two (an obstacle half across the corridor) are never generated: whether the
robot "fits" there is a matter of taste, not of fact.
"""

from __future__ import annotations

import json
import math
import random
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from haltnav_agent.executor.sim.placing import PassageFrame, make_obstacle
from haltnav_agent.osmag.model import OsmAGMap, Passage
from haltnav_agent.rvh.evaluation import FrameLabel, LabelledFrame, save_frame
from haltnav_agent.synth.bottlenecks import inward_normal
from haltnav_agent.types import Pose

__all__ = ["FrameSetSpec", "Placement", "approaches", "generate_frames", "write_frame_set"]

BLOCKED_KINDS = ("closed_door", "box", "people", "wet_floor_sign")
OBSTACLE_KINDS = ("box", "people", "wet_floor_sign")


@dataclass(frozen=True)
class FrameSetSpec:
    """What to generate.

    Attributes:
        maps: Bundled map stems or paths.
        n_frames: Frames to generate.
        seed: Seed of every random choice.
        distances: Robot-to-midpoint distances to draw from, metres.
        approach_deg: Approach angles to draw from.
        heading_jitter_deg: Heading offset drawn uniformly from +-this.
        blocked_fraction: Share of blocked frames.
        clutter_fraction: Share of the clear frames that carry an obstacle off the way.
        min_width_m: Passages narrower than this are skipped.
        clearance_m: Half-width the static way must leave free (robot width + margin, halved).
        width: Image width.
        height: Image height.
    """

    maps: tuple[str, ...] = (
        "home_apartment",
        "home_bungalow_l",
        "home_studio_loft",
        "home_townhouse",
        "home_villa",
        "office_floor",
    )
    n_frames: int = 400
    seed: int = 0
    distances: tuple[float, ...] = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
    approach_deg: tuple[float, ...] = (-30.0, -15.0, 0.0, 15.0, 30.0)
    heading_jitter_deg: float = 12.0
    blocked_fraction: float = 0.5
    clutter_fraction: float = 0.5
    min_width_m: float = 0.8
    clearance_m: float = 0.3
    width: int = 320
    height: int = 240


@dataclass(frozen=True)
class Placement:
    """A robot placement facing a passage with the static way to it free.

    Attributes:
        passage: The passage.
        from_area: The id of the area the robot stands in.
        to_area: The id of the area beyond.
        distance_m: Robot to passage midpoint.
        approach_deg: Angle between the passage normal and the robot's position.
        x: Robot x.
        y: Robot y.
        normal: Unit vector from the midpoint towards the robot.
    """

    passage: Passage
    from_area: str
    to_area: str
    distance_m: float
    approach_deg: float
    x: float
    y: float
    normal: tuple[float, float]

    @property
    def midpoint(self) -> tuple[float, float]:
        """The passage midpoint."""
        return self.passage.midpoint

    @property
    def frame(self) -> PassageFrame:
        """The local frame: normal towards the robot, lateral axis to its left."""
        mx, my = self.midpoint
        dx, dy = self.normal
        return PassageFrame(mx, my, dx, dy, -dy, dx, self.passage.level)


def _way_is_free(
    sim: Any, level: str | None, x0: float, y0: float, x1: float, y1: float, r: float
) -> bool:
    n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.1) + 1)
    for i in range(n):
        k = i / (n - 1)
        if sim.world.collides(x0 + k * (x1 - x0), y0 + k * (y1 - y0), level, r):
            return False
    return True


def approaches(osm_map: OsmAGMap, sim: Any, spec: FrameSetSpec) -> list[Placement]:
    """Every valid placement on this map, in a stable order."""
    out: list[Placement] = []
    for p in osm_map.passages.values():
        a, b = (osm_map.areas.get(i) for i in p.areas)
        if a is None or b is None or a.level != b.level or a.is_vertical or b.is_vertical:
            continue
        if p.width < spec.min_width_m:
            continue
        mx, my = p.midpoint
        for side, other in ((a, b), (b, a)):
            sx, sy = inward_normal(p, side)
            if not side.contains(mx + 0.3 * sx, my + 0.3 * sy):
                continue  # the passage does not open into this side where it is
            for d in spec.distances:
                for ang in spec.approach_deg:
                    c, s = math.cos(math.radians(ang)), math.sin(math.radians(ang))
                    dx, dy = c * sx - s * sy, s * sx + c * sy
                    x, y = mx + d * dx, my + d * dy
                    if osm_map.area_at(x, y, p.level) is None:
                        continue
                    # The way must be free from the robot to 0.4 m past the midpoint.
                    px, py = mx - 0.4 * dx, my - 0.4 * dy
                    if not _way_is_free(sim, p.level, x, y, px, py, spec.clearance_m):
                        continue
                    out.append(Placement(p, side.id, other.id, d, ang, x, y, (dx, dy)))
    return out


def _obstacle(kind: str, x: float, y: float, level: str | None, rng: random.Random) -> Any:
    """An obstacle of ``kind`` with its size, count or heading drawn from ``rng``."""
    if kind == "box":
        size = (rng.uniform(0.4, 0.7), rng.uniform(0.4, 0.7), rng.uniform(0.4, 0.9))
        return make_obstacle("box", x, y, level, size=size, yaw=rng.uniform(0, math.pi))
    if kind == "people":
        return make_obstacle(
            "people", x, y, level, count=rng.randint(1, 3), seed=rng.randrange(10_000)
        )
    return make_obstacle("wet_floor_sign", x, y, level, yaw=rng.uniform(0, math.pi))


def _half_extent(spec: Any) -> float:
    """Radius of a disc that holds the obstacle's footprint."""
    if spec.kind == "box":
        return 0.5 * math.hypot(spec.size[0], spec.size[1])
    if spec.kind == "people":
        ring = (
            0.0 if spec.count == 1 else max(spec.spread / 2.0, 0.3 / math.sin(math.pi / spec.count))
        )
        return ring + 0.26
    return 0.5 * math.hypot(0.3, 0.22)


def _obstacle_json(spec: Any, placement: str) -> dict[str, Any]:
    from dataclasses import asdict

    d = asdict(spec)
    d["placement"] = placement
    # The JSON form exactly (lists, not tuples), so a label equals itself after a round trip.
    loaded: dict[str, Any] = json.loads(json.dumps(d))
    return loaded


def generate_frames(spec: FrameSetSpec) -> Iterator[LabelledFrame]:
    """Render the frame set, one frame at a time (deterministic for a given spec)."""
    from haltnav_agent.agent.compose import sim_world
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    rng = random.Random(spec.seed)
    pools: list[tuple[str, OsmAGMap, Any, list[Placement]]] = []
    for name in spec.maps:
        path = bundled_map(name)
        world = sim_world(load_map(path), width=spec.width, height=spec.height)
        m, sim = world.map, world.simulator
        pool = approaches(m, sim, spec)
        if pool:
            pools.append((path.stem, m, sim, pool))
    if not pools:
        return
    made = 0
    for _ in range(spec.n_frames * 4):
        if made >= spec.n_frames:
            break
        # The category first, then a placement that can show it: the mix stays as specified.
        blocked = rng.random() < spec.blocked_fraction
        if blocked:
            category = rng.choice(BLOCKED_KINDS)
        else:
            category = "clear_clutter" if rng.random() < spec.clutter_fraction else "clear"
        stem, m, sim, pool = pools[made % len(pools)]
        for _try in range(25):
            ap = rng.choice(pool)
            if category in OBSTACLE_KINDS and ap.distance_m < 1.5:
                continue  # no room for an obstacle between the robot and the passage
            frame = _render(sim, m, stem, ap, category, blocked, rng, spec, f"{made:04d}")
            if frame is not None:
                made += 1
                yield frame
                break


def _render(
    sim: Any,
    m: OsmAGMap,
    stem: str,
    ap: Placement,
    category: str,
    blocked: bool,
    rng: random.Random,
    spec: FrameSetSpec,
    frame_id: str,
) -> LabelledFrame | None:
    p, level = ap.passage, ap.passage.level
    mx, my = ap.midpoint
    dx, dy = ap.normal  # from the midpoint towards the robot
    jitter = rng.uniform(-spec.heading_jitter_deg, spec.heading_jitter_deg)
    yaw = math.atan2(-dy, -dx) + math.radians(jitter)
    pose = Pose(ap.x, ap.y, level, math.remainder(yaw, 2 * math.pi))
    added: list[str] = []
    obstacle_json: dict[str, Any] | None = None
    try:
        if category == "closed_door":
            added.append(sim.close_passage(p.id))
        elif category in OBSTACLE_KINDS or category == "clear_clutter":
            kind = category if category in OBSTACLE_KINDS else rng.choice(OBSTACLE_KINDS)
            placed = _place(sim, ap, kind, category == "clear_clutter", rng, spec)
            if placed is None:
                return None
            ob, placement = placed
            added.append(sim.add_obstacle(ob))
            if sim.world.collides(pose.x, pose.y, level, sim.robot_radius):
                return None
            obstacle_json = _obstacle_json(ob, placement)
        frame = sim.render(pose)
    finally:
        for oid in added:
            sim.remove_obstacle(oid)
    a, b = m.areas[ap.from_area], m.areas[ap.to_area]
    label = FrameLabel(
        id=frame_id,
        blocked=blocked,
        category=category,
        map=stem,
        passage=p.id,
        passage_segment=p.segment,
        target=(mx - 0.6 * dx, my - 0.6 * dy, level),
        instruction=f"Go from the {a.label} through the door into the {b.label}.",
        pose=(round(pose.x, 4), round(pose.y, 4), level, round(pose.yaw, 5)),
        distance_m=ap.distance_m,
        approach_deg=ap.approach_deg,
        heading_offset_deg=round(jitter, 2),
        obstacle=obstacle_json,
    )
    return LabelledFrame(label, frame.rgb, frame.depth)


def _place(
    sim: Any, ap: Placement, kind: str, aside: bool, rng: random.Random, spec: FrameSetSpec
) -> tuple[Any, str] | None:
    """An obstacle on the way (``aside=False``) or clearly off it; None if it does not fit."""
    level = ap.passage.level
    frame = ap.frame
    d = ap.distance_m
    for _ in range(10):
        ob = _obstacle(kind, 0.0, 0.0, level, rng)
        r = _half_extent(ob)
        if not aside:
            s = rng.uniform(0.9 + r, max(0.9 + r, d - 0.5 - r))  # distance ahead of the robot
            if s > d - 0.5 - r + 1e-9:
                return None
            t, placement = rng.uniform(-0.08, 0.08), "on_the_way"
            along = d - s  # from the midpoint towards the robot
        elif rng.random() < 0.7:
            s = rng.uniform(0.9, max(0.9, d - 0.3))
            t = rng.choice((-1, 1)) * (spec.clearance_m + r + rng.uniform(0.35, 0.8))
            placement, along = "beside_the_way", d - s
        else:
            along, t, placement = -rng.uniform(1.5, 2.5), rng.uniform(-0.3, 0.3), "beyond_passage"
        x, y = frame.at(along, t)
        if sim.world.area_at(x, y, level) is None or sim.world.collides(x, y, level, r + 0.05):
            continue
        return _moved(ob, x, y), placement
    return None


def _moved(spec: Any, x: float, y: float) -> Any:
    from dataclasses import replace

    return replace(spec, x=x, y=y)


def write_frame_set(spec: FrameSetSpec, folder: str | Path) -> list[FrameLabel]:
    """Generate the frame set into ``folder`` (which must not hold one yet); returns the labels."""
    folder = Path(folder)
    if (folder / "labels.jsonl").exists():
        from haltnav_agent.errors import UserError

        raise UserError(f"{folder} already holds a frame set (labels.jsonl); choose a new folder")
    labels = []
    for fr in generate_frames(spec):
        save_frame(folder, fr.label, fr.rgb, fr.depth)
        labels.append(fr.label)
    return labels


def summarise(labels: Sequence[FrameLabel]) -> dict[str, int]:
    """Frames per category."""
    out: dict[str, int] = {}
    for lb in labels:
        out[lb.category] = out.get(lb.category, 0) + 1
    return dict(sorted(out.items()))
