"""CLI command ``haltnav plan``: a route over an osmAG map, optionally with doors closed.

Exit status: 0 a route was found, 2 bad usage (unknown map, place, passage or area), 3 no route.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from haltnav_agent.commands.common import EXIT_NO_ROUTE, fail, route_options
from haltnav_agent.errors import HaltnavError, NoRoute


def register(cli: click.Group) -> None:
    """Add this module's commands to the haltnav group."""
    cli.add_command(plan)


@click.command()
@click.argument("map_ref", metavar="MAP")
@click.option(
    "--from",
    "start",
    required=True,
    help="Start: an area name or id (NAME@LEVEL where names repeat), x,y[,level], or an object.",
)
@click.option("--to", "goal", required=True, help="Goal, in the same forms as --from.")
@click.option(
    "--block", "blocks", multiple=True, metavar="PASSAGE", help="Close a passage (id). Repeatable."
)
@click.option(
    "--block-area",
    "block_areas",
    multiple=True,
    metavar="AREA",
    help="Make an area impassable (name or id). Repeatable.",
)
@route_options
@click.option("--json", "as_json", is_flag=True, help="Print the route as JSON.")
@click.option(
    "--resolution", type=float, default=0.1, show_default=True, help="Grid cell size (m)."
)
@click.option(
    "--robot-radius", type=float, default=0.2, show_default=True, help="Inflation radius (m)."
)
@click.option(
    "--cache-dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Cost cache folder (default: $HALTNAV_CACHE or ~/.cache/haltnav).",
)
@click.option("--no-cache", is_flag=True, help="Neither read nor write the cost cache.")
def plan(
    map_ref: str,
    start: str,
    goal: str,
    blocks: tuple[str, ...],
    block_areas: tuple[str, ...],
    via: tuple[str, ...],
    avoid: tuple[str, ...],
    profile: str,
    as_json: bool,
    resolution: float,
    robot_radius: float,
    cache_dir: str | None,
    no_cache: bool,
) -> None:
    """Plan a route over an osmAG MAP (a file or a bundled map name) from --from to --to.

    --via places are passed in order; --avoid areas and kinds and what --profile cannot use
    are never entered. --json prints {"areas": [...], "passages": [...], "cost_m": float,
    "polyline": [[x, y, level], ...]} (area and passage ids). Exit status: 0 route found,
    2 bad usage (unknown map, place, passage, area or profile), 3 no route, or none that
    meets the constraints (the reason is on stderr).
    """
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.constraints import RouteConstraints, parse_profile
    from haltnav_agent.planning.planner import Planner
    from haltnav_agent.resources import bundled_map

    try:
        m = load_map(bundled_map(map_ref))
        planner = Planner(
            m,
            resolution=resolution,
            robot_radius=robot_radius,
            cache_dir=Path(cache_dir) if cache_dir else None,
            use_cache=not no_cache,
            profile=parse_profile(profile),
        )
        for pid in blocks:
            planner.invalidate_passage(pid, "blocked on the command line")
        for aid in block_areas:
            planner.block_area(aid, "blocked on the command line")
        route = planner.route(start, goal, RouteConstraints.of(via, avoid))
    except NoRoute as exc:
        fail(exc, EXIT_NO_ROUTE)
    except HaltnavError as exc:
        fail(exc)
    if as_json:
        click.echo(json.dumps(route.to_json(), ensure_ascii=False))
        return
    names = [m.areas[a].label for a in route.areas]
    click.echo(f"route: {' -> '.join(names)}")
    click.echo(f"cost: {route.cost_m:.2f} m over {len(route.passages)} passage(s)")
    for i, leg in enumerate(route.legs):
        area = m.areas[leg.area]
        level = f" (level {area.level})" if area.level is not None else ""
        out = f" -> passage {leg.exit_passage}" if leg.exit_passage else " -> goal"
        note = " [straight-line fallback]" if leg.fallback else ""
        click.echo(f"  {i + 1}. {area.label}{level}: {leg.cost_m:.2f} m{out}{note}")
