"""An egocentric obstacle memory built from depth images, and A* over it.

This is what the built-in policy "sees": obstacle cells marked from depth pixels that lie between
the floor and the robot's height, in the odometry (map) frame, remembered for one snippet. Cells
never seen are free (planning under the free-space assumption), so the policy explores around what
it has not seen yet and reroutes as soon as it sees it.

Cells a later image sees through (the floor or a farther obstacle visible beyond them) are
cleared again, so a person who walked on, a phantom cell from a noisy depth pixel or a wall
marked from a pose estimate that has since been corrected do not block the plan for the rest of
the snippet. Marks the robot did not see (a bump, the door jambs it knows from the map) stay.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.camera import ray_slopes
from haltnav_agent.types import Pose

__all__ = ["DepthCamera", "LocalMap", "obstacle_points"]

_SQRT2 = math.sqrt(2.0)
_NEIGHBOURS = ((1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)) + tuple(
    (dx, dy, _SQRT2) for dx in (1, -1) for dy in (1, -1)
)


@dataclass(frozen=True)
class DepthCamera:
    """How to turn a depth image into points: a level pinhole camera with square pixels.

    Attributes:
        hfov_deg: Horizontal field of view.
        height_m: Optical centre above the floor.
        floor_tolerance_m: Points lower than this are floor.
        max_height_m: Points higher than this pass over the robot.
        max_range_m: Depth beyond this is ignored (0 means no return).
    """

    hfov_deg: float = 79.0
    height_m: float = 0.88
    floor_tolerance_m: float = 0.08
    max_height_m: float = 1.8
    max_range_m: float = 8.0


def obstacle_points(
    depth: npt.NDArray[np.float32], cam: DepthCamera, *, row_step: int = 3, col_step: int = 2
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Obstacle points in the robot frame ``(forward, left)`` from a z-depth image."""
    h, w = depth.shape
    col_slope, row_slope = ray_slopes(w, h, cam.hfov_deg)
    rows = np.arange(row_step // 2, h, row_step)
    cols = np.arange(col_step // 2, w, col_step)
    d = depth[np.ix_(rows, cols)].astype(np.float64)
    down = row_slope[rows][:, None]
    right = col_slope[cols][None, :]
    up = cam.height_m - down * d
    ok = (d > 0.0) & (d < cam.max_range_m) & (up > cam.floor_tolerance_m) & (up < cam.max_height_m)
    fwd = d[ok]
    left = -(np.broadcast_to(right, d.shape)[ok]) * fwd
    return fwd, left


class LocalMap:
    """A growing occupancy grid in the map frame.

    Args:
        resolution: Cell size in metres.
    """

    def __init__(self, resolution: float = 0.1) -> None:
        self.res = resolution
        self.x0 = self.y0 = 0.0
        self.occ = np.zeros((0, 0), dtype=np.uint8)
        self.sticky = np.zeros((0, 0), dtype=np.uint8)
        self._clear: npt.NDArray[np.float32] | None = None
        self.version = 0

    # ---- geometry --------------------------------------------------------------------------

    def ensure(self, xmin: float, ymin: float, xmax: float, ymax: float) -> None:
        """Grow the grid (keeping what it holds) so that it covers the box."""
        if self.occ.size:
            xmin, ymin = min(xmin, self.x0), min(ymin, self.y0)
            xmax = max(xmax, self.x0 + self.occ.shape[1] * self.res)
            ymax = max(ymax, self.y0 + self.occ.shape[0] * self.res)
        nx0 = math.floor(xmin / self.res) * self.res
        ny0 = math.floor(ymin / self.res) * self.res
        nw = math.ceil((xmax - nx0) / self.res) + 1
        nh = math.ceil((ymax - ny0) / self.res) + 1
        if self.occ.size and (nw, nh) == (self.occ.shape[1], self.occ.shape[0]):
            return
        grid = np.zeros((nh, nw), dtype=np.uint8)
        sticky = np.zeros((nh, nw), dtype=np.uint8)
        if self.occ.size:
            ox = round((self.x0 - nx0) / self.res)
            oy = round((self.y0 - ny0) / self.res)
            grid[oy : oy + self.occ.shape[0], ox : ox + self.occ.shape[1]] = self.occ
            sticky[oy : oy + self.occ.shape[0], ox : ox + self.occ.shape[1]] = self.sticky
        self.occ, self.sticky, self.x0, self.y0 = grid, sticky, nx0, ny0
        self._touch()

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """``(col, row)`` of a point (may be outside the grid)."""
        return (math.floor((x - self.x0) / self.res), math.floor((y - self.y0) / self.res))

    def centre(self, col: int, row: int) -> tuple[float, float]:
        """The map point at a cell's centre."""
        return (self.x0 + (col + 0.5) * self.res, self.y0 + (row + 0.5) * self.res)

    def inside(self, col: int, row: int) -> bool:
        """True when the cell is on the grid."""
        return 0 <= row < self.occ.shape[0] and 0 <= col < self.occ.shape[1]

    # ---- marking ---------------------------------------------------------------------------

    def mark(
        self, xs: npt.NDArray[np.float64], ys: npt.NDArray[np.float64], *, sticky: bool = False
    ) -> int:
        """Mark map points as obstacles; returns how many cells were new.

        ``sticky`` marks are never cleared by what a later image sees (bumps, known walls).
        """
        if xs.size == 0:
            return 0
        c = np.floor((xs - self.x0) / self.res).astype(np.intp)
        r = np.floor((ys - self.y0) / self.res).astype(np.intp)
        ok = (c >= 0) & (r >= 0) & (c < self.occ.shape[1]) & (r < self.occ.shape[0])
        c, r = c[ok], r[ok]
        new = int(np.count_nonzero(self.occ[r, c] == 0))
        if sticky:
            self.sticky[r, c] = 1
        if new:
            self.occ[r, c] = 1
            self._touch()
        return new

    def mark_segment(self, a: tuple[float, float], b: tuple[float, float]) -> None:
        """Mark the cells along a segment (a known wall; the mark is sticky)."""
        n = max(2, math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / (self.res / 2.0)) + 1)
        t = np.linspace(0.0, 1.0, n)
        self.mark(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), sticky=True)

    def integrate(self, depth: npt.NDArray[np.float32], pose: Pose, cam: DepthCamera) -> int:
        """Clear what the image sees through, then mark the obstacles it shows; new cells."""
        self.clear_seen(depth, pose, cam)
        fwd, left = obstacle_points(depth, cam)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        return self.mark(pose.x + c * fwd - s * left, pose.y + s * fwd + c * left)

    def clear_seen(
        self,
        depth: npt.NDArray[np.float32],
        pose: Pose,
        cam: DepthCamera,
        *,
        margin_m: float = 0.25,
        col_step: int = 4,
    ) -> int:
        """Clear the non-sticky cells the image sees through; returns how many were cleared.

        Along each image column the view is free up to the nearest obstacle pixel, or to the
        farthest floor pixel where the column shows none; the free fan stops ``margin_m``
        short of it (depth noise and cell edges). Columns without a reading clear nothing.
        """
        if not self.occ.any():
            return 0
        h, w = depth.shape
        col_slope, row_slope = ray_slopes(w, h, cam.hfov_deg)
        cols = np.arange(col_step // 2, w, col_step)
        d = depth[::2, cols].astype(np.float64)
        down = row_slope[::2][:, None]
        up = cam.height_m - down * d
        ok = (d > 0.0) & (d < cam.max_range_m)
        obst = ok & (up > cam.floor_tolerance_m) & (up < cam.max_height_m)
        floor = ok & (up <= cam.floor_tolerance_m)
        near_obst = np.where(obst, d, np.inf).min(axis=0)
        far_floor = np.where(floor, d, 0.0).max(axis=0)
        reach = np.where(np.isfinite(near_obst), near_obst, far_floor) - margin_m
        if not (reach > 0.3).any():
            return 0
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        right = col_slope[cols]
        pts = [self.cell(pose.x, pose.y)]
        for f, k in zip(np.maximum(reach, 0.0), right, strict=True):
            left = -k * f
            pts.append(self.cell(pose.x + c * f - s * left, pose.y + s * f + c * left))
        mask = np.zeros(self.occ.shape, np.uint8)
        cv2.fillPoly(mask, [np.asarray(pts, np.int32)], 1)
        hit = (mask > 0) & (self.occ > 0) & (self.sticky == 0)
        n = int(np.count_nonzero(hit))
        if n:
            self.occ[hit] = 0
            self._touch()
        return n

    def _touch(self) -> None:
        self._clear = None
        self.version += 1

    # ---- queries ---------------------------------------------------------------------------

    def clearance(self) -> npt.NDArray[np.float32]:
        """Metres from each cell centre to the nearest obstacle cell centre (inf if none)."""
        if self._clear is None:
            if not self.occ.any():
                self._clear = np.full(self.occ.shape, np.inf, dtype=np.float32)
            else:
                free = (self.occ == 0).astype(np.uint8)
                dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
                self._clear = (dist * self.res).astype(np.float32)
        return self._clear

    def clearance_at(self, x: float, y: float) -> float:
        """Clearance at a point (inf off the grid)."""
        col, row = self.cell(x, y)
        if not self.inside(col, row):
            return math.inf
        return float(self.clearance()[row, col])

    def occupied_at(self, x: float, y: float) -> bool:
        """True when the point's cell is an obstacle."""
        col, row = self.cell(x, y)
        return self.inside(col, row) and bool(self.occ[row, col])

    def plan(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        *,
        hard_m: float,
        soft_m: float,
        soft_weight: float = 3.0,
        goal_tolerance_m: float = 0.0,
    ) -> list[tuple[float, float]] | None:
        """A* from ``start`` to ``goal`` over cells with clearance >= ``hard_m``.

        Cells closer than ``soft_m`` to an obstacle cost more, so paths keep off walls and pass
        doors centred. The start cell is always allowed (the robot may stand close to a wall).
        When the goal cell is blocked, the passable cell nearest to it within
        ``goal_tolerance_m`` is the goal instead.

        Returns:
            Cell-centre waypoints from start to goal, or None when no path exists on the grid.
        """
        clear = self.clearance()
        h, w = clear.shape
        sc, sr = self.cell(*start)
        gc, gr = self.cell(*goal)
        if not (self.inside(sc, sr) and self.inside(gc, gr)):
            return None
        span = max(soft_m - hard_m, 1e-6)
        pen = np.clip((soft_m - clear) / span, 0.0, 1.0)
        cost = (1.0 + soft_weight * pen * pen).ravel().tolist()
        passable = (clear >= hard_m).ravel().tolist()
        s_idx, g_idx = sr * w + sc, gr * w + gc
        passable[s_idx] = True
        if not passable[g_idx]:
            # The passable cell nearest the goal stands in for it (a goal by a wall).
            k = math.ceil(goal_tolerance_m / self.res)
            best: tuple[float, int] | None = None
            for dr in range(-k, k + 1):
                for dc in range(-k, k + 1):
                    r, c = gr + dr, gc + dc
                    d = math.hypot(dr, dc)
                    ok = d <= k and 0 <= r < h and 0 <= c < w and passable[r * w + c]
                    if ok and (best is None or d < best[0]):
                        best = (d, r * w + c)
            if best is None:
                return None
            g_idx = best[1]
            gc, gr = g_idx % w, g_idx // w
        if not _connected(clear >= hard_m, (sc, sr), (gc, gr)):
            # A failed A* expands every reachable cell in Python; the flood fill in C says
            # the same at once (8-connected moves are a superset of A*'s).
            return None
        goals = {g_idx}
        found = _astar(s_idx, goals, (gc, gr), w, h, cost, passable)
        if found is None:
            return None
        return [self.centre(i % w, i // w) for i in found]


def _connected(passable: npt.NDArray[np.bool_], a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether cells ``a`` and ``b`` (``(col, row)``) are 8-connected through passable cells."""
    mask = passable.astype(np.uint8)
    mask[a[1], a[0]] = mask[b[1], b[0]] = 1
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    return bool(labels[a[1], a[0]] == labels[b[1], b[0]])


def _astar(
    start: int,
    goals: set[int],
    goal_cell: tuple[int, int],
    w: int,
    h: int,
    cost: Sequence[float],
    passable: Sequence[bool],
) -> list[int] | None:
    gc, gr = goal_cell

    def heur(i: int) -> float:
        dx, dy = abs(i % w - gc), abs(i // w - gr)
        return max(dx, dy) + (_SQRT2 - 1.0) * min(dx, dy)

    g = {start: 0.0}
    parent = {start: -1}
    heap = [(heur(start), 0.0, start)]
    closed: set[int] = set()
    while heap:
        _, gi, i = heapq.heappop(heap)
        if i in closed:
            continue
        if i in goals:
            out = [i]
            while parent[out[-1]] >= 0:
                out.append(parent[out[-1]])
            return out[::-1]
        closed.add(i)
        x, y = i % w, i // w
        ci = cost[i]
        for dx, dy, step in _NEIGHBOURS:
            nx, ny = x + dx, y + dy
            if nx < 0 or ny < 0 or nx >= w or ny >= h:
                continue
            j = ny * w + nx
            if j in closed or not passable[j]:
                continue
            # Diagonal moves must not squeeze between two blocked cells.
            if dx and dy and not (passable[y * w + nx] and passable[ny * w + x]):
                continue
            nj = gi + step * 0.5 * (ci + cost[j])
            if nj < g.get(j, math.inf):
                g[j] = nj
                parent[j] = i
                heapq.heappush(heap, (nj + heur(j), nj, j))
    return None
