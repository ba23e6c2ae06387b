"""The labelled RVH frame generator: placements, labels by construction, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.simulator import Simulator
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.resources import bundled_map
from haltnav_agent.rvh.evaluation import FrameLabel, LabelledFrame, load_frames
from haltnav_agent.synth.frameset import FrameSetSpec, approaches, generate_frames, write_frame_set

SPEC = FrameSetSpec(maps=("home_apartment",), n_frames=24, seed=7)


@pytest.fixture(scope="module")
def frames() -> list[LabelledFrame]:
    return list(generate_frames(SPEC))


def _path_frame(label: FrameLabel) -> tuple[float, float, float]:
    """(along, lateral) of the obstacle centre in the robot-to-midpoint frame."""
    (ax, ay), (bx, by) = label.passage_segment
    mx, my = (ax + bx) / 2, (ay + by) / 2
    px, py = label.pose[0], label.pose[1]
    d = math.hypot(mx - px, my - py)
    ux, uy = (mx - px) / d, (my - py) / d
    assert label.obstacle is not None
    ox, oy = label.obstacle["x"] - px, label.obstacle["y"] - py
    return ox * ux + oy * uy, -ox * uy + oy * ux, d


def test_placements_keep_the_static_way_free() -> None:
    m = load_map(bundled_map("home_apartment"))
    sim = Simulator(m)
    pool = approaches(m, sim, SPEC)
    assert len(pool) > 50
    for ap in pool[:: max(1, len(pool) // 20)]:
        mx, my = ap.midpoint
        assert math.hypot(ap.x - mx, ap.y - my) == pytest.approx(ap.distance_m)
        assert not sim.world.collides(ap.x, ap.y, ap.passage.level, SPEC.clearance_m)
        assert ap.passage.width >= SPEC.min_width_m


def test_labels_follow_the_construction_rules(frames: list[LabelledFrame]) -> None:
    assert len(frames) == SPEC.n_frames
    for fr in frames:
        lb = fr.label
        assert lb.blocked == (lb.category in ("closed_door", "box", "people", "wet_floor_sign"))
        assert fr.rgb.shape == (240, 320, 3) and fr.depth.shape == (240, 320)
        assert fr.depth.dtype == np.float32
        bearing = math.degrees(
            math.atan2(
                (lb.passage_segment[0][1] + lb.passage_segment[1][1]) / 2 - lb.pose[1],
                (lb.passage_segment[0][0] + lb.passage_segment[1][0]) / 2 - lb.pose[0],
            )
            - lb.pose[3]
        )
        # The passage is in view: heading offset within the jitter.
        assert abs(math.remainder(bearing, 360)) <= SPEC.heading_jitter_deg + 1e-6
        if lb.category in ("box", "people", "wet_floor_sign"):
            along, lateral, d = _path_frame(lb)
            assert lb.obstacle["placement"] == "on_the_way"
            assert abs(lateral) <= 0.08 + 1e-6 and 0.9 <= along <= d - 0.5
        elif lb.category == "clear_clutter":
            along, lateral, d = _path_frame(lb)
            place = lb.obstacle["placement"]
            assert place in ("beside_the_way", "beyond_passage")
            if place == "beside_the_way":
                assert abs(lateral) >= SPEC.clearance_m + 0.35
            else:
                assert along >= d + 1.5 - 1e-6
        else:
            assert lb.obstacle is None


def test_closed_door_frames_see_the_door_at_the_passage(frames: list[LabelledFrame]) -> None:
    doors = [f for f in frames if f.label.category == "closed_door"]
    assert doors
    for fr in doors:
        # The centre column looks at the passage (within the jitter): its wall-height pixels
        # are at most a little beyond the passage line, since the door leaf fills it.
        col = fr.depth[60:100, 155:165]
        assert float(np.median(col)) <= fr.label.distance_m / math.cos(math.radians(45)) + 0.3


def test_generation_is_deterministic(frames: list[LabelledFrame]) -> None:
    again = list(generate_frames(SPEC))
    assert [f.label for f in again] == [f.label for f in frames]
    assert all(np.array_equal(a.depth, b.depth) for a, b in zip(again, frames, strict=True))


def test_write_and_load_round_trip(tmp_path: Path, frames: list[LabelledFrame]) -> None:
    spec = FrameSetSpec(maps=("home_apartment",), n_frames=6, seed=7)
    labels = write_frame_set(spec, tmp_path / "set")
    assert [lb.id for lb in labels] == [f"{i:04d}" for i in range(6)]
    loaded = list(load_frames(tmp_path / "set"))
    assert [f.label for f in loaded] == labels == [f.label for f in frames[:6]]
    assert np.array_equal(loaded[0].rgb, frames[0].rgb)
    assert np.array_equal(loaded[0].depth, frames[0].depth)
    assert (tmp_path / "set" / "0000.png").is_file()
    with pytest.raises(UserError, match="already holds a frame set"):
        write_frame_set(spec, tmp_path / "set")


def test_the_old_rvh_home_still_resolves() -> None:
    import haltnav_agent.rvh.frameset as old
    import haltnav_agent.synth.frameset as home

    assert old.generate_frames is home.generate_frames and old.Approach is home.Placement
    with pytest.raises(AttributeError):
        old.nothing  # noqa: B018
