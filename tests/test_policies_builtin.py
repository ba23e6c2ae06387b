"""The built-in policy: doors, obstacles it only sees, closed doors, noise, determinism.

The first part runs on the kinematic GridWorldBackend; the second drives the real simulator over
every room of every bundled map (the issue's "Done when").
"""

from __future__ import annotations

import functools
import math

import pytest

from haltnav_agent.agent.compose import drive_route
from haltnav_agent.errors import UserError
from haltnav_agent.executor.drive import trajectory_crosses
from haltnav_agent.executor.executor import Executor
from haltnav_agent.executor.policies.builtin import BuiltinPolicy, NoiseModel
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import Planner
from haltnav_agent.resources import bundled_map, bundled_maps
from haltnav_agent.testing import GridWorldBackend, Wall, box_walls, two_rooms
from haltnav_agent.types import Pose, Snippet, SnippetResult, Target


def _drive(
    start: Pose,
    extra: list[Wall] | None = None,
    policy: BuiltinPolicy | None = None,
    *,
    door_width: float = 0.9,
    closed: bool = False,
    snippet: Snippet | None = None,
) -> tuple[SnippetResult, GridWorldBackend]:
    walls, snip = two_rooms(door_width, closed=closed)
    sim = GridWorldBackend([*walls, *(extra or [])], width=96, height=72)
    ex = Executor(sim, policy or BuiltinPolicy())
    ex.reset(start)
    return ex.run(snippet or snip), sim


DOOR = ((4.0, 1.55), (4.0, 2.45))


@pytest.mark.parametrize(
    "start",
    [
        Pose(1.0, 1.0, None, 0.0),
        Pose(0.5, 3.5, None, -1.5),
        Pose(3.5, 0.4, None, 3.0),  # next to the door wall, facing away
        Pose(3.6, 3.6, None, 0.3),  # corner beside the door
        Pose(2.0, 2.0, None, math.pi),  # facing the wrong way
    ],
)
def test_goes_through_a_09_m_door_without_touching_it(start: Pose) -> None:
    r, _ = _drive(start)
    assert r.status == "arrived", r.message
    assert r.collisions == 0
    assert trajectory_crosses(r.trajectory, DOOR)


def test_narrow_door_still_passes() -> None:
    r, _ = _drive(Pose(1.0, 3.0, None, 0.0), door_width=0.6)
    assert r.status == "arrived" and r.collisions == 0


def test_closed_door_stops_before_it() -> None:
    # Default: like a VLN policy it pushes at the closed door (bumps) until it makes no progress.
    r, _ = _drive(Pose(1.0, 1.0, None, 0.0), closed=True)
    assert r.status == "stopped" and r.stop_called and r.collisions > 0
    assert not trajectory_crosses(r.trajectory, DOOR)
    assert all(p.x < 4.0 for p in r.trajectory)
    # Without pushing it never touches the door.
    gentle, _ = _drive(
        Pose(1.0, 1.0, None, 0.0), policy=BuiltinPolicy(push_when_blocked=False), closed=True
    )
    assert gentle.status == "stopped" and gentle.stop_called and gentle.collisions == 0
    assert not trajectory_crosses(gentle.trajectory, DOOR)


def test_give_up_when_blocked_stops_at_first_sight_of_a_closed_door() -> None:
    policy = BuiltinPolicy(give_up_when_blocked=True)
    r, _ = _drive(Pose(1.0, 1.0, None, 0.0), policy=policy, closed=True)
    assert r.status == "stopped" and r.steps <= 3
    assert policy.last_reason == "the target passage is closed"
    assert r.message.endswith(": the target passage is closed")
    default, _ = _drive(Pose(1.0, 1.0, None, 0.0), closed=True)
    assert default.steps > r.steps  # by default it keeps trying until it makes no progress
    assert "no progress" in default.message


def test_person_in_the_doorway_blocks_it() -> None:
    person = box_walls(3.8, 1.8, 4.2, 2.2, 1.7)
    r, _ = _drive(Pose(1.0, 2.0, None, 0.0), person)
    assert r.status == "stopped" and not trajectory_crosses(r.trajectory, DOOR)


