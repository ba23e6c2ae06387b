"""CLI commands of the built-in simulator: ``haltnav sim render`` (and ``sim drive``).

Other modules add commands to :data:`sim_group`; :func:`register` puts the group on the CLI.
"""

from __future__ import annotations

import math

import click

from haltnav_agent.commands.choices import RegistryChoice
from haltnav_agent.commands.common import EXIT_FAILED, EXIT_NO_ROUTE, fail, snippet_budget_options
from haltnav_agent.errors import HaltnavError, NoRoute, OutputError, UserError
from haltnav_agent.registry import POLICIES

__all__ = ["parse_pose", "register", "sim_group"]


def parse_pose(text: str) -> tuple[float, float, str | None, float]:
    """``x,y[,level],yaw`` (yaw in degrees) to ``(x, y, level, yaw_rad)``.

    Raises:
        UserError: Not three or four comma-separated fields, or a number that is not one.
    """
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (3, 4):
        raise UserError(f"--pose {text!r}: expected x,y,yaw or x,y,level,yaw (yaw in degrees)")
    level = parts[2] if len(parts) == 4 else None
    try:
        x, y, yaw = float(parts[0]), float(parts[1]), float(parts[-1])
    except ValueError:
        raise UserError(f"--pose {text!r}: x, y and yaw must be numbers") from None
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise UserError(f"--pose {text!r}: x, y and yaw must be finite")
    return x, y, level, math.radians(yaw)


@click.group(name="sim")
def sim_group() -> None:
    """The built-in simulator: render egocentric views of an osmAG map."""


@sim_group.command("render")
@click.argument("map_ref", metavar="MAP")
@click.option(
    "--pose", required=True, help="x,y[,level],yaw: metres, yaw in degrees (0 = east, CCW)."
)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="RGB PNG.")
@click.option(
    "--depth",
    "depth_out",
    type=click.Path(dir_okay=False),
    default=None,
    help="Colour-mapped depth PNG (TURBO, 0..max-depth; black = no reading).",
)
@click.option(
    "--depth-mm",
    "depth_mm_out",
    type=click.Path(dir_okay=False),
    default=None,
    help="16-bit PNG of depth in millimetres (0 = no reading).",
)
@click.option(
    "--obstacle",
    "closed",
    multiple=True,
    metavar="PASSAGE",
    help="Close this passage with a door (repeatable).",
)
@click.option(
    "--renderer", default="numpy", show_default=True,
    help="A registered renderer: numpy, pybullet or a plugin's.",
)  # fmt: skip
@click.option("--width", default=320, show_default=True)
@click.option("--height", default=240, show_default=True)
@click.option("--hfov", default=79.0, show_default=True, help="Horizontal field of view, degrees.")
@click.option("--camera-height", default=0.88, show_default=True, help="Metres above the floor.")
@click.option("--max-depth", default=10.0, show_default=True, help="Farther depth reads 0.")
def render_cmd(
    map_ref: str,
    pose: str,
    output: str,
    depth_out: str | None,
    depth_mm_out: str | None,
    closed: tuple[str, ...],
    renderer: str,
    width: int,
    height: int,
    hfov: float,
    camera_height: float,
    max_depth: float,
) -> None:
    """Render the robot's RGB-D view at --pose on MAP (a file or a bundled map name)."""
    from haltnav_agent.executor.sim.images import depth_colour, depth_mm16, write_png
    from haltnav_agent.executor.sim.simulator import Simulator
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map
    from haltnav_agent.types import Pose

    try:
        x, y, level, yaw = parse_pose(pose)
        osm_map = load_map(bundled_map(map_ref))
        with Simulator(
            osm_map,
            renderer=renderer,
            width=width,
            height=height,
            hfov_deg=hfov,
            camera_height=camera_height,
            max_depth=max_depth,
        ) as sim:
            for passage in closed:
                sim.close_passage(passage)
            frame = sim.render(Pose(x, y, level, yaw))
            area = sim.world.area_at(x, y, frame.pose.level)
            written = [write_png(output, frame.rgb)]
            if depth_out:
                written.append(write_png(depth_out, depth_colour(frame.depth, max_depth)))
            if depth_mm_out:
                written.append(write_png(depth_mm_out, depth_mm16(frame.depth)))
    except OutputError as exc:
        fail(exc)
    except HaltnavError as exc:
        raise click.ClickException(exc.message) from None
    valid = frame.depth[frame.depth > 0]
    where = area.label if area is not None else "outside every area"
    near = f", nearest {valid.min():.2f} m" if valid.size else ""
    click.echo(f"level {frame.pose.level}, in {where}{near}: wrote {', '.join(map(str, written))}")


class _UsageFailure(click.ClickException):
    """A bad argument or map: exit status 2, apart from 1 (did not arrive)."""

    exit_code = 2


@sim_group.command("drive")
@click.argument("map_ref", metavar="MAP")
@click.option("--from", "start", required=True, help="Start area (name or id) or x,y[,level].")
@click.option("--to", "goal", required=True, help="Goal area (name or id), object or x,y[,level].")
@click.option(
    "--obstacle", multiple=True, metavar="PASSAGE", help="Close this passage (repeatable)."
)
@click.option(
    "--policy", type=RegistryChoice(POLICIES, urls=True), default="builtin", show_default=True,
    help="Local policy: a registered name or the http:// URL of a policy server.",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the policy.")
@snippet_budget_options
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def drive_cmd(
    map_ref: str,
    start: str,
    goal: str,
    obstacle: tuple[str, ...],
    policy: str,
    seed: int,
    snippet_steps: int | None,
    snippet_factor: float | None,
    as_json: bool,
) -> None:
    """Drive the planner's route snippet by snippet, with no monitor and no LLM (the baseline).

    Exit status: 0 arrived, 1 did not arrive, 2 bad arguments or map, 3 no route.
    """
    import json

    from haltnav_agent.agent.compose import drive_route
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.budget import StepBudget
    from haltnav_agent.resources import bundled_map

    try:
        budget = StepBudget.from_options(snippet_steps, snippet_factor)
        m = load_map(bundled_map(map_ref))
        result = drive_route(m, start, goal, obstacle, policy, seed=seed, budget=budget)
    except NoRoute as exc:
        fail(exc, EXIT_NO_ROUTE)
    except HaltnavError as exc:
        raise _UsageFailure(exc.message) from None
    click.echo(json.dumps(result.to_json(), indent=2) if as_json else result.summary(m))
    if result.status != "arrived":
        raise SystemExit(EXIT_FAILED)


def register(cli: click.Group) -> None:
    """Add the ``sim`` group to the haltnav CLI."""
    cli.add_command(sim_group)
