"""CLI commands over osmAG maps: ``haltnav validate`` and ``haltnav render``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from haltnav_agent.commands.common import EXIT_NO_ROUTE, fail
from haltnav_agent.errors import HaltnavError, NoRoute, OutputError, UserError


def _map_path(ref: str) -> Path | None:
    from haltnav_agent.resources import bundled_map

    try:
        return bundled_map(ref)
    except UserError:
        return None


def register(cli: click.Group) -> None:
    """Add this module's commands to the haltnav group."""
    cli.add_command(validate)
    cli.add_command(render)


@click.command()
@click.argument("map_ref", metavar="MAP")
@click.option("--strict", is_flag=True, help="Fail (exit 1) on any error-severity defect.")
@click.option("--json", "as_json", is_flag=True, help="Print the full report as JSON.")
@click.option("--max-per-kind", default=3, show_default=True, help="Diagnostics shown per kind.")
@click.option(
    "--max-elements",
    type=click.IntRange(min=1),
    default=None,
    help="XML element budget (default: $HALTNAV_MAX_MAP_ELEMENTS or 1,000,000).",
)
@click.option(
    "--max-level-extent",
    type=click.FloatRange(min=0, min_open=True),
    default=1000.0,
    show_default=True,
    help="Flag a level whose bounding box is longer than this many metres.",
)
@click.option(
    "--suggest-links",
    is_flag=True,
    help="List every stair/elevator shaft and the vertical passages it lacks (always in --json).",
)
@click.option(
    "--fix",
    "fix_out",
    default=None,
    type=click.Path(dir_okay=False),
    help="Write a copy of MAP with those vertical passages added (tagged haltnav:inferred).",
)
def validate(
    map_ref: str,
    strict: bool,
    as_json: bool,
    max_per_kind: int,
    max_elements: int | None,
    max_level_extent: float,
    suggest_links: bool,
    fix_out: str | None,
) -> None:
    """Check an osmAG MAP (a file or a bundled map name) and summarise its defects.

    Implausible geometry (an area far larger than the others of its level, a level beyond
    --max-level-extent) is reported as an error. Limits: 64 MiB ($HALTNAV_MAX_MAP_BYTES) and
    1,000,000 XML elements (--max-elements, $HALTNAV_MAX_MAP_ELEMENTS). Also reports duplicate
    areas, the passage graph's components, levels without links and stairs/elevators that look
    like one shaft on several levels.

    Exit status: 0 usable (also "usable with errors"), 1 errors (strict-mode errors, or no
    usable area), 2 unreadable or a bad --fix path, 4 the --fix copy could not be written.
    """
    from haltnav_agent.osmag.validate import (
        GeometryLimits,
        ValidationReport,
        fix_vertical_links,
        format_fix,
        format_report,
        validate_map,
    )

    path = _map_path(map_ref)
    if path is None:
        report = ValidationReport(
            "unreadable", map_ref, strict, message="no such file or bundled map"
        )
    else:
        try:
            report = validate_map(
                path,
                strict=strict,
                max_elements=max_elements,
                limits=GeometryLimits(max_level_extent_m=max_level_extent),
            )
        except HaltnavError as exc:  # a bad limit in the environment
            raise click.UsageError(exc.message) from None
    fix = None
    if fix_out is not None and report.map is not None and report.map.areas:
        try:
            fix = fix_vertical_links(
                report,
                fix_out,
                max_elements=max_elements,
                limits=GeometryLimits(max_level_extent_m=max_level_extent),
            )
        except HaltnavError as exc:
            click.echo(format_report(report, max_per_kind=max_per_kind), err=as_json)
            fail(exc)
    if as_json:
        data = report.to_json()
        if fix is not None:
            data["fix"] = fix.to_json()
        click.echo(json.dumps(data, indent=2, ensure_ascii=False))
    else:
        click.echo(format_report(report, max_per_kind=max_per_kind, suggest_links=suggest_links))
        if fix is not None:
            click.echo(format_fix(fix))
    sys.exit(report.exit_code)


@click.command()
@click.argument("map_ref", metavar="MAP")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="PNG file.")
@click.option("--level", default=None, help="Level to draw (default: route start, else lowest).")
@click.option("--from", "start", default=None, help="Route start: area name/id or x,y[,level].")
@click.option("--to", "goal", default=None, help="Route goal: area name/id or x,y[,level].")
@click.option("--scale", type=float, default=None, help="Pixels per metre.")
@click.option("--title", default=None, help="Heading text.")
def render(
    map_ref: str,
    output: str,
    level: str | None,
    start: str | None,
    goal: str | None,
    scale: float | None,
    title: str | None,
) -> None:
    """Draw one level of an osmAG MAP to a PNG, optionally with a planned route.

    Exit status: 0 drawn, 1 a bad map or level, 2 bad usage, 3 no route, 4 the PNG could not
    be written.
    """
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.osmag.render import render_map

    if (start is None) != (goal is None):
        raise click.UsageError("--from and --to go together")
    path = _map_path(map_ref)
    if path is None:
        raise click.ClickException(f"map {map_ref!r} is neither a file nor a bundled map")
    try:
        osm_map = load_map(path)
        polyline: list[tuple[float, float, str | None]] | None = None
        if start is not None and goal is not None:
            from haltnav_agent.planning import Planner  # only when a route is asked for

            # The planner parses the text itself: area name or id, object, or x,y[,level].
            route = Planner(osm_map).route(start, goal)
            polyline = [(float(p[0]), float(p[1]), p[2]) for p in route.polyline]
        out = render_map(
            osm_map,
            output,
            level=level,
            route_polyline=polyline,
            title=title,
            scale_px_per_m=scale,
        )
    except (OutputError, NoRoute) as exc:
        fail(exc, EXIT_NO_ROUTE)
    except HaltnavError as exc:
        raise click.ClickException(exc.message) from None
    levels = sorted({str(p[2]) for p in polyline or [] if p[2] is not None})
    note = f" (route uses levels {', '.join(levels)})" if len(levels) > 1 else ""
    click.echo(f"wrote {out}{note}")