@pytest.mark.parametrize(
    ("obstacle", "start"),
    [
        (box_walls(2.2, 1.4, 2.8, 2.6, 0.5), Pose(1.0, 2.0, None, 0.0)),  # low box, in view
        (box_walls(2.2, 1.0, 2.8, 3.0, 1.0), Pose(0.5, 2.0, None, 0.0)),  # wide box
        ([Wall(2.0, 0.0, 2.0, 3.0)], Pose(1.0, 1.0, None, 0.0)),  # partition: go round it
    ],
)
def test_avoids_obstacles_it_only_sees(obstacle: list[Wall], start: Pose) -> None:
    r, _ = _drive(start, obstacle)
    assert r.status == "arrived", r.message
    assert r.collisions == 0


def test_last_leg_to_a_point_without_a_passage() -> None:
    snip = Snippet("go to the far corner", Target(3.0, 3.0), arrive_radius=0.5, max_steps=100)
    r, _ = _drive(Pose(0.6, 0.6, None, 0.0), snippet=snip)
    assert r.status == "arrived" and r.collisions == 0


def test_stops_itself_at_the_target() -> None:
    walls, snip = two_rooms()
    sim = GridWorldBackend(walls, width=64, height=48)
    ex = Executor(sim, BuiltinPolicy(), stop_on_arrival=False)
    ex.reset(Pose(1.0, 2.0, None, 0.0))
    r = ex.run(snip)
    assert r.status == "arrived" and r.stop_called
    assert r.final_pose.distance_to(5.0, 2.0) <= snip.arrive_radius * 0.8 + 1e-9


def test_deterministic_given_a_seed_and_noise_changes_behaviour() -> None:
    noise = NoiseModel(wrong_turn_p=0.2, drift_deg=10.0, early_stop_p=0.0)
    a, sim_a = _drive(Pose(1.0, 1.0, None, 0.0), policy=BuiltinPolicy(noise=noise, seed=3))
    b, sim_b = _drive(Pose(1.0, 1.0, None, 0.0), policy=BuiltinPolicy(noise=noise, seed=3))
    c, sim_c = _drive(Pose(1.0, 1.0, None, 0.0), policy=BuiltinPolicy(noise=noise, seed=4))
    clean, sim_clean = _drive(Pose(1.0, 1.0, None, 0.0))
    assert sim_a.actions == sim_b.actions and a.final_pose == b.final_pose
    assert sim_a.actions != sim_c.actions
    assert sim_a.actions != sim_clean.actions


def test_early_stop_noise_stops_early() -> None:
    r, _ = _drive(
        Pose(1.0, 1.0, None, 0.0), policy=BuiltinPolicy(noise=NoiseModel(early_stop_p=1.0))
    )
    assert r.status == "stopped" and r.steps == 0


def test_noise_seed_is_used_when_the_policy_has_none() -> None:
    noise = NoiseModel(wrong_turn_p=0.3, seed=11)
    a, sim_a = _drive(Pose(1.0, 1.0, None, 0.0), policy=BuiltinPolicy(noise=noise))
    b, sim_b = _drive(Pose(1.0, 1.0, None, 0.0), policy=BuiltinPolicy(noise=noise))
    assert sim_a.actions == sim_b.actions


@pytest.mark.parametrize(
    "kw", [{"wrong_turn_p": 1.5}, {"early_stop_p": -0.1}, {"drift_deg": -1.0}, {"drift_deg": 400.0}]
)
def test_noise_model_rejects_bad_values(kw: dict[str, float]) -> None:
    with pytest.raises(UserError, match="NoiseModel"):
        NoiseModel(**kw)


# ---- the real simulator on the bundled maps -------------------------------------------------

BUNDLED = [p.stem for p in bundled_maps()]


@functools.cache
def _loaded(name: str) -> tuple[OsmAGMap, Planner]:
    m = load_map(bundled_map(name))
    return m, Planner(m)


def _rooms(m: OsmAGMap) -> list[str]:
    return [a.id for a in m.leaf_areas() if a.area_type == "room" and m.passages_of(a.id)]


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n == "office_floor" else n for n in BUNDLED],
)
def test_every_room_is_reached_without_collisions(name: str) -> None:
    # A tour through every room: each is a start once and a goal once. The full all-pairs
    # sweep is tools/bench_policy.py --maps all --pairs all (its arrive rates are reported).
    m, planner = _loaded(name)
    rooms = _rooms(m)
    assert len(rooms) >= 3
    failures = []
    for i, a in enumerate(rooms):
        b = rooms[(i + 1) % len(rooms)]
        r = drive_route(m, a, b, planner=planner)
        if r.status != "arrived" or r.collisions:
            failures.append(f"{m.areas[a].label} -> {m.areas[b].label}: {r.message}")
    assert not failures


