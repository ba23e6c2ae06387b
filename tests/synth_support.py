"""Small labelled frames for the synth tests that do not need the simulator.

A procedural corridor view (floor, walls, a far wall with a door) with its exact pinhole depth,
and the same view with an obstacle cloned in by the OpenCV compositor.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from haltnav_agent.synth.perturb import CvCompositor
from haltnav_agent.synth.types import PlanContext, TrainingFrame
from haltnav_agent.types import Pose

H, W = 96, 128
HFOV = 79.0
CAM_H = 0.88


def corridor(
    seed: int, far_m: float = 6.0
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]:
    rng = np.random.default_rng(seed)
    f = (W / 2) / math.tan(math.radians(HFOV) / 2)
    rgb = np.empty((H, W, 3), np.uint8)
    depth = np.empty((H, W), np.float32)
    wall = rng.integers(120, 220, 3)
    floor = rng.integers(60, 140, 3)
    rgb[:] = wall
    depth[:] = far_m
    cy = (H - 1) / 2
    for v in range(H):
        if v > cy + 0.5:
            z = CAM_H * f / (v - cy)
            if z < far_m:
                shade = 0.8 + 0.2 * ((int(z * 2)) % 2)
                rgb[v] = (floor * shade).astype(np.uint8)
                depth[v] = z
    # The door in the far wall.
    dw = int(f * 0.9 / far_m)
    dh = int(f * 2.0 / far_m)
    x0 = W // 2 - dw // 2
    y1 = int(cy + CAM_H * f / far_m)
    rgb[max(0, y1 - dh) : y1, x0 : x0 + dw] = rng.integers(40, 120, 3)
    return rgb, depth


def toy_frames(n_scenes: int = 6, per_scene: int = 4, seed: int = 0) -> list[TrainingFrame]:
    """``per_scene`` clear and ``per_scene`` obstructed frames for each of ``n_scenes`` scenes."""
    comp = CvCompositor(seed=seed)
    out: list[TrainingFrame] = []
    for s in range(n_scenes):
        for j in range(per_scene):
            rgb, depth = corridor(seed * 1000 + s * 10 + j)
            far = 6.0
            pose = Pose(0.0, 0.0, "0", 0.0)
            ctx = PlanContext(
                route_areas=("Office", f"Corridor {s}", "Lab"),
                instruction=f"Go through the door to Lab (passage p{s}).",
                target_passage=f"p{s}",
                from_area=f"Corridor {s}",
                to_area="Lab",
                passage_segment=((far, 0.45), (far, -0.45)),
                target=(far + 0.5, 0.0),
            )
            common = dict(
                scene=f"toy:corridor{s}|lab",
                source="physics",
                context=ctx,
                pose=pose,
                hfov_deg=HFOV,
            )
            out.append(
                TrainingFrame(
                    rgb=rgb,
                    depth=depth,
                    label="no_halt",
                    obstacle_kind="none",
                    frame_id=f"s{s}_{j}_clear",
                    **common,  # type: ignore[arg-type]
                )
            )
            res = comp.inpaint(rgb, depth, kind=("box", "people", "wet_floor_sign")[j % 3])
            out.append(
                TrainingFrame(
                    rgb=res.rgb,
                    depth=res.depth,
                    label="halt",
                    obstacle_kind=res.kind,
                    placement="blocking",
                    frame_id=f"s{s}_{j}_{res.kind}",
                    **common,  # type: ignore[arg-type]
                )
            )
    return out
