"""The simulator's detector: ground truth, limited to what the camera really sees, with noise.

An object is **visible** when the box it fills in the image (its class's 3-D box projected with
the camera's pinhole) is inside the frame and at least ``min_pixels`` depth pixels in that box lie
at the object's own depth (between its nearest and farthest corner, ``depth_tolerance_m``
either side): a wall or another object in front of it leaves no such pixel, so what is behind a
wall is never seen. Its centre must also be within ``max_range_m``.

The noise model (seeded, so a run repeats exactly for the same frames and seed):

- a visible object is **missed** with probability ``miss_rate + far_miss_rate * d / max_range_m``
  (``d`` its distance): far objects are missed more often;
- for each name asked, a **false positive** comes with probability ``false_positive_rate`` per
  frame, at a random image column, placed at the depth the image has there, with confidence
  drawn from 0.5 to 0.8 (a searcher must confirm before it trusts a detection);
- true detections have confidence ``0.95 - 0.35 * d / max_range_m``.

Positions come from the depth image (the median depth of the object's pixels along the box's
centre column), as a real depth camera would give them, not from the ground truth.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence

import numpy as np

from haltnav_agent.camera import focal_px, principal_point
from haltnav_agent.detect.common import bearing_of, map_point
from haltnav_agent.errors import UserError
from haltnav_agent.osmag.model import MapObject
from haltnav_agent.osmag.objects import class_of, footprint
from haltnav_agent.types import DetectionResult, ObjectDetection, Observation

__all__ = ["SimObjectDetector"]

_DEFAULT_CAMERA_HEIGHT_M = 0.88


class SimObjectDetector:
    """Ground-truth detection of the simulator's objects, seen through the camera.

    Args:
        objects: The objects in the simulated world (``Simulator.world.objects``).
        max_range_m: Farther objects are not detected.
        miss_rate: Chance of missing a visible object at the camera.
        far_miss_rate: Extra chance of a miss at ``max_range_m`` (linear in distance).
        false_positive_rate: Chance per frame and name of a detection where there is none.
        min_pixels: Depth pixels at the object's depth needed to count it as seen.
        depth_tolerance_m: Slack on the object's depth range.
        seed: Seeds the misses and false positives.
        name: The detector's name.
    """

    def __init__(
        self,
        objects: Sequence[MapObject] = (),
        *,
        max_range_m: float = 6.0,
        miss_rate: float = 0.1,
        far_miss_rate: float = 0.2,
        false_positive_rate: float = 0.01,
        min_pixels: int = 12,
        depth_tolerance_m: float = 0.25,
        seed: int = 0,
        name: str = "sim",
    ) -> None:
        for what, v in (
            ("miss_rate", miss_rate),
            ("far_miss_rate", far_miss_rate),
            ("false_positive_rate", false_positive_rate),
        ):
            if not 0.0 <= v <= 1.0:
                raise UserError(f"SimObjectDetector: {what} must be in [0, 1], got {v}")
        if max_range_m <= 0:
            raise UserError(f"SimObjectDetector: max_range_m must be > 0, got {max_range_m}")
        self.objects = tuple(objects)
        self.max_range_m = max_range_m
        self.miss_rate = miss_rate
        self.far_miss_rate = far_miss_rate
        self.false_positive_rate = false_positive_rate
        self.min_pixels = min_pixels
        self.depth_tolerance_m = depth_tolerance_m
        self.name = name
        self._rng = random.Random(seed)

    def detect(self, observation: Observation, names: Sequence[str]) -> DetectionResult:
        """The objects among ``names`` this frame shows (see the module docstring)."""
        wanted = {n.strip().casefold() for n in names}
        found: list[ObjectDetection] = []
        for o in self.objects:
            if o.name.casefold() not in wanted and o.object_class.casefold() not in wanted:
                continue
            seen = self.visible(observation, o)
            if seen is None:
                continue
            d = seen.distance_m or 0.0
            if self._rng.random() < self.miss_rate + self.far_miss_rate * d / self.max_range_m:
                continue
            found.append(seen)
        for n in sorted(wanted):
            if self._rng.random() < self.false_positive_rate:
                fp = self._false_positive(observation, n)
                if fp is not None:
                    found.append(fp)
        found.sort(key=lambda det: -det.confidence)
        return DetectionResult(tuple(found), self.name)

    def visible(self, observation: Observation, o: MapObject) -> ObjectDetection | None:
        """The noiseless detection of ``o`` in this frame; None where the camera cannot see it."""
        pose = observation.pose
        if o.level is not None and pose.level is not None and o.level != pose.level:
            return None
        depth = observation.depth
        if not depth.size:
            return None
        h, w = depth.shape[:2]
        f = focal_px(w, observation.hfov_deg)
        cx, cy = principal_point(w, h)
        cam_h = float(observation.info.get("camera_height_m", _DEFAULT_CAMERA_HEIGHT_M))
        cls = class_of(o.object_class)
        z0, z1 = cls.z, cls.z + cls.size[2]
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        cols, rows, fwds = [], [], []
        for x, y in footprint(o, cls):
            fwd = (x - pose.x) * c + (y - pose.y) * s
            right = (x - pose.x) * s - (y - pose.y) * c
            if fwd <= 0.05:
                return None  # beside or behind the camera: not in a forward view
            fwds.append(fwd)
            cols.append(cx + f * right / fwd)
            for z in (z0, z1):
                rows.append(cy + f * (cam_h - z) / fwd)
        if math.hypot(o.x - pose.x, o.y - pose.y) > self.max_range_m:
            return None
        c0, c1 = max(int(math.floor(min(cols))), 0), min(int(math.ceil(max(cols))), w - 1)
        r0, r1 = max(int(math.floor(min(rows))), 0), min(int(math.ceil(max(rows))), h - 1)
        if c0 > c1 or r0 > r1:
            return None
        patch = depth[r0 : r1 + 1, c0 : c1 + 1]
        tol = self.depth_tolerance_m
        mine = (patch > 0) & (patch >= min(fwds) - tol) & (patch <= max(fwds) + tol)
        if int(mine.sum()) < self.min_pixels:
            return None
        ys, xs = np.nonzero(mine)
        col = float(c0 + xs.mean())
        dist = float(np.median(patch[mine]))
        x, y = map_point(observation, col, dist)
        rng = math.hypot(o.x - pose.x, o.y - pose.y)
        return ObjectDetection(
            name=o.name,
            confidence=round(0.95 - 0.35 * rng / self.max_range_m, 3),
            bearing=bearing_of(observation, col),
            column=col,
            box=(
                float(c0 + xs.min()),
                float(r0 + ys.min()),
                float(c0 + xs.max()),
                float(r0 + ys.max()),
            ),
            distance_m=dist,
            x=x,
            y=y,
            level=pose.level,
        )

    def _false_positive(self, observation: Observation, name: str) -> ObjectDetection | None:
        depth = observation.depth
        if not depth.size:
            return None
        h, w = depth.shape[:2]
        col = self._rng.uniform(0, w - 1)
        conf = self._rng.uniform(0.5, 0.8)
        d = float(depth[h // 2, int(col)])
        if not d > 0 or d > self.max_range_m:
            return None
        x, y = map_point(observation, col, d)
        return ObjectDetection(
            name=name,
            confidence=round(conf, 3),
            bearing=bearing_of(observation, col),
            column=col,
            box=(col - 10, h / 2 - 10, col + 10, h / 2 + 10),
            distance_m=d,
            x=x,
            y=y,
            level=observation.pose.level,
        )
