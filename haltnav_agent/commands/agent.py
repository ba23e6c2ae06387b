"""CLI commands: ``haltnav run`` (one episode) and ``haltnav tools`` (tool definitions)."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import click

from haltnav_agent.commands.choices import RegistryChoice
from haltnav_agent.commands.common import (
    belief_option,
    detector_options,
    episode_exit_code,
    exit_after_writes,
    fail,
    recording_options,
    route_options,
    snippet_budget_options,
)
from haltnav_agent.errors import HaltnavError
from haltnav_agent.registry import LLMS, MONITORS, POLICIES, SCORERS

if TYPE_CHECKING:
    from haltnav_agent.agent.runner import Switch
    from haltnav_agent.outputs import WriteOutcome

SWITCH = ("auto", "on", "off")
F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class EpisodeOptions:
    """The options ``run`` and ``chat`` share: dispatcher, world and monitor."""

    llm: str
    model: str | None
    base_url: str | None
    obstacle: tuple[str, ...]
    monitor: str
    scorer: str | None
    scorer_args: tuple[str, ...]
    guided: Switch
    enums: Switch
    timeout_s: float | None
    max_tokens: int | None
    belief: str | None
    belief_policy: str | None
    hide_objects: bool
    detector: str
    detector_args: tuple[str, ...]

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`run_episode` and :func:`open_chat`.

        Raises:
            UserError: A ``--scorer-arg`` is not ``KEY=VALUE``.
        """
        from haltnav_agent.registry import parse_options

        out = asdict(self)
        out["obstacles"] = out.pop("obstacle")
        out["scorer_options"] = parse_options(out.pop("scorer_args"), what="--scorer-arg")
        out["detector_options"] = parse_options(out.pop("detector_args"), what="--detector-arg")
        return out


def _episode_options(fn: F) -> F:
    """Add the :class:`EpisodeOptions`; the command gets them as one argument, ``episode``."""

    @functools.wraps(fn)
    def command(**kwargs: Any) -> Any:
        shared = {name: kwargs.pop(name) for name in EpisodeOptions.__dataclass_fields__}
        return fn(episode=EpisodeOptions(**shared), **kwargs)

    options = [
        click.option(
            "--llm", type=RegistryChoice(LLMS), default="route", show_default=True,
            help="Dispatcher backend (a registered name or module:attr).",
        ),
        click.option(
            "--model", default=None,
            help="Model name (openai; default: the one the server serves) or path (transformers).",
        ),
        click.option("--base-url", default=None, help="OpenAI-compatible server URL (openai)."),
        click.option(
            "--obstacle", multiple=True, help="Close the door at this passage id (repeatable)."
        ),
        click.option(
            "--monitor", type=RegistryChoice(MONITORS), default="full", show_default=True,
        ),
        click.option(
            "--scorer", type=RegistryChoice(SCORERS), default=None,
            help="Visual scorer of the full monitor (default: depth geometry).",
        ),
        click.option(
            "--scorer-arg", "scorer_args", multiple=True, metavar="KEY=VALUE",
            help="Option of --scorer (repeatable), e.g. weights=head.safetensors.",
        ),
        click.option(
            "--guided", type=click.Choice(SWITCH), default="auto", show_default=True,
            help="Offer each turn only the tools and ids that fit the state. auto: on for "
            "transformers, and for openai on a local server or a model of up to 8B.",
        ),
        click.option(
            "--enums", type=click.Choice(SWITCH), default="auto", show_default=True,
            help="Put the valid ids into the tool schemas as enums (openai). auto: on when "
            "guided (a few ids), off otherwise (every id of the map).",
        ),
        click.option(
            "--timeout", "timeout_s", type=click.FloatRange(min=0, min_open=True),
            envvar="HALTNAV_LLM_TIMEOUT", default=None, show_envvar=True,
            help="Seconds to wait for one model reply (openai; default 60, 600 on a local server).",
        ),
        click.option(
            "--max-tokens", type=click.IntRange(min=1), envvar="HALTNAV_LLM_MAX_TOKENS",
            default=None, show_envvar=True, help="Completion token cap per turn (default 512).",
        ),
        belief_option(),
        click.option(
            "--belief-policy", default=None, metavar="TOML", envvar="HALTNAV_BELIEF_POLICY",
            show_envvar=True,
            help="Belief times-to-live and the uncertain penalty, over the packaged belief.toml.",
        ),
        click.option(
            "--hide-objects", is_flag=True,
            help="Keep the objects in the simulator but not in the dispatcher's map.",
        ),
        detector_options(),
    ]  # fmt: skip
    out: Any = command
    for opt in reversed(options):
        out = opt(out)
    return out


@click.command("run")
@click.argument("map_ref", metavar="MAP")
@click.option("--goal", required=True, help="An area, an object or x,y[,level].")
@click.option("--from", "start", default=None, help="Start area (name or id) or x,y[,level].")
@_episode_options
@click.option(
    "--policy", type=RegistryChoice(POLICIES, urls=True), default="builtin", show_default=True,
    help="Local policy: a registered name or the http:// URL of a policy server.",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True)
