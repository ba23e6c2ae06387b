"""Camera model and passage geometry shared by the scorers and the monitor.

The camera is the level pinhole camera of :mod:`haltnav_agent.camera`, at ``camera_height_m``
and looking along the robot's heading. The robot frame has ``forward`` along the heading and
``left`` 90 degrees counter-clockwise of it, matching :class:`~haltnav_agent.types.Pose` (yaw 0
= east, counter-clockwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.camera import Pinhole, ray_slopes
from haltnav_agent.types import Pose, Snippet

__all__ = [
    "CameraModel",
    "PassageView",
    "passage_geometry",
    "passage_view",
    "wrap_angle",
]


def wrap_angle(a: float) -> float:
    """``a`` wrapped to ``[-pi, pi)``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class CameraModel(Pinhole):
    """A level pinhole camera.

    Attributes:
        width: Image width in pixels.
        height: Image height in pixels.
        hfov_deg: Horizontal field of view.
        camera_height_m: Height of the optical centre above the floor.
    """

    width: int
    height: int
    hfov_deg: float = 79.0
    camera_height_m: float = 0.88

    @property
    def fx(self) -> float:
        """Focal length in pixels (also ``fy``: square pixels)."""
        return self.focal

    def column_of_bearing(self, bearing: float) -> float:
        """The (fractional) image column that looks along ``bearing`` (radians, left positive)."""
        return self.cx - self.fx * math.tan(bearing)

    def row_of_floor_distance(self, forward_m: float) -> float:
        """The image row where the floor ``forward_m`` ahead appears (may be off-image)."""
        return self.cy + self.fx * self.camera_height_m / max(forward_m, 1e-6)

    def rays(
        self, row_step: int = 1, col_step: int = 1
    ) -> tuple[
        npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.intp], npt.NDArray[np.intp]
    ]:
        """Per-pixel ray slopes on a subsampled grid: ``(right/z, down/z, rows, cols)``."""
        return _rays(self.width, self.height, self.hfov_deg, row_step, col_step)


@lru_cache(maxsize=32)
def _rays(
    width: int, height: int, hfov_deg: float, row_step: int, col_step: int
) -> tuple[
    npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.intp], npt.NDArray[np.intp]
]:
    # Cached per image geometry: building the grids costs more than scoring a frame.
    rows = np.arange(row_step // 2, height, row_step, dtype=np.intp)
    cols = np.arange(col_step // 2, width, col_step, dtype=np.intp)
    col_slope, row_slope = ray_slopes(width, height, hfov_deg)
    slope_x, slope_y = np.meshgrid(
        col_slope[cols].astype(np.float32), row_slope[rows].astype(np.float32)
    )
    for a in (slope_x, slope_y, rows, cols):
        a.setflags(write=False)
    return slope_x, slope_y, rows, cols


@dataclass(frozen=True)
class PassageView:
    """Where the snippet's target passage (or target point) lies relative to the robot.

    Attributes:
        kind: ``passage`` when the snippet names a passage segment, else ``target``.
        distance_m: Planar distance from the robot to the passage midpoint (or the target).
        bearing: Angle of the midpoint from the heading, radians, left positive.
        forward_m: Midpoint coordinate along the heading.
        left_m: Midpoint coordinate to the left of the heading.
        width_m: The passage's width (0 for a target point).
        end_a: First passage endpoint in the robot frame ``(forward, left)``.
        end_b: Second endpoint in the robot frame.
    """

    kind: Literal["passage", "target"]
    distance_m: float
    bearing: float
    forward_m: float
    left_m: float
    width_m: float
    end_a: tuple[float, float]
    end_b: tuple[float, float]

    def in_view(self, hfov_deg: float, margin_deg: float = 0.0) -> bool:
        """True when the midpoint is in front and inside the horizontal field of view."""
        half = math.radians(max(hfov_deg / 2.0 - margin_deg, 0.0))
        return self.forward_m > 0.0 and abs(self.bearing) <= half


def _to_robot(pose: Pose, x: float, y: float) -> tuple[float, float]:
    dx, dy = x - pose.x, y - pose.y
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return (c * dx + s * dy, -s * dx + c * dy)


def passage_view(snippet: Snippet, pose: Pose) -> PassageView:
    """Locate the snippet's target passage (or its target point) in the robot frame."""
    if snippet.passage_segment is not None:
        (ax, ay), (bx, by) = snippet.passage_segment
        mx, my = (ax + bx) / 2.0, (ay + by) / 2.0
        kind: Literal["passage", "target"] = "passage"
        width = math.hypot(bx - ax, by - ay)
        end_a, end_b = _to_robot(pose, ax, ay), _to_robot(pose, bx, by)
    else:
        mx, my = snippet.target.x, snippet.target.y
        kind, width = "target", 0.0
        end_a = end_b = _to_robot(pose, mx, my)
    fwd, left = _to_robot(pose, mx, my)
    return PassageView(
        kind=kind,
        distance_m=math.hypot(fwd, left),
        bearing=math.atan2(left, fwd),
        forward_m=fwd,
        left_m=left,
        width_m=width,
        end_a=end_a,
        end_b=end_b,
    )


def passage_geometry(
    pose: Pose | None, segment: tuple[tuple[float, float], tuple[float, float]] | None
) -> tuple[float | None, float | None]:
    """Distance (m) and bearing (rad, + = left) of a passage's midpoint seen from ``pose``.

    Returns ``(None, None)`` when either is unknown.
    """
    if pose is None or segment is None:
        return (None, None)
    (x0, y0), (x1, y1) = segment
    mx, my = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    dist = math.hypot(mx - pose.x, my - pose.y)
    bearing = math.atan2(my - pose.y, mx - pose.x) - pose.yaw
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    return (dist, bearing)
