"""Depth-geometry traversability scorer: is there a way, wide enough, through the target passage?

Model-free and fast (a few milliseconds per 320x240 frame). The depth image is back-projected
through a level pinhole camera (see :mod:`haltnav_agent.rvh.geometry`); points on the floor or
above the robot are dropped, and the remaining obstacle points are marked on a small grid in the
robot frame around the way to the passage.

The scorer judges the way the robot will drive, not a straight line to the passage midpoint
(real maps put doors off their wall gaps, corridors bend, and a wall corner often stands between
the robot and a door it will drive round): it searches the grid for a path from the robot to just
beyond the passage line, no longer than the straight distance plus ``detour_m``, whose cells all
keep a clearance ``c`` from every obstacle point. Each image column sees free space up to its
nearest obstacle point; what lies behind that point is hidden. The path may run through free
cells, and through hidden cells whose hiding point is not at the passage (the robot may drive
round what hides them and judge again from closer), but never through cells beyond the passage
line hidden by something at the passage itself (a closed door, a box or people in the opening:
the passage is seen blocked), nor outside the view, nor across the passage line beside the
opening. An opening seen so nearly along its wall that it spans fewer than
``min_opening_samples`` sampled depth columns gets no verdict (``unavailable``, ``edge_on``):
its jambs hide the way through whether it is open or shut, and the robot turns into it before it
drives through. The **free
width** is ``2 c`` for the largest ``c`` with such a path. An open door leaves the cells just
beyond it seen free; a closed door hides them.

Score: piecewise linear in the free width, 0 when nothing is free (a closed door), exactly 0.5
when the free width equals the needed width (robot width + margin) and 1 when the whole window
is free. The monitor's default threshold 0.5 therefore halts when less than the needed width is
free. A snippet that ends at a point rather than a passage is judged along the straight line to
it. A robot standing farther than ``passage_wall_m`` beyond the passage line, on the side the leg
ends on, gets no verdict (``unavailable``): it sees the opening's back, if anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.geometry import CameraModel, PassageView, passage_view
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

__all__ = ["DepthGeometryScorer"]


_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)
_SQUARE = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class _Way:
    """What the way search found (private).

    Attributes:
        free_m: Twice the largest clearance with which a way exists (0 when none).
        nearest_m: Distance to the obstacle where the needed-width way ends, if it ends.
        unseen_m: Width of the opening whose far side is outside the view.
        points: Obstacle points on the search grid.
        length_m: Length of the needed-width way, when there is one.
    """

    free_m: float
    nearest_m: float | None
    unseen_m: float
    points: int
    length_m: float | None


def _grow(
    seed: npt.NDArray[np.uint8],
    passable: npt.NDArray[np.uint8],
    goal: npt.NDArray[np.bool_],
    steps: int,
) -> tuple[npt.NDArray[np.uint8], int | None]:
    """Cells reachable from ``seed`` in ``steps`` moves, and the move that first reached ``goal``.

    Alternating 4- and 8-neighbour growth makes the reached set an octagon, within 8 % of a
    Euclidean disc, so ``steps`` bounds the path length in cells.
    """
    import cv2  # imported here: importing haltnav_agent.rvh must stay light

    reach = seed & passable
    for k in range(1, steps + 1):
        grown = np.asarray(cv2.dilate(reach, _CROSS if k % 2 else _SQUARE), np.uint8) & passable
        if goal[grown.astype(bool)].any():
            return grown, k
        if np.array_equal(grown, reach):
            break
        reach = grown
    return reach, None


def _widest_free_run(occupied: npt.NDArray[np.bool_]) -> int:
    """Length of the longest run of ``False`` in a 1-D boolean array."""
    if not occupied.any():
        return int(occupied.size)
    # Indices of occupied bins with sentinels at both ends; the gaps between them are free runs.
    idx = np.flatnonzero(occupied)
    edges = np.concatenate(([-1], idx, [occupied.size]))
    return int((np.diff(edges) - 1).max())


def _opening_axes(
    view: PassageView, target: tuple[float, float]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], float]:
    """``(midpoint, unit along the segment, unit normal, width)`` of the passage, robot frame.

    The normal points to the side the snippet ends on (away from the robot when the target lies
    on the line): on a curved wall the robot may stand on that side of the line's extension,
    outside the room.
    """
    ea, eb = np.asarray(view.end_a, np.float64), np.asarray(view.end_b, np.float64)
    mid = (ea + eb) / 2.0
    width = float(np.hypot(*(eb - ea)))
    u = (eb - ea) / width if width > 1e-6 else np.array([-mid[1], mid[0]]) / view.distance_m
    n = np.array([-u[1], u[0]])
    side = float(n @ (np.asarray(target) - mid))
    if side < 0.0 or (abs(side) < 0.05 and float(n @ mid) < 0.0):
        n = -n
    return mid, u, n, width


def _opening_columns(view: PassageView, cam: CameraModel) -> float | None:
    """How many image columns the passage segment spans; None when an end is not ahead."""
    ends = (view.end_a, view.end_b)
    if min(e[0] for e in ends) <= 0.05:
        return None
    a, b = (cam.column_of_bearing(math.atan2(e[1], e[0])) for e in ends)
    return abs(a - b)


class DepthGeometryScorer:
    """Judges from depth alone whether the robot fits through to the target passage.

    Args:
        robot_width_m: The robot's width.
        margin_m: Extra width the robot needs in total (split over both sides).
        camera_height_m: Height of the depth camera above the floor.
        hfov_deg: The camera's horizontal field of view.
        lateral_slack_m: How far beyond the needed half-width, on each side, a free gap may
            extend (the window is ``needed / 2 + lateral_slack_m`` each side).
        passage_tolerance_m: How far beyond the passage line points still count: a closed door
            lies within it, the room behind an open door beyond it.
        target_tolerance_m: For legs that end at a point (no passage), points within this
            distance of the target are ignored (the goal is often next to a wall or object).
        floor_clearance_m: Points lower than this are floor.
        robot_height_m: Points higher than this pass over the robot (ceilings, lintels).
        min_range_m: Points closer than this along the path are ignored (the robot's own body).
        bin_m: Lateral bin size of the free-width scan.
        min_points_per_bin: Points needed to mark a bin occupied (rejects stray depth pixels).
        row_step: Use every ``row_step``-th image row.
        col_step: Use every ``col_step``-th image column.
        depth_kind: ``z`` when depth is the distance along the optical axis (Habitat, this
            project's simulator), ``range`` when it is the distance along the pixel's ray.
        cell_m: Cell size of the way search's grid.
        detour_m: How much longer than the straight distance to the passage the way may be.
        passage_wall_m: Obstacle points this close to the passage segment belong to the
            passage (its door, its jambs, what stands in it): what they hide is blocked.
        opening_slack_m: The way may cross the passage line this far beyond either end of the
            map's segment (door nodes are often off the wall gap).
        look_round_m: Cells this close to the robot, and farther than ``passage_wall_m`` from
            the passage, may lie outside the view: standing by a wall corner, the robot turns
            to look before it drives there, and what stands there says nothing about the
            passage (a robot 0.4 m from a corner, facing past the way, was judged blocked).
        min_opening_samples: An opening spanning fewer sampled depth columns than this gets no
            verdict (``edge_on``): seen along its wall, it takes a jamb, a gap and a jamb to tell
            a way through from a wall (a robot 0.4 m off a corridor wall saw a 0.8 m door 3.5 m
            ahead in five image columns, below three samples at ``col_step`` 2).
        name: The scorer's name in scores and monitor statistics.
    """

    def __init__(
        self,
        robot_width_m: float = 0.4,
        margin_m: float = 0.05,
        camera_height_m: float = 0.88,
        *,
        hfov_deg: float = 79.0,
        lateral_slack_m: float = 0.25,
        passage_tolerance_m: float = 0.3,
        target_tolerance_m: float = 0.3,
        floor_clearance_m: float = 0.1,
        robot_height_m: float = 1.5,
        min_range_m: float = 0.1,
        bin_m: float = 0.05,
        min_points_per_bin: int = 2,
        row_step: int = 2,
        col_step: int = 2,
        depth_kind: Literal["z", "range"] = "z",
        cell_m: float = 0.1,
        detour_m: float = 1.5,
        passage_wall_m: float = 0.5,
        opening_slack_m: float = 0.2,
        look_round_m: float = 1.0,
        min_opening_samples: int = 3,
        name: str = "depth",
    ) -> None:
        positive = {
            "robot_width_m": robot_width_m,
            "camera_height_m": camera_height_m,
            "hfov_deg": hfov_deg,
            "bin_m": bin_m,
            "robot_height_m": robot_height_m,
            "cell_m": cell_m,
        }
        for arg, value in positive.items():
            if not value > 0:
                raise UserError(f"DepthGeometryScorer: {arg} must be > 0, got {value}")
        if min(margin_m, lateral_slack_m, detour_m, passage_wall_m, opening_slack_m) < 0 or (
            min(look_round_m, min_opening_samples) < 0
        ):
            raise UserError(
                "DepthGeometryScorer: margin_m, lateral_slack_m, detour_m, passage_wall_m,"
                " opening_slack_m, look_round_m and min_opening_samples must be >= 0"
            )
        if row_step < 1 or col_step < 1 or min_points_per_bin < 1:
            raise UserError("DepthGeometryScorer: row_step, col_step, min_points_per_bin >= 1")
        if depth_kind not in ("z", "range"):
            raise UserError(
                f"DepthGeometryScorer: depth_kind must be 'z' or 'range', not {depth_kind!r}"
            )
        self.name = name
        self.robot_width_m = robot_width_m
        self.margin_m = margin_m
        self.camera_height_m = camera_height_m
        self.hfov_deg = hfov_deg
        self.lateral_slack_m = lateral_slack_m
        self.passage_tolerance_m = passage_tolerance_m
        self.target_tolerance_m = target_tolerance_m
        self.floor_clearance_m = floor_clearance_m
        self.robot_height_m = robot_height_m
        self.min_range_m = min_range_m
        self.bin_m = bin_m
        self.min_points_per_bin = min_points_per_bin
        self.row_step = row_step
        self.col_step = col_step
        self.depth_kind = depth_kind
        self.cell_m = cell_m
        self.detour_m = detour_m
        self.passage_wall_m = passage_wall_m
        self.opening_slack_m = opening_slack_m
        self.look_round_m = look_round_m
        self.min_opening_samples = min_opening_samples

    @property
    def needed_width_m(self) -> float:
        """Width the robot needs: its width plus the margin."""
        return self.robot_width_m + self.margin_m

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """Score the way to ``snippet``'s target passage from ``depth``; ``rgb`` is unused."""
        del rgb
        needed = self.needed_width_m
        if depth is None or depth.ndim != 2 or depth.size == 0:
            return self._neutral("no depth image: cannot judge the way ahead", "no_depth")
        view = passage_view(snippet, pose)
        if view.forward_m <= self.min_range_m:
            return self._neutral(
                f"{view.kind} is not ahead (bearing {math.degrees(view.bearing):.0f} deg)",
                "not_ahead",
            )
        cam = CameraModel(depth.shape[1], depth.shape[0], self.hfov_deg, self.camera_height_m)
        slope_x, slope_y, _, _ = cam.rays(self.row_step, self.col_step)
        r0, c0 = self.row_step // 2, self.col_step // 2
        z = np.asarray(depth[r0 :: self.row_step, c0 :: self.col_step], dtype=np.float32)
        if self.depth_kind == "range":
            z = (z / np.sqrt(1.0 + slope_x * slope_x + slope_y * slope_y)).astype(np.float32)
        height = self.camera_height_m - slope_y * z
        # NaN/inf/0 depths fail these comparisons, so invalid pixels drop out here too.
        keep = (z > 0.0) & (height > self.floor_clearance_m) & (height < self.robot_height_m)
        fwd, left = z[keep], -slope_x[keep] * z[keep]

        dist = view.distance_m
        half = needed / 2.0 + self.lateral_slack_m
        if view.kind == "passage":
            dx, dy = snippet.target.x - pose.x, snippet.target.y - pose.y
            c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
            target = (c * dx + sn * dy, -sn * dx + c * dy)
            mid, _, normal, _ = _opening_axes(view, target)
            behind = -float(normal @ mid)
            if behind > self.passage_wall_m:
                # The robot stands on the side the leg ends on, farther from the line than
                # anything that belongs to the passage: it faces the opening's back (from a room
                # beside the target area, say, entered on the straight line's way), and what
                # stops it there says nothing about the passage. No verdict; the policy finds
                # the way round, and the scorer judges again from the side the leg enters by.
                return self._neutral(
                    f"{view.kind} is {behind:.1f} m behind its line: cannot judge it from here",
                    "behind_passage",
                )
            span = _opening_columns(view, cam)
            if span is not None and span < self.min_opening_samples * self.col_step:
                # Seen along its wall, the opening spans too few image columns to show a way
                # through it: its jambs hide the room beyond whether it is open or shut. No
                # verdict; the robot turns into it, and the scorer judges it from in front.
                return self._neutral(
                    f"{view.kind} is seen edge-on ({span:.0f} image columns): cannot judge it "
                    "from here",
                    "edge_on",
                )
            way = self._way(fwd, left, keep, z, slope_x, cam, view, half, target)
            free_w, nearest, unseen_w, n_points = (
                way.free_m,
                way.nearest_m,
                way.unseen_m,
                way.points,
            )
            extra: dict[str, object] = {
                "way_m": None if way.length_m is None else round(way.length_m, 2)
            }
        else:
            free_w, nearest, unseen_w, n_points = self._scan(
                fwd,
                left,
                (0.0, 0.0),
                (view.forward_m, view.left_m),
                -self.target_tolerance_m,
                half,
                self.min_range_m,
            )
            extra = {}

        window = 2.0 * half
        if free_w < needed or window <= needed:
            score = 0.5 * min(free_w / needed, 2.0)
        else:
            score = 0.5 + 0.5 * (free_w - needed) / (window - needed)
        score = min(max(score, 0.0), 1.0)
        what = "passage" if view.kind == "passage" else "target"
        if free_w < needed:
            where = f"{nearest:.1f} m ahead" if nearest is not None else "beside the path"
            explanation = f"blocked {where}, {free_w:.1f} m free of {needed:.1f} m needed"
        else:
            explanation = (
                f"clear to the {what} {dist:.1f} m ahead, {free_w:.1f} m free of {needed:.1f} m"
                " needed"
            )
        evidence = {
            "nearest_obstacle_m": None if nearest is None else round(nearest, 3),
            "passage_distance_m": round(dist, 3),
            "bearing_deg": round(math.degrees(view.bearing), 1),
            "free_width_m": round(free_w, 3),
            "needed_width_m": round(needed, 3),
            "corridor_points": int(n_points),
            "unseen_width_m": round(unseen_w, 3),
            "target_kind": view.kind,
            **extra,
        }
        return TraversabilityScore(
            score=float(score), explanation=explanation, scorer=self.name, evidence=evidence
        )

    def _way(
        self,
        fwd: npt.NDArray[np.float32],
        left: npt.NDArray[np.float32],
        keep: npt.NDArray[np.bool_],
        z: npt.NDArray[np.float32],
        slope_x: npt.NDArray[np.float32],
        cam: CameraModel,
        view: PassageView,
        half: float,
        target: tuple[float, float],
    ) -> _Way:
        """Search the robot-frame grid for the widest way through the passage (module doc)."""
        cell = self.cell_m
        ea, eb = np.asarray(view.end_a), np.asarray(view.end_b)
        mid, u, n, width = _opening_axes(view, target)
        pad = 1.0 + self.detour_m / 2.0
        lo = np.minimum(np.minimum(ea, eb), 0.0) - pad
        hi = np.maximum(np.maximum(ea, eb), 0.0) + pad
        nx, ny = (int(math.ceil(v)) for v in (hi - lo) / cell)
        xs = lo[0] + (np.arange(nx) + 0.5) * cell
        ys = lo[1] + (np.arange(ny) + 0.5) * cell
        gf, gl = np.meshgrid(xs, ys)  # forward, left of each cell centre; rows are ``left``

        # Obstacle cells, and each cell's clearance from them.
        ci = np.floor((fwd - lo[0]) / cell).astype(np.intp)
        ri = np.floor((left - lo[1]) / cell).astype(np.intp)
        on = (ci >= 0) & (ri >= 0) & (ci < nx) & (ri < ny)
        counts = np.bincount(ri[on] * nx + ci[on], minlength=nx * ny).reshape(ny, nx)
        occ = counts >= self.min_points_per_bin
        if occ.any():
            import cv2

            dt = cv2.distanceTransform((~occ).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            clear = dt * cell
        else:
            clear = np.full((ny, nx), np.inf, np.float32)

        # What each image column sees: free space up to its nearest obstacle point, which hides
        # what lies behind it; a hiding point at the passage means the passage is seen blocked.
        rng = np.where(keep, z * np.sqrt(1.0 + slope_x * slope_x), np.inf)
        first = rng.argmin(axis=0)
        cols = np.arange(rng.shape[1])
        col_rng = rng[first, cols]
        zf = z[first, cols]
        qf, ql = zf, -slope_x[first, cols] * zf
        qt = np.clip((qf - mid[0]) * u[0] + (ql - mid[1]) * u[1], -width / 2.0, width / 2.0)
        gap = np.hypot(qf - (mid[0] + qt * u[0]), ql - (mid[1] + qt * u[1]))
        at_passage = np.isfinite(col_rng) & (gap < self.passage_wall_m)

        ahead = gf > 1e-3
        with np.errstate(divide="ignore", invalid="ignore"):
            pix = cam.cx - cam.fx * np.where(ahead, gl / gf, 0.0)
        in_view = ahead & (pix >= -0.5) & (pix <= cam.width - 0.5)
        j = np.clip(np.rint((pix - self.col_step // 2) / self.col_step), 0, cols.size - 1)
        j = j.astype(np.intp)
        r_cell = np.hypot(gf, gl)
        seen = in_view & (r_cell < col_rng[j])
        s_cell = (gf - mid[0]) * n[0] + (gl - mid[1]) * n[1]
        t_cell = (gf - mid[0]) * u[0] + (gl - mid[1]) * u[1]
        in_span = np.abs(t_cell) <= width / 2.0 + self.opening_slack_m
        beyond = s_cell > cell / 2.0
        # Only what the passage hides beyond its line is blocked: this side of it, a jamb or a
        # frame seen obliquely hides floor the robot will drive over to line up.
        hidden_ok = in_view & ~seen & ~(at_passage[j] & beyond)
        # The way ends on the opening's line: nothing may be nearer than the clearance there (a
        # door leaf, what stands in the doorway), whatever the robot sees of the room beyond.
        goal = in_span & (np.abs(s_cell) <= cell * 0.75)
        body_r = max(self.needed_width_m / 2.0, self.min_range_m) + cell
        body = r_cell <= body_r
        off_passage = np.hypot(s_cell, np.maximum(np.abs(t_cell) - width / 2.0, 0.0))
        look_round = (r_cell <= self.look_round_m) & ~beyond & (off_passage > self.passage_wall_m)
        # Beside the opening, what lies hidden beyond the line is behind the wall.
        base = (seen | hidden_ok | body | look_round) & ~(beyond & ~in_span & ~seen & ~body)

        # Width of the opening whose far side lies outside the view: it cannot be judged.
        ts = np.arange(-width / 2.0 + cell / 2.0, width / 2.0, cell)
        far = mid[None, :] + ts[:, None] * u[None, :] + self.passage_tolerance_m * n[None, :]
        bearing = np.abs(np.arctan2(far[:, 1], far[:, 0]))
        out_of_view = (far[:, 0] <= 0.0) | (bearing > math.radians(self.hfov_deg) / 2.0)
        unseen = float(out_of_view.sum()) * cell
        n_points = int(on.sum())
        if not (goal & in_view).any():
            return _Way(2.0 * half, None, unseen, n_points, None)

        seed = body.astype(np.uint8)
        steps = int(math.ceil((view.distance_m + self.detour_m) / cell))

        def search(c: float) -> tuple[npt.NDArray[np.uint8], int | None]:
            passable = (base & ((clear >= c) | body)).astype(np.uint8)
            return _grow(seed, passable, goal, steps)

        need_c = self.needed_width_m / 2.0
        reach, hit = search(need_c)
        if hit is not None:
            # Wide enough: how much wider (up to the window), in cell-sized steps.
            # The search starts from the robot's body disc.
            best, length = need_c, hit * cell + body_r
            for c in np.arange(need_c + cell / 2.0, half + 1e-9, cell / 2.0):
                if search(float(c))[1] is None:
                    break
                best = float(c)
            return _Way(min(2.0 * best, 2.0 * half), None, unseen, n_points, length)
        best = 0.0
        # Below a cell the way could end beside a door leaf on the opening's line.
        for c in np.arange(need_c - cell / 2.0, cell, -cell / 2.0):
            if search(float(c))[1] is not None:
                best = float(c)
                break
        # Where the needed-width way ends: the reached cell nearest the passage, and the
        # obstacle point nearest that cell.
        nearest = None
        rr, cc = np.nonzero(reach)
        if rr.size and fwd.size:
            k = int(np.argmin(np.hypot(xs[cc] - mid[0], ys[rr] - mid[1])))
            ex, ey = xs[cc[k]], ys[rr[k]]
            o = int(np.argmin(np.hypot(fwd - ex, left - ey)))
            nearest = float(math.hypot(fwd[o], left[o]))
        return _Way(2.0 * best, nearest, unseen, n_points, None)

    def _scan(
        self,
        fwd: npt.NDArray[np.float32],
        left: npt.NDArray[np.float32],
        start: tuple[float, float],
        end: tuple[float, float],
        extra: float,
        half: float,
        s_min: float,
    ) -> tuple[float, float | None, float, int]:
        """``(free width, nearest obstacle along the leg, unseen width, points)`` of one leg."""
        ex, ey = end[0] - start[0], end[1] - start[1]
        length = math.hypot(ex, ey)
        if length < 1e-6:
            return 2.0 * half, None, 0.0, 0
        ux, uy = ex / length, ey / length
        px, py = fwd - start[0], left - start[1]
        s = px * ux + py * uy
        t = py * ux - px * uy
        s_max = length + extra
        mask = (s > s_min) & (s < s_max) & (np.abs(t) < half)
        s_in, t_in = s[mask], t[mask]
        n_bins = max(1, int(math.ceil(2.0 * half / self.bin_m)))
        bins = np.clip(((t_in + half) / self.bin_m).astype(np.intp), 0, n_bins - 1)
        occupied = np.bincount(bins, minlength=n_bins) >= self.min_points_per_bin
        # Far away the sampled columns are sparser than the bins; close one-bin holes so that a
        # closed door reads as 0.0 m free rather than 0.05 m.
        if n_bins >= 3:
            padded = np.concatenate(([True], occupied, [True]))
            occupied |= padded[:-2] & padded[2:]
        free_w = min(_widest_free_run(occupied) * self.bin_m, 2.0 * half)
        # Bins whose stretch of the leg's end line lies outside the image were not seen; they
        # count as free (a false halt while turning costs a replan, a missed one a few bumps).
        t_c = (np.arange(n_bins) + 0.5) * self.bin_m - half
        f_c = start[0] + s_max * ux - t_c * uy
        l_c = start[1] + s_max * uy + t_c * ux
        seen = (f_c > 0) & (np.abs(np.arctan2(l_c, f_c)) <= math.radians(self.hfov_deg) / 2.0)
        central = np.abs(t_in) < self.needed_width_m / 2.0
        nearest = float(s_in[central].min()) if central.any() else None
        return free_w, nearest, float((~seen).sum()) * self.bin_m, int(s_in.size)

    def _neutral(self, explanation: str, reason: str) -> TraversabilityScore:
        return TraversabilityScore(
            score=0.5,
            explanation=explanation,
            scorer=self.name,
            evidence={"unavailable": reason},
            status="unavailable",
        )
