"""One episode from names, as ``haltnav run`` runs it."""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from haltnav_agent.agent.compose import build_sim_session, default_start
from haltnav_agent.agent.episode import Episode
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.agent.report import LiveReporter
from haltnav_agent.grounding import Place, ground
from haltnav_agent.messages import LLMSettings
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.outputs import WriteOutcome, write_each
from haltnav_agent.planning.budget import StepBudget
from haltnav_agent.planning.constraints import RobotProfile, RouteConstraints, parse_profile
from haltnav_agent.protocols import LLMBackend

if TYPE_CHECKING:
    from haltnav_agent.agent.navigator import Navigator
    from haltnav_agent.planning.planner import Planner

__all__ = [
    "Dispatcher",
    "EpisodeRun",
    "Switch",
    "config_for",
    "guided_by_default",
    "llm_options",
    "make_dispatcher",
    "resolve_start",
    "run_episode",
    "start_for",
]

Switch = Literal["auto", "on", "off"]

_SMALL_B = 8.0
"""Models of up to this many billion parameters count as small (guided by default)."""
_SIZE_TAG = re.compile(r"(?<![\d.])(\d+(?:\.\d+)?)\s*([mb])(?![a-z])", re.IGNORECASE)


@dataclass(frozen=True)
class EpisodeRun:
    """An episode and what became of the files it was asked to write.

    Attributes:
        episode: The episode (its own ``status`` says how it ended).
        output: The map file (``write_map``): ``none`` when not asked, else written or why not.
    """

    episode: Episode
    output: WriteOutcome = WriteOutcome("none")


def guided_by_default(llm: str, model: str | None = None, base_url: str | None = None) -> bool:
    """The ``--guided auto`` rule: guide small or local models, not large hosted ones.

    On for ``transformers`` (local models, SmolLM2 by default). For ``openai``: on when the
    server runs on this machine (``localhost``, ``127.x``, ``::1``), or when the model name says
    it has at most 8B parameters (``135M``, ``0.5b``, ``qwen2.5:7b``; the largest size tag in
    the name counts). Off for everything else (``route`` has its own logic).
    """
    if llm in ("transformers", "smollm2"):
        return True
    if llm != "openai":
        return False
    from haltnav_agent.agent.llm.openai_chat import DEFAULT_BASE_URL, is_local_url

    if is_local_url(base_url or os.environ.get("OPENAI_BASE_URL") or DEFAULT_BASE_URL):
        return True
    sizes = [
        float(n) / (1000.0 if unit.lower() == "m" else 1.0)
        for n, unit in _SIZE_TAG.findall(model or "")
    ]
    return bool(sizes) and max(sizes) <= _SMALL_B


def _on(switch: Switch, auto: bool) -> bool:
    return switch == "on" or (switch == "auto" and auto)


def config_for(
    llm: str,
    *,
    guided: Switch = "auto",
    model: str | None = None,
    base_url: str | None = None,
    max_tokens: int | None = None,
) -> NavigatorConfig | None:
    """Episode settings for a backend: guided turns per ``guided``, and the reply token cap."""
    on = _on(guided, guided_by_default(llm, model, base_url))
    if not on and max_tokens is None:
        return None
    settings = LLMSettings() if max_tokens is None else LLMSettings(max_tokens=max_tokens)
    return NavigatorConfig(loop=LoopConfig(guided=on, settings=settings))


def llm_options(
    llm: str,
    model: str | None,
    base_url: str | None,
    *,
    timeout_s: float | None = None,
    narrow_schemas: bool | None = None,
) -> dict[str, Any]:
    """Keyword arguments for a named LLM backend from CLI-style options.

    Without a model, ``openai`` asks the server which one it serves. ``transformers`` takes the
    model as a path or hub id; any other registered backend (a plugin's) gets ``model`` and
    ``base_url`` when they are given.
    """
    if llm == "openai":
        opts: dict[str, Any] = {"model": model}
        if base_url:
            opts["base_url"] = base_url
        if timeout_s is not None:
            opts["timeout_s"] = timeout_s
        if narrow_schemas is not None:
            opts["narrow_schemas"] = narrow_schemas
        return opts
    if llm == "transformers":
        return {"model_path_or_id": model} if model else {}
    if llm in ("route", "smollm2"):
        return {}
    given = {"model": model, "base_url": base_url}
    return {k: v for k, v in given.items() if v is not None}


@dataclass(frozen=True)
class Dispatcher:
    """The dispatcher model of an episode, as chosen by name and CLI-style options.

    Attributes:
        llm: A backend name for :func:`build_sim_session`, or a backend already built (an
            ``openai`` one, whose model was resolved from the server).
        options: Keyword arguments for a named backend.
        config: Episode settings (guided turns, reply token cap), or None for the defaults.
        guided: Whether turns are guided.
        model: The model name, when known.
    """

    llm: str | LLMBackend
    options: dict[str, Any] = field(default_factory=dict)
    config: NavigatorConfig | None = None
    guided: bool = False
    model: str | None = None


