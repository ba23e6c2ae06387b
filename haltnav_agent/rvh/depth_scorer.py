"""Depth-geometry traversability scorer: is the way to the target passage wide enough?

Model-free and fast (well under a millisecond per 320x240 frame). The depth image is
back-projected through a level pinhole camera (see :mod:`haltnav_agent.rvh.geometry`); points on
the floor or above the robot are dropped, and the remaining obstacle points are expressed in a
*path frame* whose ``s`` axis runs from the robot to the passage midpoint and whose ``t`` axis is
lateral. Seen so far off the passage normal that a straight corridor would not fit through the
opening, the way has two legs instead, to a point before the passage on its normal and then
through, each scanned the same way. Points with
``0 < s < leg length (+ passage_tolerance_m on the last leg)`` and ``|t|`` inside a window a
little wider than the robot mark lateral bins as occupied; the **free width** is the widest run
of free bins (the narrowest over the legs). A closed door fills every bin at ``s`` about the
passage distance; an open door leaves its opening free because what is seen through it lies
beyond the tolerance.

Score: piecewise linear in the free width, 0 when nothing is free (a closed door), exactly 0.5
when the free width equals the needed width (robot width + margin) and 1 when the whole window
is free. The monitor's default threshold 0.5 therefore halts when less than the needed width is
free.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.geometry import CameraModel, PassageView, passage_view
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

__all__ = ["DepthGeometryScorer"]


def _widest_free_run(occupied: npt.NDArray[np.bool_]) -> int:
    """Length of the longest run of ``False`` in a 1-D boolean array."""
    if not occupied.any():
        return int(occupied.size)
    # Indices of occupied bins with sentinels at both ends; the gaps between them are free runs.
    idx = np.flatnonzero(occupied)
    edges = np.concatenate(([-1], idx, [occupied.size]))
    return int((np.diff(edges) - 1).max())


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
        door_approach_m: Seen so far off the passage normal that the straight corridor would
            not fit through the opening, the way is checked as two legs: to the point this far
            before the passage on its normal, then through.
        straight_margin_m: Spare width each side that the straight corridor needs in the
            opening's projection to count as fitting.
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
        door_approach_m: float = 0.7,
        straight_margin_m: float = 0.05,
        name: str = "depth",
    ) -> None:
        positive = {
            "robot_width_m": robot_width_m,
            "camera_height_m": camera_height_m,
            "hfov_deg": hfov_deg,
            "bin_m": bin_m,
            "robot_height_m": robot_height_m,
        }
        for arg, value in positive.items():
            if not value > 0:
                raise UserError(f"DepthGeometryScorer: {arg} must be > 0, got {value}")
        if margin_m < 0 or lateral_slack_m < 0:
            raise UserError("DepthGeometryScorer: margin_m and lateral_slack_m must be >= 0")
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
        self.door_approach_m = door_approach_m
        self.straight_margin_m = straight_margin_m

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
        legs = self._legs(view)
        scans = []
        offset = 0.0
        for i, (start, end, extra) in enumerate(legs):
            scans.append(
                self._scan(fwd, left, start, end, extra, half, self.min_range_m if i == 0 else 0.0)
            )
        free_w = min(sc[0] for sc in scans)
        nearest = None
        for (start, end, _), (_, near, _, _) in zip(legs, scans, strict=True):
            if near is not None:
                nearest = offset + near
                break
            offset += math.hypot(end[0] - start[0], end[1] - start[1])
        unseen_w = max(sc[2] for sc in scans)
        n_points = sum(sc[3] for sc in scans)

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
            "legs": len(legs),
        }
        return TraversabilityScore(
            score=float(score), explanation=explanation, scorer=self.name, evidence=evidence
        )

    def _legs(
        self, view: PassageView
    ) -> list[tuple[tuple[float, float], tuple[float, float], float]]:
        """The way as ``(start, end, extra)`` legs in the robot frame.

        Straight to the passage midpoint, unless the robot sees the passage so far off its
        normal that the straight corridor would not fit through the opening (with
        ``straight_margin_m`` to spare each side): then first to the approach point
        ``door_approach_m`` before the passage on its normal (or as far out as the robot is),
        then straight through, as a robot drives it.
        ``extra`` extends a leg past its end (the passage tolerance) or, negative, stops it
        short of a target point.
        """
        mid = (view.forward_m, view.left_m)
        if view.kind != "passage":
            return [((0.0, 0.0), mid, -self.target_tolerance_m)]
        (ax, ay), (bx, by) = view.end_a, view.end_b
        w = math.hypot(bx - ax, by - ay)
        if w > 1e-6:
            nx, ny = -(by - ay) / w, (bx - ax) / w
            d_n = -(mid[0] * nx + mid[1] * ny)  # the robot's distance from the passage line
            if d_n < 0.0:
                nx, ny, d_n = -nx, -ny, -d_n
            off_normal = math.acos(min(1.0, d_n / max(view.distance_m, 1e-9)))
            # The straight corridor fits through the opening while its projection, w/2 cos(off),
            # leaves ``straight_margin_m`` beside the robot's half-width.
            fits = (w / 2.0) * math.cos(
                off_normal
            ) >= self.needed_width_m / 2.0 + self.straight_margin_m
            if d_n > 0.25 and not fits:
                # Closer to the passage line than the approach point: the first leg runs
                # parallel to that line, then the way turns through the passage.
                k = min(self.door_approach_m, d_n)
                pre = (mid[0] + k * nx, mid[1] + k * ny)
                return [((0.0, 0.0), pre, 0.0), (pre, mid, self.passage_tolerance_m)]
        return [((0.0, 0.0), mid, self.passage_tolerance_m)]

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
