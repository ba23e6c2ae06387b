"""What every detector does with an image box: a bearing, a depth and a map position."""

from __future__ import annotations

import math

import numpy as np

from haltnav_agent.camera import focal_px, principal_point
from haltnav_agent.types import ObjectDetection, Observation

__all__ = ["bearing_of", "detection_from_box", "map_point"]


def map_point(observation: Observation, column: float, forward_m: float) -> tuple[float, float]:
    """The floor-plane point ``forward_m`` ahead of the camera along image ``column``."""
    h, w = observation.depth.shape[:2] if observation.depth.size else observation.rgb.shape[:2]
    f = focal_px(w, observation.hfov_deg)
    cx, _ = principal_point(w, h)
    right = forward_m * (column - cx) / f
    p = observation.pose
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    # The camera looks along the heading; "right" is the heading turned clockwise.
    return (p.x + c * forward_m + s * right, p.y + s * forward_m - c * right)


def bearing_of(observation: Observation, column: float) -> float:
    """Radians from the heading to image ``column``, positive to the left."""
    h, w = observation.rgb.shape[:2]
    return -math.atan2(column - principal_point(w, h)[0], focal_px(w, observation.hfov_deg))


def detection_from_box(
    observation: Observation,
    name: str,
    confidence: float,
    box: tuple[float, float, float, float],
) -> ObjectDetection:
    """A detection for ``box`` (pixels): its bearing, depth and map point.

    The depth is the median of the valid depth pixels in the box (its fringe is background).
    """
    h, w = observation.rgb.shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    col = (x0 + x1) / 2.0
    bearing = bearing_of(observation, col)
    depth = observation.depth
    dist: float | None = None
    if depth.size:
        c0, c1 = max(int(math.floor(x0)), 0), min(int(math.ceil(x1)), w)
        r0, r1 = max(int(math.floor(y0)), 0), min(int(math.ceil(y1)), h)
        patch = depth[r0:r1, c0:c1]
        valid = patch[np.isfinite(patch) & (patch > 0)]
        if valid.size:
            dist = float(np.median(valid))
    x = y = None
    if dist is not None:
        x, y = map_point(observation, col, dist)
    return ObjectDetection(
        name=name,
        confidence=float(confidence),
        bearing=bearing,
        column=col,
        box=(x0, y0, x1, y1),
        distance_m=dist,
        x=x,
        y=y,
        level=observation.pose.level,
    )