@snippet_budget_options
@route_options
@recording_options
@click.option(
    "--write-map", default=None,
    help="Write the map with the belief to this .osm file (after the episode; exit 4 if it fails).",
)  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="Print the episode summary as JSON.")
def run_cmd(
    map_ref: str,
    goal: str,
    start: str | None,
    episode: EpisodeOptions,
    policy: str,
    seed: int,
    snippet_steps: int | None,
    snippet_factor: float | None,
    via: tuple[str, ...],
    avoid: tuple[str, ...],
    profile: str,
    record_dir: str | None,
    view: str | None,
    write_map: str | None,
    as_json: bool,
) -> None:
    """Run one navigation episode in the built-in simulator.

    Routes pass --via in order and never enter --avoid or what --profile cannot use; when no
    route can, the episode ends no_route saying why.

    Exit status: 0 succeeded, 1 any other ending, 2 bad usage, 3 the episode ended no_route,
    4 --write-map could not be written.
    """
    from haltnav_agent.agent.context import SNIPPET_STEP_BUDGET
    from haltnav_agent.agent.runner import run_episode
    from haltnav_agent.planning.budget import StepBudget

    try:
        budget = StepBudget.from_options(
            snippet_steps, snippet_factor, min_steps=SNIPPET_STEP_BUDGET
        )
        recording = _recording(record_dir, view)
        run = run_episode(
            map_ref, goal, start=start, policy=policy, seed=seed,
            echo=None if as_json else click.echo, write_map=write_map, snippet_budget=budget,
            via=via, avoid=avoid, profile=profile, observers=recording, **episode.kwargs(),
        )  # fmt: skip
    except HaltnavError as exc:
        fail(exc)
    if as_json:
        click.echo(json.dumps(run.episode.summary(), indent=2))
    output = _closed(recording, run.output, quiet=as_json)
    exit_after_writes(output, episode_exit_code(run.episode.status))


def _recording(record_dir: str | None, view: str | None) -> list[Any]:
    """The ``--record``/``--view`` observer, if either was given (imports nothing otherwise)."""
    if record_dir is None and view is None:
        return []
    from haltnav_agent.record.attach import Recording

    return [Recording(record_dir, view)]


def _closed(recording: list[Any], output: WriteOutcome, *, quiet: bool = False) -> WriteOutcome:
    """Close the recording; the command's writes with its files (each named unless quiet)."""
    if not recording:
        return output
    from haltnav_agent.record.tap import combine_outcomes

    written = recording[0].close()
    if not quiet:
        for path in written.written:
            click.echo(f"recorded {path}")
    return combine_outcomes(output, written)


@click.command("tools")
@click.option(
    "--format", "fmt", type=click.Choice(("openai", "anthropic", "mcp")), default="openai",
    show_default=True,
)  # fmt: skip
def tools_cmd(fmt: str) -> None:
    """Print the navigation tools' definitions as JSON."""
    from haltnav_agent.agent.schemas import tool_definitions

    click.echo(json.dumps(tool_definitions(fmt), indent=2))


@click.command("demo")
@click.option(
    "--out", "out_dir", default="haltnav-demo", show_default=True,
    help="Output folder (made if missing).",
)  # fmt: skip
def demo_cmd(out_dir: str) -> None:
    """Run the embedded demo: a closed door on the way, a halt, a detour, a picture."""
    from pathlib import Path

    from haltnav_agent.agent.demo import run_demo

    try:
        result = run_demo(Path(out_dir), echo=click.echo)
    except HaltnavError as exc:
        fail(exc)
    exit_after_writes(result.output, episode_exit_code(result.episode.status))


@click.command("chat")
@click.argument("map_ref", metavar="MAP")
@click.option("--from", "start", default=None, help="Start area (default: the first room).")
@_episode_options
@recording_options
def chat_cmd(
    map_ref: str,
    start: str | None,
    episode: EpisodeOptions,
    record_dir: str | None,
    view: str | None,
) -> None:
    """Chat with the robot: type goals in plain words, follow-ups, or 'quit'."""
    from haltnav_agent.agent.chat import open_chat, tolerant_input
    from haltnav_agent.outputs import WriteOutcome

    try:
        recording = _recording(record_dir, view)
        chat = open_chat(map_ref, start=start, echo=click.echo, **episode.kwargs())
    except HaltnavError as exc:
        fail(exc)
    for observe in recording:
        observe(chat.session.navigator)
    for line in chat.greeting().lines:
        click.echo(line)
    tolerant_input()
    while True:
        try:
            text = click.prompt("you", prompt_suffix="> ", default="", show_default=False)
        except (EOFError, click.Abort):
            click.echo("")
            break
        turn = chat.handle(text)
        for line in turn.lines:
            click.echo(f"robot> {line}")
        if turn.done:
            break
    output = _closed(recording, WriteOutcome("none"))
    if output.errors:
        exit_after_writes(output, 0)


def register(cli: click.Group) -> None:
    """Add this module's commands to the ``haltnav`` group."""
    for cmd in (run_cmd, tools_cmd, demo_cmd, chat_cmd):
        cli.add_command(cmd)
