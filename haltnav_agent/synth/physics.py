"""The physics engine of failure injection: obstacles at bottleneck passages, in the simulator.

For every bottleneck approach on expert routes (:mod:`haltnav_agent.synth.bottlenecks`) it
records frames at several distances before the passage, with yaw jitter: the clear view, the
view with an obstacle injected at or just before the passage (a closed door, a box across the
opening, a group of people, a row of wet-floor signs), for some approaches one across the way
a metre or so before the passage, and, as hard negatives, the view with an obstacle beside the
door or beyond it. The label comes from the geometry, not from the intent: a frame is ``halt``
when a robot of ``label_radius_m`` can no longer drive from the camera's pose through the
passage while keeping within ``label_band_m`` of the straight way there (the rule the depth
scorer judges by), else ``no_halt``. Poses whose passage is out of view, hidden behind a wall
or not reachable straight even when clear are dropped. Deterministic by seed.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.geodesic import GeodesicGrid
from haltnav_agent.executor.sim.obstacles import ObstacleSpec
from haltnav_agent.executor.sim.placing import PassageFrame, make_obstacle, row_across
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.synth.bottlenecks import Approach, approach_poses, find_approaches, inward_normal
from haltnav_agent.synth.types import Label, PlanContext, TrainingFrame, passage_geometry
from haltnav_agent.types import Pose

__all__ = ["OBSTACLE_KINDS", "PhysicsConfig", "PhysicsSummary", "run_physics"]

OBSTACLE_KINDS: tuple[str, ...] = ("door", "box", "people", "wet_floor_sign")


@dataclass(frozen=True)
class PhysicsConfig:
    """Knobs of the physics engine (defaults documented once, here).

    Attributes:
        frames: Stop after this many frames.
        seed: Seeds routes, placements, jitter and obstacle looks.
        distances: Nominal camera distances before the passage, metres.
        distances_per_round: Distances drawn from ``distances`` per approach and round, so
            that a small frame budget still visits every approach.
        yaw_jitter_deg: Uniform yaw jitter around facing the passage.
        wide_yaw_fraction: Share of poses with a wide jitter (``wide_yaw_deg``) instead, so
            the passage is also seen off-centre.
        wide_yaw_deg: That wide jitter.
        kinds: Obstacle kinds used for blocking; passes over the approaches cycle through them.
        aside_fraction: Share of poses that also get a hard negative (an obstacle beside the
            way), where a free spot for one exists.
        midway_fraction: Share of approaches that also get an obstacle across the way 0.7 to
            1.6 m before the passage (a halt in a corridor, often passable in a wide room).
        narrow_m: Passages narrower than this are bottlenecks.
        label_radius_m: Half the width a robot needs (robot width 0.5 m + 0.1 m margin).
        label_band_m: How far the robot's centre may leave the straight way to the passage
            and still count as on it (the depth scorer's lateral slack).
        min_visible_fraction: An obstacle frame is kept only if at least this share of its
            pixels differs from the clear frame.
        max_routes_per_map: Route queries per map.
        width: Image width.
        height: Image height.
    """

    frames: int = 2000
    seed: int = 0
    distances: tuple[float, ...] = (0.8, 1.2, 1.7, 2.3, 3.0, 4.0)
    distances_per_round: int = 3
    yaw_jitter_deg: float = 8.0
    wide_yaw_fraction: float = 0.25
    wide_yaw_deg: float = 25.0
    kinds: tuple[str, ...] = OBSTACLE_KINDS
    aside_fraction: float = 0.5
    midway_fraction: float = 0.6
    narrow_m: float = 1.5
    label_radius_m: float = 0.3
    label_band_m: float = 0.25
    min_visible_fraction: float = 0.005
    max_routes_per_map: int = 120
    width: int = 320
    height: int = 240


@dataclass(frozen=True)
class PhysicsSummary:
    """What a physics run produced.

    Attributes:
        status: ``complete`` (reached ``frames``) or ``exhausted`` (ran out of approaches).
        frames: Frames emitted.
        approaches: Bottleneck approaches found, per map.
        dropped: Poses dropped, by reason.
        labels: Frames per label.
    """

    status: Literal["complete", "exhausted"]
    frames: int
    approaches: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)
    labels: dict[str, int] = field(default_factory=dict)


def _safe(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9]", "", s.replace("-", "m"))


def _obstacles(
    kind: str,
    ap: Approach,
    rng: np.random.Generator,
    *,
    aside: bool,
    free: Callable[[float, float], bool] | None = None,
) -> list[ObstacleSpec]:
    """Specs for one obstacle of ``kind`` in front of (or, ``aside``, beside) the passage.

    Aside obstacles stand next to a door jamb within a metre of the passage (where the label
    check looks and the approaching camera sees them) or 1.4-2.4 m beyond it, seen through
    it; ``free`` rejects spots inside a wall (both sides are tried). Returns ``[]`` when no
    spot is free.
    """
    p = ap.passage
    w = max(p.width, 1e-6)
    frame = PassageFrame.of(p, inward_normal(p, ap.from_area), ap.level)
    along = frame.along_yaw
    lv = ap.level
    if aside:
        first = 1.0 if rng.random() < 0.5 else -1.0
        if rng.random() < 0.5:
            # Beside a door jamb on the near side.
            off, back = w / 2.0 + float(rng.uniform(0.15, 0.45)), float(rng.uniform(0.5, 1.1))
        else:
            # Beyond the passage, seen through it: in the next area, not on the way to it.
            off, back = float(rng.uniform(0.0, 0.4)), -float(rng.uniform(1.4, 2.4))
        for side in (first, -first):
            x, y = frame.at(back, off, side)
            if free is None or free(x, y):
                break
        else:
            return []
        if kind == "box":
            size = (
                float(rng.uniform(0.35, 0.55)),
                float(rng.uniform(0.35, 0.55)),
                float(rng.uniform(0.4, 0.8)),
            )
            return [make_obstacle("box", x, y, lv, size=size, yaw=along)]
        if kind == "people":
            seed = int(rng.integers(1 << 30))
            return [make_obstacle("people", x, y, lv, count=1, spread=0.0, seed=seed)]
        return [make_obstacle("wet_floor_sign", x, y, lv, yaw=along)]
    if kind == "box":
        depth = float(rng.uniform(0.35, 0.55))
        back = 0.2 + depth / 2.0
        length = float(rng.uniform(0.8, 1.0)) * w + 0.1
        size = (length, depth, float(rng.uniform(0.5, 1.0)))
        x, y = frame.at(back)
        return [make_obstacle("box", x, y, lv, size=size, yaw=along)]
    if kind == "people":
        count = int(np.clip(math.ceil(w / 0.55), 1, 4))
        x, y = frame.at(0.45)
        spread = max(0.0, w - 0.45)
        seed = int(rng.integers(1 << 30))
        return [make_obstacle("people", x, y, lv, count=count, spread=spread, seed=seed)]
    # Signs in a row across the opening, their long side along it.
    n = max(1, math.ceil(w / 0.55))
    return row_across(frame, 0.3, np.linspace(-w / 2 + w / (2 * n), w / 2 - w / (2 * n), n))


def _midway(
    kind: str,
    ap: Approach,
    back: float,
    rng: np.random.Generator,
    free: Callable[[float, float], bool],
) -> list[ObstacleSpec]:
    """An obstacle across the approach ``back`` metres before the passage ([] if no room)."""
    p = ap.passage
    frame = PassageFrame.of(p, inward_normal(p, ap.from_area), ap.level)
    x, y = frame.at(back)
    if not free(x, y):
        return []
    along = frame.along_yaw
    lv = ap.level
    if kind == "box":
        # From a carton to a pallet, at any angle: small ones block a straight way as well.
        size = (
            float(rng.uniform(0.4, 1.4)),
            float(rng.uniform(0.4, 0.7)),
            float(rng.uniform(0.4, 1.0)),
        )
        return [make_obstacle("box", x, y, lv, size=size, yaw=float(rng.uniform(0.0, math.pi)))]
    if kind == "people":
        count = int(rng.integers(2, 4))
        spread = float(rng.uniform(0.6, 1.1))
        seed = int(rng.integers(1 << 30))
        return [make_obstacle("people", x, y, lv, count=count, spread=spread, seed=seed)]
    n = int(rng.integers(2, 4))
    return row_across(frame, back, np.linspace(-0.25 * (n - 1), 0.25 * (n - 1), n), yaw=along)


class _Scene:
    """One map's simulator plus the inflated grid that decides labels."""

    def __init__(self, sim: Simulator, label_radius_m: float, band_m: float) -> None:
        self.sim = sim
        self.band_m = band_m
        self.grid = GeodesicGrid(sim.world, resolution=0.1, radius=label_radius_m)

    def passable(self, ap: Approach, pose: Pose | None = None) -> bool:
        """Can a robot of the label radius get through the passage (obstacles included)?

        Without ``pose``: from 1 m before the passage to 0.65 m past it, anywhere in a disc
        around it (is the passage usable at all). With ``pose``: from the robot to 0.65 m past
        the passage, its centre staying within ``band_m`` of the way a robot drives there
        (straight to the point 1 m before the passage on its normal, then straight through),
        the rule the depth scorer judges by: an obstacle the robot would have to leave the
        way for blocks it, one beside the way does not.
        """
        spec, free = self.grid.free_mask(ap.level)
        mx, my = ap.passage.midpoint
        nx, ny = inward_normal(ap.passage, ap.from_area)
        c = spec.cell(mx, my)
        if c is None:
            return False
        end = (mx - nx * 0.65, my - ny * 0.65)
        if pose is None:
            reach = max(1.4, ap.passage.width / 2.0 + 0.9)
            r = int(math.ceil(reach / spec.res))
            iy0, iy1 = max(0, c[0] - r), min(spec.ny, c[0] + r + 1)
            ix0, ix1 = max(0, c[1] - r), min(spec.nx, c[1] + r + 1)
            yy, xx = np.mgrid[iy0:iy1, ix0:ix1]
            region = (np.hypot(yy - c[0], xx - c[1]) <= r).astype(np.uint8)
            start = (mx + nx * 1.05, my + ny * 1.05)
        else:
            start = (pose.x, pose.y)
            along = (pose.x - mx) * nx + (pose.y - my) * ny
            turn = (mx + nx * min(1.0, max(along, 0.0)), my + ny * min(1.0, max(along, 0.0)))
            way = [start, turn, end]
            pad = int(math.ceil((self.band_m + 0.5) / spec.res))
            cells = [spec.cell(x, y) for x, y in way]
            if any(q is None for q in cells):
                return False
            ys = [q[0] for q in cells if q is not None]
            xs = [q[1] for q in cells if q is not None]
            iy0, iy1 = max(0, min(ys) - pad), min(spec.ny, max(ys) + pad + 1)
            ix0, ix1 = max(0, min(xs) - pad), min(spec.nx, max(xs) + pad + 1)
            region = np.zeros((iy1 - iy0, ix1 - ix0), np.uint8)
            pts = np.array(
                [[(x - spec.x0) / spec.res - ix0, (y - spec.y0) / spec.res - iy0] for x, y in way],
                np.int32,
            )
            width = 2 * int(round(self.band_m / spec.res)) + 1
            cv2.polylines(region, [pts], False, 1, thickness=width)
        win = free[iy0:iy1, ix0:ix1].astype(np.uint8) & region
        _, lab = cv2.connectedComponents(win, connectivity=8)

        def comp(px: float, py: float) -> set[int]:
            cell = spec.cell(px, py)
            if cell is None:
                return set()
            k = max(1, int(0.3 / spec.res))
            cy, cx = cell[0] - iy0, cell[1] - ix0
            patch = lab[max(0, cy - k) : cy + k + 1, max(0, cx - k) : cx + k + 1]
            return {int(v) for v in np.unique(patch) if v}

        return bool(comp(*start) & comp(*end))

    def visible(self, pose: Pose, depth: npt.NDArray[np.float32], ap: Approach) -> bool:
        """Is the passage midpoint inside the view and not hidden behind a wall?"""
        dist, bearing = passage_geometry(pose, ap.passage.segment)
        assert dist is not None and bearing is not None
        cam = self.sim.camera
        half = math.radians(cam.hfov_deg) / 2.0
        if abs(bearing) > half * 0.85:
            return False
        u = int(round((cam.width - 1) / 2.0 - cam.focal * math.tan(bearing)))
        v = int(round((cam.height - 1) / 2.0))
        col = depth[max(0, v - 2) : v + 3, max(0, u - 1) : u + 2]
        seen = float(np.median(col))
        z = dist * math.cos(bearing)
        return seen <= 0.0 or seen >= z - 0.25


def _frame(
    ap: Approach,
    pose: Pose,
    rgb: npt.NDArray[np.uint8],
    depth: npt.NDArray[np.float32],
    *,
    label: Label,
    kind: str,
    placement: Literal["blocking", "aside", "none"],
    fid: str,
    hfov: float,
    extra: dict[str, Any],
) -> TrainingFrame:
    s = ap.snippet
    ctx = PlanContext(
        route_areas=ap.route_areas,
        instruction=s.instruction,
        target_passage=ap.passage.id,
        from_area=ap.from_area.label,
        to_area=ap.to_area.label,
        passage_segment=ap.passage.segment,
        target=(s.target.x, s.target.y),
    )
    return TrainingFrame(
        rgb=rgb,
        depth=depth,
        label=label,
        obstacle_kind=kind,
        scene=ap.scene,
        source="physics",
        context=ctx,
        pose=pose,
        hfov_deg=hfov,
        frame_id=fid,
        placement=placement,
        extra=extra,
    )


@dataclass(frozen=True, eq=False)
class _View:
    """One rendered pose of one variant (clear, blocking or aside)."""

    index: int
    nominal_m: float
    pose: Pose
    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]
    halt: bool = False


