"""One episode from names, as ``haltnav run`` runs it."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from haltnav_agent.agent.compose import build_sim_session, default_start
from haltnav_agent.agent.episode import Episode
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.agent.report import LiveReporter
from haltnav_agent.outputs import WriteOutcome, write_each
from haltnav_agent.planning.place import parse_place
from haltnav_agent.types import Pose

__all__ = ["EpisodeRun", "config_for", "llm_options", "resolve_start", "run_episode"]


@dataclass(frozen=True)
class EpisodeRun:
    """An episode and what became of the files it was asked to write.

    Attributes:
        episode: The episode (its own ``status`` says how it ended).
        output: The map file (``write_map``): ``none`` when not asked, else written or why not.
    """

    episode: Episode
    output: WriteOutcome = WriteOutcome("none")


def config_for(llm: str) -> NavigatorConfig | None:
    """Episode settings for a backend: small local models get guided turns."""
    if llm in ("transformers", "smollm2"):
        return NavigatorConfig(loop=LoopConfig(guided=True))
    return None


def llm_options(llm: str, model: str | None, base_url: str | None) -> dict[str, Any]:
    """Keyword arguments for a named LLM backend from CLI-style options.

    ``openai`` defaults to gpt-4o-mini and ``transformers`` takes the model as a path or hub
    id; any other backend (a plugin's) gets ``model`` and ``base_url`` when they are given.
    """
    if llm == "openai":
        return {"model": model or "gpt-4o-mini", **({"base_url": base_url} if base_url else {})}
    if llm == "transformers":
        return {"model_path_or_id": model} if model else {}
    if llm in ("route", "smollm2"):
        return {}
    given = {"model": model, "base_url": base_url}
    return {k: v for k, v in given.items() if v is not None}


def resolve_start(session_map: Any, start: str) -> Pose | str:
    """A start given as text: an area (name or id) or ``x,y[,level]``."""
    place = parse_place(session_map, start)
    if place.point is not None:
        x, y = place.point
        return Pose(x, y, place.level, 0.0)
    return start


def run_episode(
    map_ref: str | Path,
    goal: str,
    *,
    start: str | None = None,
    llm: str = "route",
    model: str | None = None,
    base_url: str | None = None,
    obstacles: Sequence[str] = (),
    monitor: str = "full",
    policy: str = "builtin",
    seed: int = 0,
    echo: Callable[[str], None] | None = None,
    write_map: str | Path | None = None,
    scorer: str | None = None,
    scorer_options: Mapping[str, Any] | None = None,
) -> EpisodeRun:
    """Build a simulator session and run one episode to ``goal``.

    Args:
        map_ref: A map file or bundled map name.
        goal: The goal in words the map knows.
        start: Start area or ``x,y[,level]``; by default the room farthest from the goal.
        llm: ``route``, ``openai``, ``transformers`` or another registered backend.
        model: Model name (openai) or local path (transformers).
        base_url: Server URL for ``openai``.
        obstacles: Passage ids to close in the simulator.
        monitor: ``full``, ``collision``, ``none`` or another registered monitor.
        policy: ``builtin``, another registered policy or a policy server URL.
        seed: Seed of the built-in policy's noise.
        echo: Receives the live account, line by line.
        write_map: Write the map with the episode's belief (closed passages and why) here,
            after the episode; a failed write is reported in the result, the episode is kept.
        scorer: The full monitor's visual scorer by registry name (default: depth geometry).
        scorer_options: Its constructor options (``weights`` for ``halting_head`` ...).
    """
    options = llm_options(llm, model, base_url)
    session = build_sim_session(
        map_ref, llm=llm, llm_options=options, monitor=monitor, obstacles=obstacles,
        policy=policy, seed=seed, config=config_for(llm), scorer=scorer,
        scorer_options=scorer_options,
    )  # fmt: skip
    if echo is not None:
        session.navigator.subscribe(LiveReporter(session.map, echo))
    where: Pose | str = (
        resolve_start(session.map, start)
        if start
        else default_start(session.map, session.planner, goal)
    )
    episode = session.navigator.run(goal, start=where)
    if write_map is None:
        return EpisodeRun(episode)
    from haltnav_agent.osmag.write import write_osm

    closed = {pid: b.reason for pid, b in session.planner.belief.closed.items()}
    output = write_each(
        [(Path(write_map), lambda p: write_osm(session.map, p, closed_passages=closed))]
    )
    return EpisodeRun(episode, output)
