"""CLI commands for embedding: ``haltnav mcp`` and ``haltnav prompts render|diff``.

``haltnav mcp MAP`` serves the navigation tools over stdio to an MCP client. The robot is the
built-in simulator (``--sim``, the default); ``--backend URL`` takes the local policy from an
HTTP policy server (``haltnav_agent.executor.policies.http_server``) instead of the built-in one,
still driving the simulator. stdout carries the protocol, so nothing else is printed there.

``haltnav prompts render`` writes the rendered prompts of the pinned maps (system prompt, task
message, subgraph text, snippet phrasing, tool declarations) and ``haltnav prompts diff`` shows
how they differ from the committed snapshots (``tests/prompt_snapshots``); ``--prompts DIR``
renders with an edited copy of the templates. Accept a change with
``pytest tests/test_prompt_regression.py --update-prompts``.
"""

from __future__ import annotations

from pathlib import Path

import click

from haltnav_agent.commands.common import belief_option, fail
from haltnav_agent.errors import HaltnavError

PINNED_MAPS = ("home_apartment", "office_floor")
"""The maps whose prompts the regression tests pin."""

DEFAULT_SNAPSHOTS = Path("tests") / "prompt_snapshots"


@click.command("mcp")
@click.argument("map_ref", metavar="MAP")
@click.option("--sim", "use_sim", is_flag=True, help="Built-in simulator and policy (default).")
@click.option(
    "--backend", "backend_url", default=None, metavar="URL",
    help="HTTP policy server URL for the local policy (the simulator stays the robot).",
)  # fmt: skip
@click.option("--from", "start", default=None, help="Start area or x,y[,level] (default: a room).")
@click.option("--obstacle", multiple=True, help="Close the door at this passage id (repeatable).")
@click.option(
    "--monitor", type=click.Choice(("full", "collision", "none")), default="full", show_default=True
)
@click.option("--seed", type=int, default=0, show_default=True)
@belief_option()
def mcp_cmd(
    map_ref: str,
    use_sim: bool,
    backend_url: str | None,
    start: str | None,
    obstacle: tuple[str, ...],
    monitor: str,
    seed: int,
    belief: str | None,
) -> None:
    """Serve the navigation tools to an MCP client over stdio."""
    if use_sim and backend_url:
        click.echo("error: give --sim or --backend URL, not both", err=True)
        raise SystemExit(2)
    try:
        from haltnav_agent.embed.mcp_server import serve_stdio
        from haltnav_agent.embed.session import NavSession
        from haltnav_agent.osmag.text import area_kind

        session = NavSession.simulated(
            map_ref, monitor=monitor, obstacles=obstacle, policy=backend_url or "builtin",
            seed=seed, belief=belief,
        )  # fmt: skip
        if start is None:
            m = session.map
            rooms = [a for a in m.leaf_areas() if area_kind(a) == "room" and m.passages_of(a.id)]
            start = rooms[0].id if rooms else m.leaf_ids[0]
        session.place(start)
        serve_stdio(session)
    except HaltnavError as exc:
        fail(exc)


@click.group("prompts")
def prompts_group() -> None:
    """Render the dispatcher's prompts and diff them against the snapshots."""


def _render(maps: tuple[str, ...], prompts_dir: str | None) -> dict[str, dict[str, str]]:
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.promptkit.render import render_map_prompts
    from haltnav_agent.resources import bundled_map

    folder = Path(prompts_dir) if prompts_dir else None
    out: dict[str, dict[str, str]] = {}
    for ref in maps or PINNED_MAPS:
        path = bundled_map(ref)
        out[path.stem] = render_map_prompts(load_map(path), prompts_dir=folder)
    return out


_MAP_OPTION = click.option(
    "--map", "maps", multiple=True, help="A map (file or bundled name); default: the pinned maps."
)
_PROMPTS_OPTION = click.option(
    "--prompts", "prompts_dir", default=None, help="Render with this prompts folder instead."
)


@prompts_group.command("render")
@_MAP_OPTION
@_PROMPTS_OPTION
@click.option("--out", "out_dir", default=None, help="Write files here instead of printing.")
def render_cmd(maps: tuple[str, ...], prompts_dir: str | None, out_dir: str | None) -> None:
    """Render the prompts of fixed states of each map."""
    from haltnav_agent.promptkit.snapshots import write_snapshots

    try:
        rendered = _render(maps, prompts_dir)
        for stem, files in rendered.items():
            if out_dir is not None:
                report = write_snapshots(files, Path(out_dir) / stem)
                click.echo(f"{report.directory}: {len(files)} files")
                continue
            for name, text in files.items():
                click.echo(f"===== {stem}/{name}")
                click.echo(text, nl=False)
    except HaltnavError as exc:
        fail(exc)


@prompts_group.command("diff")
@_MAP_OPTION
@_PROMPTS_OPTION
@click.option(
    "--against", "against", default=str(DEFAULT_SNAPSHOTS), show_default=True,
    help="Snapshot folder to compare with (one sub-folder per map).",
)  # fmt: skip
def diff_cmd(maps: tuple[str, ...], prompts_dir: str | None, against: str) -> None:
    """Show how the rendered prompts differ from the snapshots; exit 1 if they do."""
    from haltnav_agent.promptkit.snapshots import compare_snapshots

    root = Path(against)
    if not root.is_dir():
        click.echo(f"error: no snapshot folder {root} (give --against DIR)", err=True)
        raise SystemExit(2)
    try:
        rendered = _render(maps, prompts_dir)
    except HaltnavError as exc:
        fail(exc)
    differ = False
    for stem, files in rendered.items():
        report = compare_snapshots(files, root / stem)
        if report.ok:
            click.echo(f"{stem}: prompts match {report.directory}")
            continue
        differ = True
        click.echo(report.message("pytest tests/test_prompt_regression.py --update-prompts"))
    raise SystemExit(1 if differ else 0)


def register(cli: click.Group) -> None:
    """Add this module's commands to the haltnav group."""
    cli.add_command(mcp_cmd)
    cli.add_command(prompts_group)