def _record(
    sc: _Scene,
    ap: Approach,
    kind: str,
    rng: np.random.Generator,
    config: PhysicsConfig,
    dropped: Counter[str],
) -> list[tuple[str, str, list[_View]]]:
    """Render one approach clear and with its obstacles: ``(variant, kind, views)``.

    Each obstacle view carries its own label: whether the robot, from that pose, can still
    get through the passage (see :meth:`_Scene.passable`).
    """
    n = len(config.distances)
    poses = approach_poses(
        ap,
        sorted(rng.choice(config.distances, min(config.distances_per_round, n), replace=False)),
        rng,
        lambda x, y: not sc.sim.world.collides(x, y, ap.level, 0.25),
        yaw_jitter_deg=config.yaw_jitter_deg,
        wide_yaw_deg=config.wide_yaw_deg,
        wide_fraction=config.wide_yaw_fraction,
    )
    clear: list[_View] = []
    for j, (d, pose) in enumerate(poses):
        fr = sc.sim.render(pose)
        if not sc.visible(pose, fr.depth, ap):
            dropped["passage_not_visible"] += 1
        elif not sc.passable(ap, pose):
            # Walls alone leave no straight way from here: no label would be honest.
            dropped["no_clear_way"] += 1
        else:
            clear.append(_View(j, d, pose, fr.rgb, fr.depth))
    if not clear:
        return []
    out: list[tuple[str, str, list[_View]]] = [("clear", "none", clear)]
    spot_free = lambda x, y: not sc.sim.world.collides(x, y, ap.level, 0.3)  # noqa: E731
    movable = [k for k in config.kinds if k != "door"] or ["box"]
    # (variant, kind, specs or None for a closed door, nearest nominal distance to keep)
    variants: list[tuple[str, str, list[ObstacleSpec] | None, float]] = [
        ("block", kind, None if kind == "door" else _obstacles(kind, ap, rng, aside=False), 0.0)
    ]
    if rng.random() < config.midway_fraction:
        mk = movable[int(rng.integers(len(movable)))]
        back = float(rng.uniform(0.7, 1.6))
        midway = _midway(mk, ap, back, rng, spot_free)
        if midway:
            variants.append(("midway", mk, midway, back + 0.6))
    if config.aside_fraction > 0:
        ak = movable[int(rng.integers(len(movable)))]
        aside = _obstacles(ak, ap, rng, aside=True, free=spot_free)
        if aside:
            variants.append(("aside", ak, aside, 0.0))
    for name, k, specs, nearest in variants:
        if specs is None:
            ids = [sc.sim.close_passage(ap.passage.id)]
        else:
            ids = [sc.sim.add_obstacle(spec) for spec in specs]
        try:
            views = []
            for v in clear:
                if v.nominal_m < nearest or (
                    name == "aside" and rng.random() >= config.aside_fraction
                ):
                    continue
                if sc.sim.world.collides(v.pose.x, v.pose.y, v.pose.level, 0.2):
                    dropped["robot_in_obstacle"] += 1
                    continue
                fr = sc.sim.render(v.pose)
                # An obstacle the camera does not see teaches nothing (and would make a halt
                # frame identical to a clear one).
                if np.mean(np.any(fr.rgb != v.rgb, axis=2)) < config.min_visible_fraction:
                    dropped["obstacle_not_visible"] += 1
                    continue
                halt = not sc.passable(ap, v.pose)
                views.append(_View(v.index, v.nominal_m, v.pose, fr.rgb, fr.depth, halt))
        finally:
            for oid in ids:
                sc.sim.remove_obstacle(oid)
        out.append((name, k, views))
    return out


