"""``haltnav chat``: a person types goals in plain words; the robot asks back or goes there.

The session keeps one robot and one map belief across turns, so a door found closed on one trip
is avoided on the next. Each turn returns the lines to show; the CLI only reads and prints. Any
line gets an answer: a choice is read as ASCII digits only (``²`` is not a choice, and a number
of thousands of digits is out of range, not an ``int()`` error), and a failure of the map, the
planner or the robot is told to the person instead of ending the chat.
"""

from __future__ import annotations

import io
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TextIO

from haltnav_agent.agent.compose import SimSession
from haltnav_agent.agent.report import LiveReporter
from haltnav_agent.errors import HaltnavError
from haltnav_agent.grounding import Candidate, Grounding, ground, ground_area
from haltnav_agent.osmag.text import area_kind
from haltnav_agent.planning.route_cost import ground_from_pose

if TYPE_CHECKING:
    from haltnav_agent.agent.runner import Switch

__all__ = ["ChatSession", "ChatTurn", "open_chat", "tolerant_input"]

_QUIT = {"quit", "exit", "bye", "q", ":q"}
_WHERE = re.compile(r"\b(where am i|where are (you|we)|current (room|location|position))\b")
_LIST = re.compile(r"\b(which|what|list)\b.*\b(rooms|areas|places)\b|^(rooms|areas|map)$")
_WHATS = re.compile(r"\bwhat('s| is) in (the )?(?P<area>.+?)\??$")
_BACK = re.compile(r"^(go )?back\b|\bwhere (i|we) came from\b")
# ASCII digits: str.isdigit() also accepts '²' and other digits int() refuses.
_CHOICE = re.compile(r"[0-9]+")
# No list of choices is this long; longer digit strings are out of range without int().
_CHOICE_DIGITS = 6


@dataclass(frozen=True)
class ChatTurn:
    """The reply to one line: what to print, and whether the chat ends."""

    lines: tuple[str, ...]
    done: bool = False


@dataclass
class ChatSession:
    """A conversation with one robot on one map.

    Attributes:
        session: The simulator session (map, planner, navigator).
        echo: Receives live progress lines while the robot drives.
    """

    session: SimSession
    echo: Callable[[str], None] = print
    _pending: Grounding | None = field(default=None, init=False)
    _previous_area: str | None = field(default=None, init=False)
    _subscribed: bool = field(default=False, init=False)

    def greeting(self) -> ChatTurn:
        """The first lines of the chat."""
        m = self.session.map
        rooms = [a.label for a in m.leaf_areas() if area_kind(a) == "room"]
        here = self._here()
        return ChatTurn((
            f"HaltNav chat on a map with {len(rooms)} rooms. The robot is in {here}.",
            "Tell me where to go (e.g. 'take me to the kitchen', 'go to the fridge'),"
            " or ask 'where am I', 'which rooms are there', 'what is in the kitchen'."
            " Type 'quit' to leave.",
        ))  # fmt: skip

    def _here(self) -> str:
        nav = self.session.navigator
        if nav.observation is None:
            return "an unknown place"
        p = nav.observation.pose
        a = self.session.map.area_at(p.x, p.y, p.level)
        return a.label if a else f"({p.x:.1f}, {p.y:.1f})"

    def handle(self, line: str) -> ChatTurn:
        """Answer one line typed by the person; every line gets an answer."""
        try:
            return self._answer(line)
        except HaltnavError as exc:
            self._pending = None
            return ChatTurn((f"Sorry, that did not work: {exc.message}",))

    def _answer(self, line: str) -> ChatTurn:
        text = line.strip()
        low = text.casefold()
        if not text:
            return ChatTurn(("Say where the robot should go, or 'quit'.",))
        if low in _QUIT:
            return ChatTurn(("Bye.",), done=True)
        if self._pending is not None:
            if _CHOICE.fullmatch(text):
                return self._choose(self._pending, text)
            picked = self._pick(self._pending, text)
            if picked is not None:
                return self._go(self._pending.picked(picked))
        if _WHERE.search(low):
            return ChatTurn((f"The robot is in {self._here()}.",))
        if _LIST.search(low):
            m = self.session.map
            names = sorted(a.label for a in m.leaf_areas() if area_kind(a) != "structure")
            return ChatTurn((f"Places on this map: {', '.join(names)}.",))
        whats = _WHATS.search(low)
        if whats:
            return self._contents(whats.group("area"))
        if _BACK.search(low):
            if self._previous_area is None:
                return ChatTurn(("We have not been anywhere yet.",))
            return self._go(ground_area(self.session.map, self._previous_area))
        res = self._ground(text)
        if self._pending is not None and res.status == "unknown":
            # An answer to the question that names nothing: ask again rather than drive off.
            return ChatTurn(
                (f"Pick a number from 1 to {len(self._pending.top)}, or name the place.",)
            )
        if res.status == "ambiguous" and self._choice_matters(res):
            self._pending = res
            opts = [
                f"{i}. {c.place.name} (level {c.place.level})" for i, c in enumerate(res.top, 1)
            ]
            return ChatTurn((f"Which one do you mean? {res.message}", *opts))
        # The words go to the dispatcher as typed: it grounds them (and may ask back itself).
        return self._go(text)

    def _ground(self, text: str) -> Grounding:
        """The grounding the chat asks back about, with route costs from the robot."""
        obs = self.session.navigator.observation
        if obs is None:
            return ground(self.session.map, text)
        p = obs.pose
        return ground_from_pose(self.session.planner, text, (p.x, p.y, p.level))

    @staticmethod
    def _choice_matters(res: Grounding) -> bool:
        """Ask back only between different places; one object several rooms hold is not asked.

        The dispatcher takes the nearest holder of an object (``find_places`` ranks ties by
        route cost).
        """
        return res.any_holder() is None

    def _choose(self, pending: Grounding, digits: str) -> ChatTurn:
        options = pending.top
        n = len(options)
        number = digits.lstrip("0")
        if len(number) <= _CHOICE_DIGITS and 1 <= int(number or "0") <= n:
            return self._go(pending.picked(options[int(number) - 1]))
        return ChatTurn((f"Pick a number from 1 to {n}, or name the place.",))

    def _pick(self, pending: Grounding, text: str) -> Candidate | None:
        low = text.casefold().replace("_", " ")
        hits = [c for c in pending.top if c.place.name.casefold().replace("_", " ") in low]
        return hits[0] if len(hits) == 1 else None

    def _contents(self, area_text: str) -> ChatTurn:
        res = ground(self.session.map, area_text)
        if res.place is None:
            return ChatTurn((f"I do not know {area_text!r}: {res.message}.",))
        a = self.session.map.areas[res.place.area_id]
        objs = ", ".join(a.objects) or "nothing I know of"
        return ChatTurn((f"In {a.label}: {objs}.",))

    def _go(self, goal: str | Grounding) -> ChatTurn:
        """Drive to the person's words (the dispatcher grounds them) or to a place they chose.

        The episode carries the words either way; the reply names the goal the dispatcher set,
        with its object ("the coffee machine in the kitchenette").
        """
        self._pending = None
        nav = self.session.navigator
        m = self.session.map
        if not self._subscribed:
            nav.subscribe(LiveReporter(m, self.echo, progress_every=50))
            self._subscribed = True
        before = self._here_id()
        words = goal if isinstance(goal, str) else goal.query
        self.echo(f"Going to {words!r} ...")
        ep = nav.run(goal)
        if before is not None and ep.goal_area is not None:
            self._previous_area = before
        label = _goal_label(ep.goal_name, ep.goal_object) or words
        if ep.success:
            lines = [f"Arrived at {label} after {ep.steps} steps ({ep.path_length_m:.1f} m)."]
            if ep.invalidated:
                lines.append(
                    f"On the way I found {len(ep.invalidated)} blocked passage(s) "
                    f"({', '.join(ep.invalidated)}) and took a detour."
                )
            return ChatTurn(tuple(lines))
        if ep.status == "unresolved_goal":
            return ChatTurn((ep.message or f"I could not find {words!r} on this map.",))
        return ChatTurn((f"I could not get to {label}: {ep.status} - {ep.message}",))

    def _here_id(self) -> str | None:
        obs = self.session.navigator.observation
        if obs is None:
            return None
        a = self.session.map.area_at(obs.pose.x, obs.pose.y, obs.pose.level)
        return a.id if a else None


