"""``NavSession``: the object an app keeps across turns (one robot, one map belief).

It wraps a :class:`~haltnav_agent.agent.navigator.Navigator` and adds what an embedding app
needs: sync and async runs with cancellation from the host, event callbacks for progress and
halts, the belief saved to and restored from JSON, the map written with its closed passages, and
episodes driven by the app's own model through tool calls (the MCP server, the OpenAI dispatcher
and the LangChain tools all execute their calls here).

Cancellation is per request: each run and each tool call has its own cancel event, so cancelling
one (a client's queued ``get_route``) never stops another (another client's ``navigate``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
import stat
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from haltnav_agent.agent.episode import Episode, EpisodeStatus
from haltnav_agent.agent.events import PROGRESS_EVENTS, Event, HaltRaised
from haltnav_agent.agent.navigator import Navigator, NavigatorConfig
from haltnav_agent.agent.toolkit import Tool, ToolBox
from haltnav_agent.agent.tools.goal import goal_from
from haltnav_agent.embed.driven import (
    DrivenEpisode,
    NavigateOutput,
    StartOutput,
    error_result,
    session_toolbox,
)
from haltnav_agent.errors import BeliefFileError, HaltnavError, MapError, UserError
from haltnav_agent.grounding import Place, ground
from haltnav_agent.messages import ToolCall, ToolResultMessage, ToolSpec
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.planning.constraints import RobotProfile, RouteConstraints, parse_profile
from haltnav_agent.planning.route_cost import ground_from_pose
from haltnav_agent.protocols import Backend, BeliefStore, LLMBackend, LocalPolicy, Monitor
from haltnav_agent.types import Pose

if TYPE_CHECKING:
    from haltnav_agent.agent.compose import SimSession
    from haltnav_agent.executor.sim.simulator import Simulator

__all__ = ["BELIEF_FORMAT", "MAX_BELIEF_BYTES", "PROGRESS_EVENTS", "NavSession"]

_log = logging.getLogger(__name__)

BELIEF_FORMAT = "haltnav-belief"
"""The ``format`` field of a saved belief file."""

MAX_BELIEF_BYTES = 16 * 2**20
"""The largest belief file :meth:`NavSession.load_belief` reads (about 150 000 updates)."""


class NavSession:
    """One robot on one map, kept by an app across turns.

    The belief (closed passages, blocked areas) and the robot's pose carry over from one episode
    to the next. Episodes run one at a time: a second ``go`` while one runs is refused.

    Args:
        navigator: The navigator to drive.
        simulator: The built-in simulator behind it, if any (to inject obstacles in demos).
        belief: A belief store shared with other robots: ``sqlite:PATH``, a ``postgresql://``
            URL or a :class:`~haltnav_agent.protocols.BeliefStore`; its entries are folded in
            now and every update is written to it.

    Raises:
        BeliefStoreError: The store cannot be opened.
    """

    def __init__(
        self,
        navigator: Navigator,
        *,
        simulator: Simulator | None = None,
        belief: str | Path | BeliefStore | None = None,
    ) -> None:
        self.navigator = navigator
        if belief is not None:
            from haltnav_agent.beliefstore import open_store

            store = open_store(belief) if isinstance(belief, str | Path) else belief
            navigator.planner.attach_store(store)
        self.simulator = simulator
        self.last_episode: Episode | None = None
        self._subscribers: list[Callable[[Event], None]] = []
        # Re-entrant: the navigate tool runs a whole episode from inside execute().
        self._busy = threading.RLock()
        self._running = False
        # The cancel event of the work running now (None when idle); cancel() sets it.
        self._state = threading.Lock()
        self._active: threading.Event | None = None
        # The event of the tool call being executed, for the navigate session tool.
        self._call_cancel: threading.Event | None = None
        # A tool-driven episode whose call was cancelled: the next call ends it "cancelled".
        self._driven_cancelled = False
        self._driven: DrivenEpisode | None = None
        self._session_tools = session_toolbox()
        navigator.subscribe(self._fan_out)

    # ---- construction ------------------------------------------------------------------------

    @classmethod
    def from_sim(
        cls, sim: SimSession, *, belief: str | Path | BeliefStore | None = None
    ) -> NavSession:
        """A session over a simulator session from ``build_sim_session``."""
        return cls(sim.navigator, simulator=sim.simulator, belief=belief)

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
        profile: RobotProfile | str = "default",
        belief: str | Path | BeliefStore | None = None,
        hide_objects: bool = False,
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
            profile: What the robot can pass (see :attr:`profile`).
            belief: A shared belief store (see the class).
            hide_objects: Keep the objects in the simulator but not in the navigator's map.
        """
        from haltnav_agent.agent.compose import build_sim_session

        sim = build_sim_session(
            map_ref, llm=llm, llm_options=llm_options, monitor=monitor, obstacles=obstacles,
            policy=policy, config=config, seed=seed, hide_objects=hide_objects,
        )  # fmt: skip
        session = cls.from_sim(sim, belief=belief)
        session.profile = profile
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
        belief: str | Path | BeliefStore | None = None,
    ) -> NavSession:
        """A session over any Backend (a robot bridge, another simulator)."""
        return cls(Navigator(map, backend, policy, llm, monitor, config=config), belief=belief)

    @property
    def map(self) -> OsmAGMap:
        """The map."""
        return self.navigator.map

    @property
    def profile(self) -> RobotProfile:
        """What the robot can pass (stairs, door width); every route of the session honours it."""
        return self.navigator.planner.profile

    @profile.setter
    def profile(self, value: RobotProfile | str) -> None:
        self.navigator.planner.profile = parse_profile(value) if isinstance(value, str) else value

    # ---- events ------------------------------------------------------------------------------

    def subscribe(self, fn: Callable[[Event], None]) -> Callable[[], None]:
        """Receive every event of later episodes; returns a function that unsubscribes."""
        self._subscribers.append(fn)
        return lambda: self._subscribers.remove(fn) if fn in self._subscribers else None

    def on_progress(self, fn: Callable[[Event], None]) -> Callable[[], None]:
        """Receive snippet, replan, map-update, room-search and episode-end events."""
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

    def _start(self, start: Pose | str) -> Pose | Place:
        if isinstance(start, Pose):
            return start
        return ground(self.map, start).require()

    def go(
        self,
        goal: str,
        *,
        start: Pose | str | None = None,
        cancel: threading.Event | None = None,
        via: Sequence[str] = (),
        avoid: Sequence[str] = (),
    ) -> Episode:
        """Navigate to ``goal`` with the session's dispatcher model; blocks until it ends.

        Args:
            goal: The goal in words the map knows.
            start: Where to place the robot first; by default it stays where it is.
            cancel: Set it (from any thread) to stop this episode; :meth:`cancel` works too.
            via: Places the routes pass, in order.
            avoid: Areas or area kinds (stairs, elevator, corridor) the routes never enter.

        Raises:
            UserError: Another episode is running or a tool-driven episode is open.
            ExecutorError: The robot was never placed and no ``start`` was given.
            UnknownArea, AmbiguousArea: A place to pass or an area to avoid is not in the map.
        """
        if not self._busy.acquire(blocking=False):
            raise UserError("an episode is already running in this session; cancel it first")
        try:
            if self._driven is not None:
                raise UserError(
                    "a tool-driven episode is open; finish it (or start_episode anew) first"
                )
            return self._run(goal, start, cancel, RouteConstraints.of(via, avoid))
        finally:
            self._busy.release()

    async def ago(self, goal: str, *, start: Pose | str | None = None) -> Episode:
        """``go`` in a worker thread; cancelling the awaiting task stops the robot.

        On cancellation this run's cancel event is set, the episode ends ``cancelled`` (kept in
        :attr:`last_episode`) and the cancellation propagates to the caller.
        """
        cancel = threading.Event()
        work = asyncio.ensure_future(asyncio.to_thread(self.go, goal, start=start, cancel=cancel))
        try:
            return await asyncio.shield(work)
        except asyncio.CancelledError:
            # The event is this run's own and never cleared, so setting it once is enough even
            # before the run starts; waiting keeps the session consistent for the caller.
            cancel.set()
            await asyncio.wait({work})
            raise

    def cancel(self) -> None:
        """Stop what the session is running now, cooperatively within one executor step.

        That is the episode of ``go``/``ago``/``navigate`` or the tool call in progress; an open
        tool-driven episode is ended ``cancelled`` at its next call. To stop one request among
        several, give it its own event instead (``go(cancel=...)``, ``execute(cancel=...)``).
        """
        with self._state:
            if self._active is not None:
                self._active.set()
            if self._driven is not None:
                self._driven_cancelled = True

    @contextlib.contextmanager
    def _working(self, cancel: threading.Event) -> Iterator[None]:
        with self._state:
            previous, self._active = self._active, cancel
        try:
            yield
        finally:
            with self._state:
                self._active = previous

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
        """Write the belief to a JSON file (with the map's content hash); returns the path.

        The file is strict JSON (no ``NaN``) and replaced whole: a failed write leaves the
        previous file as it was.

        Raises:
            BeliefFileError: The file cannot be written.
        """
        out = Path(path)
        doc = {
            "format": BELIEF_FORMAT,
            "map_hash": self.map.content_hash,
            "map_source": self.map.source,
            "belief": self.belief,
        }
        try:
            text = json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"
        except ValueError as exc:
            raise BeliefFileError(
                f"cannot save the belief to {out}: {exc}", path=str(out)
            ) from None
        tmp = out.with_name(f".{out.name}.{os.getpid()}-{threading.get_ident()}.tmp")
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, out)
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
            raise BeliefFileError(
                f"cannot save the belief to {out}: {exc.strerror or exc}; choose a writable file",
                path=str(out),
            ) from None
        return out

    def load_belief(self, path: str | Path, *, check_map: bool = True) -> None:
        """Replace the belief with one saved by :meth:`save_belief`.

        Every bad file raises the same error and leaves the session's belief as it was: one that
        cannot be read, is not a regular file, is over :data:`MAX_BELIEF_BYTES`, is not UTF-8 or
        not strict JSON (``NaN``, ``Infinity``, nesting past the parser's depth), is not a belief,
        has an update time that is not a finite number, or names a passage or area this map lacks.

        Raises:
            BeliefFileError: The file cannot be loaded; the message says why. It was saved on
                another map unless ``check_map=False`` (unknown ids still fail).
        """
        from haltnav_agent.planning.belief import BeliefState

        src = Path(path)
        doc = _read_json(src)
        if not isinstance(doc, dict) or doc.get("format") != BELIEF_FORMAT:
            raise BeliefFileError(
                f"{src} is not a haltnav belief file (format {BELIEF_FORMAT!r})", path=str(src)
            )
        if check_map and doc.get("map_hash") != self.map.content_hash:
            source = doc.get("map_source")
            where = f" ({source[:200]})" if isinstance(source, str) else ""
            raise BeliefFileError(
                f"{src} was saved on another map{where}; pass check_map=False to load it anyway",
                path=str(src),
            )
        try:
            state = BeliefState.from_dict(doc.get("belief"))
            self.navigator.planner.set_belief(state)
        except (UserError, MapError) as exc:
            raise BeliefFileError(
                f"cannot load belief file {src}: {exc.message}", path=str(src)
            ) from None

    def write_map(self, path: str | Path) -> Path:
        """Write the map as osmAG XML with every belief entry in ``haltnav:belief:`` tags.

        Loading the written map restores the belief (see :mod:`haltnav_agent.planning.belief_tags`).
        """
        from haltnav_agent.planning.belief_tags import write_belief_map

        write_belief_map(self.map, self.navigator.planner.belief, path)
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
        except HaltnavError as exc:
            return StartOutput(status="error", goal=goal, message=exc.message)
        ctx = driven.ctx
        ctx.instruction = goal
        p = ctx.pose
        g = ground_from_pose(ctx.planner, goal, (p.x, p.y, p.level))
        area = ctx.robot_area()
        if g.place is None:
            # The words stay with the episode: the model grounds them (find_places, set_goal)
            # or asks the user; nothing ends here.
            return StartOutput(
                status="no_goal",
                goal=goal,
                robot_area=area,
                pose=list(p.as_list()),
                message=f"episode started, goal not set: {g.message}",
            )
        committed = goal_from(ctx, g)
        return StartOutput(
            status="ok",
            goal=goal,
            goal_area=committed.area_id,
            robot_area=area,
            pose=list(p.as_list()),
            message="episode started",
        )

    def navigate(
        self,
        goal: str,
        start: str | None = None,
        *,
        via: Sequence[str] = (),
        avoid: Sequence[str] = (),
    ) -> NavigateOutput:
        """Run a whole episode with the session's own dispatcher (the ``navigate`` tool).

        Called through :meth:`execute`, the episode stops when that call's cancel event is set.
        ``via`` and ``avoid`` are as for :meth:`go`.
        """
        with self._busy:
            if self._driven is not None:
                self._close_driven("cancelled", "superseded by navigate")
            ep = self._run(goal, start, self._call_cancel, RouteConstraints.of(via, avoid))
        return NavigateOutput(
            status=ep.status,
            success=ep.success,
            goal=goal,
            message=ep.message,
            summary=ep.summary(),
        )

    def _run(
        self,
        goal: str,
        start: Pose | str | None,
        cancel: threading.Event | None,
        route: RouteConstraints | None = None,
    ) -> Episode:
        where = self._start(start) if start is not None else None
        event = cancel if cancel is not None else threading.Event()
        self._running = True
        try:
            with self._working(event):
                episode = self.navigator.run(goal, start=where, cancel=event, route=route)
        finally:
            self._running = False
        self.last_episode = episode
        return episode

    def execute(
        self, call: ToolCall, *, cancel: threading.Event | None = None
    ) -> ToolResultMessage:
        """Answer one tool call from a remote model; never raises for a bad call.

        Session tools (``start_episode``, ``navigate``) run on the session; navigation tools run
        in the open tool-driven episode, which is opened at the robot's pose if none is (so
        ``get_route`` alone sets the goal). ``finish`` closes the episode into
        :attr:`last_episode`. Calls run one at a time, in arrival order.

        Args:
            call: The tool call.
            cancel: This call's own cancel event. Set before the call runs, the call does
                nothing; set while ``navigate`` runs, that episode ends ``cancelled``; set while a
                snippet runs, the robot stops and the tool-driven episode ends ``cancelled`` at the
                next call. Other calls and episodes are not affected.
        """
        event = cancel if cancel is not None else threading.Event()
        with self._busy:
            if event.is_set():  # cancelled while it waited for an earlier call
                return error_result(call, "the call was cancelled before it ran", "cancelled")
            outer, self._call_cancel = self._call_cancel, event
            try:
                with self._working(event):
                    return self._execute(call, event)
            finally:
                self._call_cancel = outer

    def _execute(self, call: ToolCall, cancel: threading.Event) -> ToolResultMessage:
        if self._session_tools.get(call.name) is not None:
            return self._session_tools.execute(self, call)
        if self._driven is not None and self._driven_cancelled:
            self._close_driven("cancelled", "cancelled by the host application")
            return error_result(call, "the episode was cancelled; start a new one", "cancelled")
        if self._driven is None:
            try:
                self._open_driven(None)
            except HaltnavError as exc:
                return error_result(call, f"{exc.message}; call start_episode with a start")
        assert self._driven is not None
        self.navigator.watch_cancel(self._driven.ctx, cancel)
        answer = self._driven.execute(self.navigator.toolbox, call)
        if self._driven.finished:
            self._close_driven()
        elif cancel.is_set():
            self._driven_cancelled = True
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
        self._driven_cancelled = False
        return self._driven

    def _close_driven(self, status: EpisodeStatus | None = None, message: str = "") -> Episode:
        assert self._driven is not None
        driven, self._driven = self._driven, None
        self._driven_cancelled = False
        episode = driven.close(self.navigator, status, message)
        self.last_episode = episode
        return episode


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e999 parses as inf
        raise ValueError(f"{text[:40]} is out of the float range")
    return value


def _read_json(src: Path) -> Any:
    """A belief file's JSON: a bounded regular file, strict UTF-8, strict JSON."""

    def bad(why: str) -> BeliefFileError:
        return BeliefFileError(f"cannot read belief file {src}: {why}", path=str(src))

    try:
        # Checked before opening: opening a FIFO for reading waits for a writer.
        if not stat.S_ISREG(src.stat().st_mode):
            raise bad("not a regular file")
        with src.open("rb") as fh:
            raw = fh.read(MAX_BELIEF_BYTES + 1)
    except OSError as exc:
        raise bad(exc.strerror or str(exc)) from None
    if len(raw) > MAX_BELIEF_BYTES:
        raise bad(f"larger than {MAX_BELIEF_BYTES // 2**20} MiB")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise bad(f"not UTF-8 text (byte {exc.start})") from None
    try:
        return json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except RecursionError:
        raise bad("JSON nested too deeply") from None
    except ValueError as exc:  # also an integer past int()'s digit limit
        raise bad(str(exc)[:300]) from None