def run_physics(
    maps: Sequence[str | Path],
    sink: Callable[[TrainingFrame], None],
    config: PhysicsConfig = PhysicsConfig(),  # noqa: B008 - frozen, so sharing it is safe
) -> PhysicsSummary:
    """Record labelled frames over ``maps`` into ``sink`` until ``config.frames`` are made.

    Each round visits every approach (in a seeded order) with the next obstacle kind, so the
    kinds are spread evenly over scenes; rounds repeat with fresh jitter until enough frames.

    Raises:
        UserError: No map given, a map that cannot be read, or unknown obstacle kinds.
    """
    from haltnav_agent.agent.compose import sim_world
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    bad = [k for k in config.kinds if k not in OBSTACLE_KINDS]
    if bad or not config.kinds:
        raise UserError(f"unknown obstacle kinds {bad or '(none)'}; choose from {OBSTACLE_KINDS}")
    if not maps:
        raise UserError("give at least one map")
    rng = np.random.default_rng(config.seed)
    scenes: list[tuple[_Scene, Approach]] = []
    found: dict[str, int] = {}
    for ref in maps:
        path = bundled_map(ref)
        world = sim_world(load_map(path), width=config.width, height=config.height)
        m = world.map
        sc = _Scene(world.simulator, config.label_radius_m, config.label_band_m)
        aps = find_approaches(
            m,
            world.planner,
            path.stem,
            rng,
            max_routes=config.max_routes_per_map,
            narrow_m=config.narrow_m,
        )
        # Approaches a robot cannot cross even when clear say nothing about obstacles.
        usable = [a for a in aps if sc.passable(a)]
        found[path.stem] = len(usable)
        scenes.extend((sc, a) for a in usable)
    order = [scenes[int(i)] for i in rng.permutation(len(scenes))]
    dropped: Counter[str] = Counter()
    labels: Counter[str] = Counter()
    made = 0
    for rnd in range(len(config.kinds) * 4):
        for i, (sc, ap) in enumerate(order):
            if made >= config.frames:
                break
            kind = config.kinds[(i + rnd) % len(config.kinds)]
            base = f"{_safe(ap.map_name)}_{_safe(ap.passage.id)}_{_safe(ap.from_area.id)}_r{rnd}"
            info = {
                "round": rnd,
                "reason": ap.reason,
                "passage_width_m": round(ap.passage.width, 3),
            }
            for name, k, views in _record(sc, ap, kind, rng, config, dropped):
                for v in views[: config.frames - made]:
                    halt = v.halt
                    placement: Literal["blocking", "aside", "none"] = (
                        "none" if name == "clear" else ("blocking" if halt else "aside")
                    )
                    label: Label = "halt" if halt else "no_halt"
                    extra = {**info, "distance_nominal_m": v.nominal_m, "variant": name}
                    sink(
                        _frame(
                            ap,
                            v.pose,
                            v.rgb,
                            v.depth,
                            label=label,
                            kind=k,
                            placement=placement,
                            fid=f"{base}_{v.index}_{name}",
                            hfov=sc.sim.camera.hfov_deg,
                            extra=extra,
                        )
                    )
                    labels[label] += 1
                    made += 1
        if not order or made >= config.frames:
            break
    return PhysicsSummary(
        status="complete" if made >= config.frames else "exhausted",
        frames=made,
        approaches=found,
        dropped=dict(dropped),
        labels=dict(labels),
    )