@pytest.mark.parametrize("name", BUNDLED)
def test_closed_door_on_the_route_is_not_passed(name: str) -> None:
    m, planner = _loaded(name)
    rooms = _rooms(m)
    # The longest route from the first room: its second passage is closed in the simulator.
    routes = [planner.route(rooms[0], b) for b in rooms[1:]]
    route = max(routes, key=lambda r: (len(r.passages), r.cost_m))
    pid = route.passages[1] if len(route.passages) > 1 else route.passages[0]
    goal = route.areas[-1]
    r = drive_route(m, rooms[0], goal, obstacles=[pid], planner=planner)
    assert r.status != "arrived"
    assert r.snippets[-1].snippet.target_passage == pid
    assert not r.passed(pid, m)
    assert r.collisions == 0


def test_snippet_that_starts_on_a_level_links_pad_steps_off_and_rides() -> None:
    # A run from inside a lift starts on its level link's pad (the link marks the lift's
    # centre, as `validate --fix` writes it): the link fires on stepping onto the pad, so the
    # policy must step off and on again (it stood still until its no-progress stop before).
    from haltnav_agent.executor.sim.simulator import Simulator
    from tests.sim_support import two_levels

    sim = Simulator(two_levels())
    snip = Snippet(
        instruction="Take the stairs up.",
        target=Target(7.0, 2.0, "2"),
        target_passage="V",
        passage_segment=((7.0, 2.0), (7.0, 2.0)),
        max_steps=80,
    )
    ex = Executor(sim, BuiltinPolicy(), monitor=None)
    ex.reset(Pose(7.0, 2.0, "1", math.pi / 2))
    res = ex.run(snip)
    assert res.status == "arrived", res.message
    assert res.final_pose.level == "2"


def _dead_end_room() -> tuple[list[Wall], Snippet]:
    # A corridor wraps round a room R (x 2-10, y 0-9.5) whose only door faces the robot; the
    # leg's door is in the corridor's far wall (x = 14). The straight line leads into R, and the
    # way round (the north strip, y 9.5-11) lies beyond the leg's box plus 3 m.
    walls = [
        Wall(0.5, 0.0, 0.5, 11.0),
        Wall(0.5, 11.0, 14.0, 11.0),
        Wall(14.0, 11.0, 14.0, 2.5),
        Wall(14.0, 1.5, 14.0, 0.0),
        Wall(14.0, 0.0, 0.5, 0.0),
        Wall(14.0, 0.0, 17.0, 0.0),
        Wall(17.0, 0.0, 17.0, 4.0),
        Wall(17.0, 4.0, 14.0, 4.0),
        Wall(2.0, 0.0, 2.0, 3.5),
        Wall(2.0, 4.5, 2.0, 9.5),
        Wall(2.0, 9.5, 10.0, 9.5),
        Wall(10.0, 9.5, 10.0, 0.0),
    ]
    snippet = Snippet(
        "follow the corridor to the door at its far end",
        Target(15.0, 2.0),
        target_passage="far",
        passage_segment=((14.0, 1.5), (14.0, 2.5)),
        max_steps=400,
    )
    return walls, snippet


def test_a_dead_end_room_on_the_straight_line_is_left_for_the_way_round() -> None:
    # fixid F1-19 -> E1c-F2-16: the leg out of a room's door into the corridor pointed back
    # through that room. Before, its memory ended 3 m round the leg's box, so once it had seen
    # the room closed it found "no free way" and pushed into the wall (3 collisions: a false
    # collision halt), or stopped for "no progress" while the way round led away from the goal.
    walls, snip = _dead_end_room()
    sim = GridWorldBackend(walls, width=64, height=48)
    ex = Executor(sim, BuiltinPolicy())
    ex.reset(Pose(1.25, 4.0, None, 0.0))
    r = ex.run(snip)
    assert r.status == "arrived", r.message
    assert r.collisions == 0
    assert max(p.y for p in r.trajectory) > 9.5  # round the north side, not through the room