def _goal_label(name: str | None, obj: str | None) -> str | None:
    if name is None:
        return None
    return f"the {obj} in {name}" if obj else name


def open_chat(
    map_ref: str,
    *,
    start: str | None = None,
    llm: str = "route",
    model: str | None = None,
    base_url: str | None = None,
    obstacles: tuple[str, ...] = (),
    monitor: str = "full",
    echo: Callable[[str], None] = print,
    guided: Switch = "auto",
    enums: Switch = "auto",
    timeout_s: float | None = None,
    max_tokens: int | None = None,
    scorer: str | None = None,
    scorer_options: Mapping[str, Any] | None = None,
    belief: str | None = None,
    belief_policy: str | None = None,
    hide_objects: bool = False,
    detector: str = "sim",
    detector_options: Mapping[str, Any] | None = None,
) -> ChatSession:
    """A chat over a simulator session, with the robot placed at ``start`` (or the first room).

    ``guided``, ``enums``, ``timeout_s`` and ``max_tokens`` choose the dispatcher as in
    :func:`~haltnav_agent.agent.runner.make_dispatcher`; ``scorer`` (a registry name, with
    ``scorer_options``) is the full monitor's visual scorer; ``belief`` a shared belief store
    and ``belief_policy`` its TOML policy; ``hide_objects`` keeps the objects in the simulator
    but not in the dispatcher's map; ``detector`` (a registry name, with ``detector_options``)
    looks for objects in room searches.
    """
    from haltnav_agent.agent.compose import build_sim_session
    from haltnav_agent.agent.runner import make_dispatcher, resolve_start

    d = make_dispatcher(
        llm, model=model, base_url=base_url, guided=guided, enums=enums, timeout_s=timeout_s,
        max_tokens=max_tokens,
    )  # fmt: skip
    session = build_sim_session(
        map_ref, llm=d.llm, llm_options=d.options, monitor=monitor, obstacles=obstacles,
        config=d.config, scorer=scorer, scorer_options=scorer_options, belief=belief,
        belief_policy=belief_policy, hide_objects=hide_objects, detector=detector,
        detector_options=detector_options,
    )  # fmt: skip
    m = session.map
    if start is None:
        rooms = [a for a in m.leaf_areas() if area_kind(a) == "room" and m.passages_of(a.id)]
        start = rooms[0].id if rooms else m.leaf_ids[0]
    session.navigator.start_at(resolve_start(m, start))
    return ChatSession(session, echo)


def tolerant_input(stream: TextIO | None = None) -> None:
    """Make a text input stream (default ``sys.stdin``) replace bytes it cannot decode.

    Under a strict decoder (``PYTHONIOENCODING=utf-8``, most non-C locales) one bad byte typed
    or piped in would raise ``UnicodeDecodeError`` out of the read instead of getting an answer.
    """
    target = sys.stdin if stream is None else stream
    if isinstance(target, io.TextIOWrapper):
        target.reconfigure(errors="replace")
