"""``haltnav demo``: the embedded default episode with a closed door on the way.

A bundled office floor, a goal-only instruction, and a door on the shortest route closed in the
simulator (unknown to the map). The robot must notice, halt, update the map and take a detour.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from haltnav_agent.agent.compose import build_sim_session
from haltnav_agent.agent.episode import Episode
from haltnav_agent.agent.report import LiveReporter
from haltnav_agent.errors import UserError
from haltnav_agent.osmag.classify import is_door
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.outputs import WriteOutcome, write_each
from haltnav_agent.planning.route import RoutePlanner, detour_exists
from haltnav_agent.resources import bundled_map

__all__ = ["DemoResult", "choose_blocked_door", "run_demo"]

DEMO_MAP = "office_floor"
DEMO_START = "office_302"
DEMO_GOAL = "take me to the coffee machine"


@dataclass(frozen=True)
class DemoResult:
    """What the demo did and where its picture is.

    ``picture`` and ``belief_file`` are where those files go; ``output`` says whether they
    were written, and why not.
    """

    episode: Episode
    map_name: str
    start: str
    goal: str
    blocked_passage: str
    planned_areas: tuple[str, ...]
    picture: Path
    belief_file: Path
    output: WriteOutcome = WriteOutcome("none")


def choose_blocked_door(m: OsmAGMap, planner: RoutePlanner, start: str, goal_area: str) -> str:
    """The passage on the shortest route whose closing still leaves a detour (latest first).

    Raises:
        UserError: Every passage of the route is a cut (no detour exists anywhere).
    """
    route = planner.route(start, goal_area)
    # Prefer real doors (not wide openings) near the goal: the robot drives a while first.
    order = sorted(reversed(route.passages), key=lambda pid: not is_door(m.passage(pid)))
    for pid in order:
        if detour_exists(planner, pid, start, goal_area):
            return str(pid)
    raise UserError(f"no passage between {start} and {goal_area} can close with a detour left")


def run_demo(
    out_dir: Path,
    *,
    map_name: str = DEMO_MAP,
    start: str = DEMO_START,
    goal: str = DEMO_GOAL,
    echo: Callable[[str], None] = print,
) -> DemoResult:
    """Run the demo episode, print a live account through ``echo``, and write the picture.

    ``out_dir`` is made if missing; files that cannot be written are in the result's ``output``.
    """
    from haltnav_agent.grounding import ground
    from haltnav_agent.osmag.render import render_map
    from haltnav_agent.planning.belief_tags import write_belief_map
    from haltnav_agent.planning.planner import Planner

    m = load_map(bundled_map(map_name))
    planner = Planner(m)
    start_id = ground(m, start).require().area_id
    res = ground(m, goal)
    if res.place is None:
        raise UserError(f"demo goal {goal!r}: {res.message}")
    blocked = choose_blocked_door(m, planner, start_id, res.place.area_id)
    planned = planner.route(start_id, res.place)
    a, b = m.passage(blocked).areas
    echo(f"HaltNav demo on {map_name}: '{goal}' from {m.areas[start_id].label}")
    echo(
        f"planned route: {' -> '.join(m.areas[x].label for x in planned.areas)} "
        f"({planned.cost_m:.1f} m)"
    )
    echo(
        f"the door {blocked} between {m.areas[a].label} and {m.areas[b].label} is closed "
        "in the world (the map does not know)"
    )
    session = build_sim_session(m, obstacles=(blocked,), planner=planner)
    session.navigator.subscribe(LiveReporter(m, echo, progress_every=40))
    ep = session.navigator.run(res, start=start_id)

    picture = out_dir / "demo.png"
    belief_file = out_dir / "belief.osm"
    driven = [(p.x, p.y, p.level) for p in ep.trajectory]
    closed = sorted(session.planner.belief.closed)
    title = f"HaltNav demo: {goal} ({ep.status}, {len(ep.invalidated)} door invalidated)"

    def draw(path: Path) -> None:
        render_map(
            m, path, level=m.areas[start_id].level, route_polyline=list(planned.polyline),
            blocked_passages=closed, driven_path=driven, title=title,
        )  # fmt: skip

    # The episode is over: a file that cannot be written is reported, never the episode lost.
    output = write_each(
        [
            (picture, draw),
            (belief_file, lambda p: write_belief_map(m, session.planner.belief, p)),
        ]
    )
    notes = {
        picture: "(planned route, blocked door, path driven)",
        belief_file: "(the map with the door marked osmAG:passage_status=closed)",
    }
    for path in output.written:
        echo(f"wrote {path} {notes[path]}")
    return DemoResult(
        ep, map_name, start_id, goal, blocked, tuple(planned.areas), picture, belief_file, output
    )
