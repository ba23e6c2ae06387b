"""``NavSession``: the object an app keeps across turns (one robot, one map belief).

It wraps a :class:`~haltnav_agent.agent.navigator.Navigator` and adds what an embedding app
needs: sync and async runs with cancellation from the host, event callbacks for progress and
halts, the belief saved to and restored from JSON, the map written with its closed passages, and
episodes driven by the app's own model through tool calls (the MCP server, the OpenAI dispatcher
and the LangChain tools all execute their calls here).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from haltnav_agent.agent.episode import Episode, EpisodeStatus
from haltnav_agent.agent.events import (
    EpisodeFinished,
    Event,
    HaltRaised,
    MapUpdated,
    Replanned,
    SnippetDispatched,
    SnippetEnded,
)
from haltnav_agent.agent.navigator import Navigator, NavigatorConfig
from haltnav_agent.agent.toolkit import Tool, ToolBox
from haltnav_agent.agent.tools import set_goal
from haltnav_agent.embed.driven import (
    DrivenEpisode,
    NavigateOutput,
    StartOutput,
    error_result,
    session_toolbox,
)
from haltnav_agent.errors import HaltnavError, UserError
from haltnav_agent.messages import ToolCall, ToolResultMessage, ToolSpec
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.protocols import Backend, LLMBackend, LocalPolicy, Monitor
from haltnav_agent.types import Pose

if TYPE_CHECKING:
    from haltnav_agent.agent.compose import SimSession
    from haltnav_agent.executor.sim.simulator import Simulator

__all__ = ["BELIEF_FORMAT", "PROGRESS_EVENTS", "NavSession"]

_log = logging.getLogger(__name__)

BELIEF_FORMAT = "haltnav-belief"
"""The ``format`` field of a saved belief file."""

PROGRESS_EVENTS = (SnippetDispatched, SnippetEnded, Replanned, MapUpdated, EpisodeFinished)
"""The events ``on_progress`` callbacks receive (halts go to ``on_halt``, steps to neither)."""


class NavSession:
    """One robot on one map, kept by an app across turns.

    The belief (closed passages, blocked areas) and the robot's pose carry over from one episode
    to the next. Episodes run one at a time: a second ``go`` while one runs is refused.

    Args:
        navigator: The navigator to drive.
        simulator: The built-in simulator behind it, if any (to inject obstacles in demos).
    """

    def __init__(self, navigator: Navigator, *, simulator: Simulator | None = None) -> None:
        self.navigator = navigator
        self.simulator = simulator
        self.last_episode: Episode | None = None
        self._subscribers: list[Callable[[Event], None]] = []
        # Re-entrant: the navigate tool runs a whole episode from inside execute().
        self._busy = threading.RLock()
        self._running = False
        self._driven: DrivenEpisode | None = None
        self._session_tools = session_toolbox()
        navigator.subscribe(self._fan_out)

    # ---- construction ------------------------------------------------------------------------

    @classmethod
    def from_sim(cls, sim: SimSession) -> NavSession:
        """A session over a simulator session from ``build_sim_session``."""
        return cls(sim.navigator, simulator=sim.simulator)

    @classmethod
    def simulated(
        cls,
        map_ref: str | Path | OsmAGMap,
        *,
        llm: str | LLMBackend = "route",
        llm_options: Mapping[str, Any] | None = None,
        monitor: str | Monitor | None = "full",
        obstacles: Sequence[str] = (),
        policy: str | LocalPolicy = "builtin",
        start: Pose | str | None = None,
        config: NavigatorConfig | None = None,
        seed: int | None = 0,
    ) -> NavSession:
        """A session in the built-in simulator.

        Args:
            map_ref: A map file, a bundled map name or a loaded map.
            llm: The dispatcher model for ``go`` (a registry name or a backend).
            llm_options: Keyword arguments for a named backend (``model``, ``base_url``...).
            monitor: ``full``, ``collision``, ``none`` or a Monitor.
            obstacles: Passage ids closed in the simulator only (the belief does not know them).
            policy: ``builtin``, an ``http://`` policy server URL or a LocalPolicy.
            start: Where to place the robot (an area or a Pose); ``None`` leaves it unplaced.
            config: Episode settings.
            seed: Seed of the built-in policy's noise.
        """
        from haltnav_agent.agent.compose import build_sim_session

        sim = build_sim_session(
            map_ref, llm=llm, llm_options=llm_options, monitor=monitor, obstacles=obstacles,
            policy=policy, config=config, seed=seed,
        )  # fmt: skip
        session = cls.from_sim(sim)
        if start is not None:
            session.place(start)
        return session

    @classmethod
    def on_backend(
        cls,
        map: OsmAGMap,  # noqa: A002 - the Navigator's keyword
        backend: Backend,
        policy: LocalPolicy,
        llm: LLMBackend,
        monitor: Monitor | None = None,
        *,
        config: NavigatorConfig | None = None,
    ) -> NavSession:
        """A session over any Backend (a robot bridge, another simulator)."""
        return cls(Navigator(map, backend, policy, llm, monitor, config=config))

    @property
    def map(self) -> OsmAGMap:
        """The map."""
        return self.navigator.map

    # ---- events ------------------------------------------------------------------------------

    def subscribe(self, fn: Callable[[Event], None]) -> Callable[[], None]:
        """Receive every event of later episodes; returns a function that unsubscribes."""
        self._subscribers.append(fn)
        return lambda: self._subscribers.remove(fn) if fn in self._subscribers else None

    def on_progress(self, fn: Callable[[Event], None]) -> Callable[[], None]:
        """Receive snippet, replan, map-update and episode-end events (see PROGRESS_EVENTS)."""
        return self.subscribe(lambda ev: fn(ev) if isinstance(ev, PROGRESS_EVENTS) else None)

    def on_halt(self, fn: Callable[[HaltRaised], None]) -> Callable[[], None]:
        """Receive every monitor halt as it happens."""
        return self.subscribe(lambda ev: fn(ev) if isinstance(ev, HaltRaised) else None)

    def _fan_out(self, event: Event) -> None:
        # The navigator's bus already isolates a failing subscriber; keep the others running.
        for fn in list(self._subscribers):
            try:
                fn(event)
            except Exception:  # a broken app callback must not stop the robot
                _log.exception("session subscriber %r failed", fn)

    # ---- episodes run by the session's own dispatcher ----------------------------------------

    def place(self, start: Pose | str) -> None:
        """Put the robot at a pose, an area (name or id) or ``x,y[,level]``."""
        self.navigator.start_at(self._start(start))

    def _start(self, start: Pose | str) -> Pose | str:
        if isinstance(start, Pose):
            return start
        from haltnav_agent.agent.runner import resolve_start

        return resolve_start(self.map, start)

    def go(self, goal: str, *, start: Pose | str | None = None) -> Episode:
        """Navigate to ``goal`` with the session's dispatcher model; blocks until it ends.

        Raises:
            UserError: Another episode is running or a tool-driven episode is open.
            ExecutorError: The robot was never placed and no ``start`` was given.
        """
        if not self._busy.acquire(blocking=False):
            raise UserError("an episode is already running in this session; cancel it first")
        try:
            if self._driven is not None:
                raise UserError(
                    "a tool-driven episode is open; finish it (or start_episode anew) first"
                )
            return self._run(goal, start)
        finally:
            self._busy.release()

    async def ago(self, goal: str, *, start: Pose | str | None = None) -> Episode:
        """``go`` in a worker thread; cancelling the awaiting task stops the robot.

        On cancellation the navigator's cancel event is set, the episode ends ``cancelled``
        (kept in :attr:`last_episode`) and the cancellation propagates to the caller.
        """
        work = asyncio.ensure_future(asyncio.to_thread(self.go, goal, start=start))
        try:
            return await asyncio.shield(work)
        except asyncio.CancelledError:
            # Keep asking until the worker ends: a run that was just starting clears the event
            # once. Waiting keeps the session consistent before the caller goes on.
            while not work.done():
                self.cancel()
                await asyncio.wait({work}, timeout=0.05)
            raise

    def cancel(self) -> None:
        """Ask the running episode to stop (cooperatively, within one executor step)."""
        self.navigator.cancel()

    @property
    def running(self) -> bool:
        """Whether an episode is running right now."""
        return self._running

    # ---- belief and map ----------------------------------------------------------------------

    @property
    def belief(self) -> dict[str, Any]:
        """The planner's belief as a JSON-safe dict."""
        return self.navigator.planner.belief.to_dict()

    def save_belief(self, path: str | Path) -> Path:
        """Write the belief to a JSON file (with the map's content hash); returns the path."""
        doc = {
            "format": BELIEF_FORMAT,
            "map_hash": self.map.content_hash,
            "map_source": self.map.source,
            "belief": self.belief,
        }
        out = Path(path)
        out.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        return out

    def load_belief(self, path: str | Path, *, check_map: bool = True) -> None:
        """Replace the belief with one saved by :meth:`save_belief`.

        Raises:
            UserError: The file is not a saved belief, or was saved on another map
                (``check_map=False`` skips that check; unknown ids still fail).
            MapError: The belief names a passage or area this map does not have.
        """
        from haltnav_agent.planning.belief import BeliefState

        src = Path(path)
        try:
            doc = json.loads(src.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise UserError(f"cannot read belief file {src}: {exc}") from None
        if not isinstance(doc, dict) or doc.get("format") != BELIEF_FORMAT:
            raise UserError(f"{src} is not a haltnav belief file (format {BELIEF_FORMAT!r})")
        if check_map and doc.get("map_hash") != self.map.content_hash:
            raise UserError(
                f"{src} was saved on another map ({doc.get('map_source')}); "
                "pass check_map=False to load it anyway"
            )
        state = BeliefState.from_dict(doc.get("belief"))
        self.navigator.planner.set_belief(state)

    def write_map(self, path: str | Path) -> Path:
        """Write the map as osmAG XML with the believed-closed passages marked closed."""
        from haltnav_agent.osmag.write import write_osm

        closed = {pid: b.reason for pid, b in self.navigator.planner.belief.closed.items()}
        write_osm(self.map, path, closed_passages=closed)
        return Path(path)

    # ---- episodes driven by the app's own model through tool calls ----------------------------

    def tools(self, *, session_tools: bool = True) -> tuple[Tool[Any], ...]:
        """The tools a remote model may call: session tools (optional) then navigation tools."""
        boxes: tuple[ToolBox[Any], ...] = (self.navigator.toolbox,)
        if session_tools:
            boxes = (self._session_tools, *boxes)
        return tuple(t for box in boxes for n in box.names if (t := box.get(n)) is not None)

    def tool_specs(self, *, session_tools: bool = True) -> tuple[ToolSpec, ...]:
        """The specs of :meth:`tools`, as offered to a model."""
        nav = self.navigator.toolbox.specs
        return (*self._session_tools.specs, *nav) if session_tools else nav

    @property
    def episode_open(self) -> bool:
        """Whether a tool-driven episode is open."""
        return self._driven is not None

    def start_episode(self, goal: str, start: str | None = None) -> StartOutput:
        """Open a tool-driven episode toward ``goal``; an open one ends ``cancelled``."""
        with self._busy:
            return self._start_episode(goal, start)

    def _start_episode(self, goal: str, start: str | None) -> StartOutput:
        if self._driven is not None:
            self._close_driven("cancelled", "superseded by a new episode")
        try:
            driven = self._open_driven(start)
            g = set_goal(driven.ctx, goal)
        except HaltnavError as exc:
            if self._driven is not None:
                self._close_driven("unresolved_goal", exc.message)
            return StartOutput(status="error", goal=goal, message=exc.message)
        area = driven.ctx.robot_area()
        return StartOutput(
            status="ok",
            goal=goal,
            goal_area=g.area_id,
            robot_area=area,
            pose=list(driven.ctx.pose.as_list()),
            message="episode started",
        )

    def navigate(self, goal: str, start: str | None = None) -> NavigateOutput:
        """Run a whole episode with the session's own dispatcher (the ``navigate`` tool)."""
        with self._busy:
            if self._driven is not None:
                self._close_driven("cancelled", "superseded by navigate")
            ep = self._run(goal, start)
        return NavigateOutput(
            status=ep.status,
            success=ep.success,
            goal=goal,
            message=ep.message,
            summary=ep.summary(),
        )

    def _run(self, goal: str, start: Pose | str | None) -> Episode:
        where = self._start(start) if start is not None else None
        self._running = True
        try:
            episode = self.navigator.run(goal, start=where)
        finally:
            self._running = False
        self.last_episode = episode
        return episode

    def execute(self, call: ToolCall) -> ToolResultMessage:
        """Answer one tool call from a remote model; never raises for a bad call.

        Session tools (``start_episode``, ``navigate``) run on the session; navigation tools run
        in the open tool-driven episode, which is opened at the robot's pose if none is (so
        ``get_route`` alone sets the goal). ``finish`` closes the episode into
        :attr:`last_episode`. Calls run one at a time, in arrival order.
        """
        with self._busy:
            if self._session_tools.get(call.name) is not None:
                return self._session_tools.execute(self, call)
            if self._driven is not None and self.navigator.cancel_event.is_set():
                self._close_driven("cancelled", "cancelled by the host application")
                return error_result(call, "the episode was cancelled; start a new one", "cancelled")
            if self._driven is None:
                try:
                    self._open_driven(None)
                except HaltnavError as exc:
                    return error_result(call, f"{exc.message}; call start_episode with a start")
            assert self._driven is not None
            answer = self._driven.execute(self.navigator.toolbox, call)
            if self._driven.finished:
                self._close_driven()
            return answer

    def end_episode(self, status: EpisodeStatus = "cancelled", message: str = "") -> Episode | None:
        """Close the open tool-driven episode (if any) with ``status``; returns it."""
        with self._busy:
            if self._driven is None:
                return None
            return self._close_driven(status, message or f"ended by the app ({status})")

    def _open_driven(self, start: str | None) -> DrivenEpisode:
        where = self._start(start) if start is not None else None
        ctx = self.navigator.open_context(start=where)
        self._driven = DrivenEpisode(ctx=ctx, start=ctx.pose)
        return self._driven

    def _close_driven(self, status: EpisodeStatus | None = None, message: str = "") -> Episode:
        assert self._driven is not None
        driven, self._driven = self._driven, None
        episode = driven.close(self.navigator, status, message)
        self.last_episode = episode
        return episode