def make_dispatcher(
    llm: str = "route",
    *,
    model: str | None = None,
    base_url: str | None = None,
    guided: Switch = "auto",
    enums: Switch = "auto",
    timeout_s: float | None = None,
    max_tokens: int | None = None,
) -> Dispatcher:
    """Choose the dispatcher: backend, guided turns, id enums, timeout and token cap.

    Args:
        llm: ``route``, ``openai``, ``transformers`` or a ``module:attr`` entry point.
        model: Model name (openai; default: the only one the server serves) or path
            (transformers).
        base_url: Server URL for ``openai``.
        guided: Guided turns; ``auto`` is :func:`guided_by_default`.
        enums: Id enums in the tool schemas (``openai``); ``auto`` is on when guided, where
            they list the few ids valid now, and off otherwise, where they list every id of
            the map and cost thousands of prompt tokens on servers without constrained
            decoding.
        timeout_s: Seconds per reply (``openai``).
        max_tokens: Completion token cap of each turn.

    Raises:
        LLMError: ``openai`` without a model, and the server does not serve exactly one (the
            message lists them).
    """
    if llm != "openai":
        config = config_for(llm, guided=guided, model=model, max_tokens=max_tokens)
        on = bool(config and config.loop.guided)
        return Dispatcher(llm, llm_options(llm, model, base_url), config, on, model)
    from haltnav_agent.agent.llm.openai_chat import OpenAIChatLLM

    backend = OpenAIChatLLM(**llm_options(llm, model, base_url, timeout_s=timeout_s))
    resolved = backend.resolve_model()
    config = config_for(
        llm, guided=guided, model=resolved, base_url=backend.base_url, max_tokens=max_tokens
    )
    on = bool(config and config.loop.guided)
    backend.narrow_schemas = _on(enums, on)
    return Dispatcher(backend, {}, config, on, resolved)


def _with_budget(
    config: NavigatorConfig | None, budget: StepBudget | None
) -> NavigatorConfig | None:
    if budget is None:
        return config
    return replace(config or NavigatorConfig(), snippet_budget=budget)


def resolve_start(session_map: Any, start: str) -> Place:
    """A start given as text (an area, an object or ``x,y[,level]``), grounded once.

    Raises:
        UnknownArea, AmbiguousArea, UserError: It does not ground to one place.
    """
    return ground(session_map, start).require()


def start_for(m: OsmAGMap, planner: Planner, goal: str) -> str:
    """``run``'s start without ``--from``: the room farthest from what the words ground to.

    Words the grounder cannot place alone (the dispatcher may still) start in the first room
    with a door, so the dispatcher gets to answer them.
    """
    g = ground(m, goal)
    if g.place is not None or g.candidates:
        return default_start(m, planner, g if g.place else g.picked(g.candidates[0]))
    rooms = [a.id for a in m.leaf_areas() if a.area_type == "room" and m.passages_of(a.id)]
    return rooms[0] if rooms else m.leaf_ids[0]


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
    snippet_budget: StepBudget | None = None,
    guided: Switch = "auto",
    enums: Switch = "auto",
    timeout_s: float | None = None,
    max_tokens: int | None = None,
    scorer: str | None = None,
    scorer_options: Mapping[str, Any] | None = None,
    via: Sequence[str] = (),
    avoid: Sequence[str] = (),
    profile: str | RobotProfile = "default",
    belief: str | None = None,
    belief_policy: str | None = None,
    hide_objects: bool = False,
    observers: Sequence[Callable[[Navigator], object]] = (),
    detector: str = "sim",
    detector_options: Mapping[str, Any] | None = None,
) -> EpisodeRun:
    """Build a simulator session and run one episode to ``goal``.

    Args:
        map_ref: A map file or bundled map name.
        goal: The user's words; the dispatcher grounds them (and the live account says how).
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
        snippet_budget: How many steps each snippet gets (default: scaled with its leg).
        guided: Guided turns (see :func:`make_dispatcher`).
        enums: Id enums in tool schemas (see :func:`make_dispatcher`).
        timeout_s: Seconds per model reply (``openai``).
        max_tokens: Completion token cap per turn.
        scorer: The full monitor's visual scorer by registry name (default: depth geometry).
        scorer_options: Its constructor options (``weights`` for ``halting_head`` ...).
        via: Places the routes pass, in order.
        avoid: Areas or area kinds the routes never enter.
        profile: The robot profile (a :class:`RobotProfile` or text for :func:`parse_profile`).
        belief: A belief store shared with other robots (``sqlite:PATH``, ``postgresql://``).
        belief_policy: A TOML file of belief times-to-live and the uncertain penalty.
        hide_objects: Keep the objects in the simulator but not in the dispatcher's map; the
            written map then holds only the objects the robot found.
        observers: Each is called with the navigator before the episode (to subscribe a
            recorder or a viewer to its events).
        detector: The object detector of room searches, by registry name.
        detector_options: Its constructor options (``model``, ``base_url`` for ``openai``).

    Raises:
        UserError: An unknown profile, or a place to pass or area to avoid not in the map.
    """
    robot = parse_profile(profile) if isinstance(profile, str) else profile
    d = make_dispatcher(
        llm, model=model, base_url=base_url, guided=guided, enums=enums, timeout_s=timeout_s,
        max_tokens=max_tokens,
    )  # fmt: skip
    session = build_sim_session(
        map_ref, llm=d.llm, llm_options=d.options, monitor=monitor, obstacles=obstacles,
        policy=policy, seed=seed, config=_with_budget(d.config, snippet_budget), scorer=scorer,
        scorer_options=scorer_options, belief=belief, belief_policy=belief_policy,
        hide_objects=hide_objects, detector=detector, detector_options=detector_options,
    )  # fmt: skip
    session.planner.profile = robot
    if echo is not None:
        session.navigator.subscribe(LiveReporter(session.map, echo))
    for observe in observers:
        observe(session.navigator)
    where: Place | str = (
        resolve_start(session.map, start)
        if start
        else start_for(session.map, session.planner, goal)
    )
    # The words go to the dispatcher verbatim; the live account prints the goal it sets.
    episode = session.navigator.run(goal, start=where, route=RouteConstraints.of(via, avoid))
    if write_map is None:
        return EpisodeRun(episode)
    from haltnav_agent.planning.belief_tags import write_belief_map

    state = session.planner.belief
    output = write_each([(Path(write_map), lambda p: write_belief_map(session.map, state, p))])
    return EpisodeRun(episode, output)
