"""``RouteFollowingLLM``: a deterministic, model-free dispatcher.

It produces the tool calls a good dispatcher would: ground the user's words (``find_places``,
then ``set_goal`` with the top candidate, which among equally good ones is the nearest), get a
route, dispatch the next snippet, and on a halt invalidate the passage (or the blocked stretch
inside an area) and replan. For an object the map does not place, ``find_places`` lists rooms
to search: it sets them all as candidates, routes into each in turn and searches it
(``dispatch_snippet(mode="search")``) until the object is found or no room is left. When no
place fits the words it finishes with ``success=false`` and a question for the user as the
message (the episode ends ``unresolved_goal``: the model's answer, not the loop's); it does not
guess. It reads only the messages it is sent, like a real model, so
it is the offline default and a reference for what a model should do.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Sequence
from typing import Any

from haltnav_agent.agent.loop import NO_GOAL_STATE
from haltnav_agent.agent.tools import (
    BeliefOutput,
    DispatchOutput,
    FindPlacesOutput,
    HaltRule,
    RouteOutput,
    SetGoalOutput,
    SubgraphOutput,
    make_toolbox,
)
from haltnav_agent.agent.tools.find_places import QUERY_CHARS
from haltnav_agent.agent.tools.get_route import MAX_VIA
from haltnav_agent.grounding import ground
from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    LLMSettings,
    Message,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
    Usage,
    UserMessage,
)
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.planning.constraints import area_kind

__all__ = ["RouteFollowingLLM", "kinds_to_avoid", "rooms_to_pass"]

# Reads the typed results of the navigation tools (and rebuilds them from ``data`` for a
# transcript loaded from JSON).
_BOX = make_toolbox()

_GOAL = re.compile(r"^GOAL:\s*(.+)$", re.MULTILINE)
_GOAL_SET = re.compile(r"^Goal set:\s*(.+)$", re.MULTILINE)
# The finish message is capped at 400 characters: the words and the grounder's message go in
# part.
_WORDS_CHARS = 80
_QUESTION_CHARS = 200


def _estimate_tokens(text: str) -> int:
    # About four characters per token for English and ids; the dispatcher needs no tokenizer.
    return max(1, len(text) // 4)


class RouteFollowingLLM:
    """Follows the planner's route, snippet by snippet, and answers halts by the halt rule.

    Args:
        map: Used for better phrasing of instructions (doors, openings, stairs); optional.
        collision_retries: How often a snippet halted by collisions is retried before the
            passage is invalidated.
        mid_area_m: A visual halt whose obstacle stands this much closer than the target
            passage blocks the stretch inside the area (passage pair) rather than the passage.
        invalidate_after_failures: Also invalidate a passage after this many snippets toward
            it ended stopped, budget-exhausted or failed without a halt. ``None`` (default)
            trusts only the monitor's evidence and retries: an executor that stops is not a
            judgement that the way is blocked.
    """

    def __init__(
        self,
        map: OsmAGMap | None = None,
        *,
        collision_retries: int = 1,
        mid_area_m: float = 2.5,
        invalidate_after_failures: int | None = None,
    ) -> None:
        self.map = map
        self.rule = HaltRule(collision_retries=collision_retries, mid_area_m=mid_area_m)
        self.invalidate_after_failures = invalidate_after_failures
        self._ids = itertools.count(1)

    # ---- LLMBackend ----------------------------------------------------------------------------

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """Choose the next tool call from the conversation so far."""
        del settings
        names = {t.name for t in tools}
        name, args = self._decide(list(messages))
        if name not in names:
            name, args = "finish", {"success": False, "message": f"tool {name} is not offered"}
        call = ToolCall(
            id=f"call_{next(self._ids)}",
            name=name,
            arguments=args,
            raw_arguments=json.dumps(args),
        )
        prompt = sum(_estimate_tokens(_text(m)) for m in messages)
        return LLMResponse(
            message=AssistantMessage(tool_calls=(call,)),
            usage=Usage(
                prompt_tokens=prompt,
                completion_tokens=_estimate_tokens(name + call.raw_arguments),
            ),
            finish_reason="tool_calls",
            model="route-following",
        )

    # ---- policy --------------------------------------------------------------------------------

    def _decide(self, messages: list[Message]) -> tuple[str, dict[str, Any]]:
        goal = _goal(messages)
        has_goal = _goal_is_set(messages)
        nxt = self._next(has_goal, goal, messages)
        results = [m for m in messages if isinstance(m, ToolResultMessage)]
        calls = {c.id: c for m in messages if isinstance(m, AssistantMessage) for c in m.tool_calls}
        if not results:
            if has_goal is False:
                return "find_places", {"query": _query(goal), "k": 5}
            return "query_osmag_subgraph", {"center": "robot", "hops": 2}
        last = results[-1]
        if last.is_error:
            streak = 0
            for r in reversed(results):
                if not r.is_error:
                    break
                streak += 1
            if streak >= 2:
                return "finish", {"success": False, "message": f"giving up: {last.content[:300]}"}
            return nxt
        out = _BOX.output_of(last)
        if isinstance(out, FindPlacesOutput):
            return _choose(out)
        if isinstance(out, SetGoalOutput | SubgraphOutput):
            return nxt
        if isinstance(out, RouteOutput):
            if out.status == "unmet" and _only_via(out) and nxt[1].get("via"):
                # Rooms read from the instruction are a wish: drop them rather than fail.
                return "get_route", {**nxt[1], "via": []}
            return self._follow(out)
        if isinstance(out, BeliefOutput):
            return self.rule.then, {}
        if isinstance(out, DispatchOutput):
            call = calls.get(last.tool_call_id)
            if out.search == "not_found" and not out.next_candidate and out.rooms_left:
                # The listed rooms are done, more are left: list them.
                return "find_places", {"query": _query(goal), "k": 5}
            return self._after_dispatch(out, call, results, calls, nxt)
        return nxt

    def _next(
        self, has_goal: bool | None, goal: str, messages: list[Message]
    ) -> tuple[str, dict[str, Any]]:
        """The default next call, a route carrying the instruction's route constraints.

        Rooms are read from the instruction only with a map to ground them in; once a call
        has dropped them (``via=[]``, after no route could pass them), they stay dropped.
        """
        name, args = _next_for(has_goal, goal)
        if name != "get_route":
            return name, args
        dropped = any(
            c.name == "get_route" and (c.arguments or {}).get("via") == []
            for m in messages
            if isinstance(m, AssistantMessage)
            for c in m.tool_calls
        )
        via = rooms_to_pass(self.map, goal) if self.map is not None and not dropped else []
        if via:
            args["via"] = spread(via, MAX_VIA)
        avoid = kinds_to_avoid(goal)
        if avoid:
            args["avoid"] = avoid
        return name, args

    def _follow(self, route: RouteOutput) -> tuple[str, dict[str, Any]]:
        if route.status != "ok":
            why = route.message[:300]
            return "finish", {"success": False, "message": f"no route: {why}"}
        names = route.area_names
        if route.search_object and not route.next_passage:
            room = (names[0] if names else "room").replace("_", " ")
            sought = route.search_object
            return "dispatch_snippet", {
                "instruction": f"Search the {room} for the {sought} and stop beside it.",
                "goal": "goal",
                "mode": "search",
                "object": sought,
            }
        if route.next_passage:
            return "dispatch_snippet", {
                "instruction": self._phrase(route),
                "target_passage": route.next_passage,
            }
        here = (names[0] if names else "room").replace("_", " ")
        obj = route.goal_object
        text = (
            f"Go to the {obj} in the {here} and stop there."
            if obj
            else (f"Go into the middle of the {here} and stop there.")
        )
        return "dispatch_snippet", {"instruction": text, "goal": "goal"}

    def _after_dispatch(
        self,
        out: DispatchOutput,
        call: ToolCall | None,
        results: list[ToolResultMessage],
        calls: dict[str, ToolCall],
        nxt: tuple[str, dict[str, Any]],
    ) -> tuple[str, dict[str, Any]]:
        args = (call.arguments or {}) if call else {}
        passage = out.passage or args.get("target_passage")
        if out.search == "found":
            where = out.area_name or "the room"
            msg = f"found the {out.object} in {where}, {out.distance_m} m away"
            return "finish", {"success": True, "message": msg}
        if out.search == "not_found":
            if out.next_candidate:
                return nxt
            msg = f"searched every candidate room without finding the {out.object}"
            return "finish", {"success": False, "message": msg}
        if out.status == "arrived" and out.at_goal and args.get("goal") is not None:
            where = out.area_name or "the goal"
            return "finish", {"success": True, "message": f"arrived in {where}"}
        if out.status == "arrived":
            return nxt
        tries = _attempts(results, calls, passage, args.get("goal"))
        if out.status == "halted":
            answer = self.rule.answer(
                out,
                passage,
                tries=tries,
                entry=_entry_passage(results, calls),
                # Halted again at a passage whose stretch was already blocked: the robot is
                # past that stretch (routes start at the robot), so the passage is blocked.
                pair_blocked=any(
                    c.name == "block_passage_pair"
                    and (c.arguments or {}).get("to_passage") == passage
                    for c in calls.values()
                ),
                can_retry=call is not None,
            )
            if answer is not None:
                return answer.tool, dict(args) if answer.arguments is None else answer.arguments
        limit = self.invalidate_after_failures
        if passage and limit is not None and tries >= limit:
            reason = out.reason or f"snippet {out.status} {tries} times"
            return "invalidate_passage", {"passage_id": passage, "reason": str(reason)[:200]}
        if passage is None and tries > self.rule.collision_retries:
            msg = f"could not reach the goal: {out.status}"
            return "finish", {"success": False, "message": msg}
        return nxt

    def _phrase(self, route: RouteOutput) -> str:
        names = route.area_names
        if self.map is not None and route.areas and route.passages:
            from haltnav_agent.agent.prompts import phrase_snippet

            try:
                p = self.map.passage(route.passages[0])
                return phrase_snippet(self.map, route.areas[0], p, target=route.goal_object)
            except Exception:  # phrasing is cosmetic; never let it stop the episode
                pass
        src = names[0] if names else "area"
        dst = names[1] if len(names) > 1 else "next area"
        return f"Leave the {src} through the door into the {dst}."


def _text(m: Message) -> str:
    if isinstance(m, AssistantMessage):
        return (m.content or "") + "".join(c.name + c.raw_arguments for c in m.tool_calls)
    return m.content


def _next_for(has_goal: bool | None, words: str) -> tuple[str, dict[str, Any]]:
    """The default next call: a route to the goal set, or the search that sets it.

    Where the prompt does not say (``None``: a prompts folder without the goal line), the route
    names the words, and ``get_route`` grounds them.
    """
    if has_goal is None:
        return "get_route", {"goal": words}
    if has_goal:
        return "get_route", {"goal": "goal"}
    return "find_places", {"query": _query(words), "k": 5}


def _query(words: str) -> str:
    """The words for find_places; a long route description keeps its end, where the goal is."""
    if len(words) <= QUERY_CHARS:
        return words
    tail = words[-QUERY_CHARS:]
    cut = tail.find(" ")
    return tail[cut + 1 :] if 0 <= cut < len(tail) - 1 else tail


def _choose(found: FindPlacesOutput) -> tuple[str, dict[str, Any]]:
    """Take the top candidate (the tool ranks ties nearest first); with none, ask back."""
    if found.candidates and found.search_object:
        return "set_goal", {"candidates": [c.ref for c in found.candidates]}
    if found.candidates:
        return "set_goal", {"place": found.candidates[0].ref}
    words = found.query if len(found.query) <= _WORDS_CHARS else found.query[:_WORDS_CHARS] + "..."
    why = found.message.replace(found.query, words)[:_QUESTION_CHARS]
    question = f"I could not find {words!r} on this map ({why}). Where should I go?"
    return "finish", {"success": False, "message": question}


def _goal_is_set(messages: list[Message]) -> bool | None:
    """Whether the latest task message says a goal is set (it is rendered fresh each turn).

    ``None`` when no task message has the line.
    """
    for m in reversed(messages):
        if isinstance(m, UserMessage):
            hit = _GOAL_SET.search(m.content)
            if hit:
                return not hit.group(1).strip().startswith(NO_GOAL_STATE.split("(")[0].strip())
    return None


def _goal(messages: list[Message]) -> str:
    for m in messages:
        if isinstance(m, UserMessage):
            hit = _GOAL.search(m.content)
            if hit:
                return hit.group(1).strip()
    return "goal"


def _attempts(
    results: list[ToolResultMessage],
    calls: dict[str, ToolCall],
    passage: str | None,
    goal_arg: object,
) -> int:
    """How many dispatches toward the same target failed in a row, counting back."""
    n = 0
    for r in reversed(results):
        out = _BOX.output_of(r)
        if isinstance(out, BeliefOutput):
            break  # the belief changed: earlier tries do not count
        if r.name != "dispatch_snippet":
            continue
        c = calls.get(r.tool_call_id)
        a = (c.arguments or {}) if c else {}
        same = a.get("target_passage") == passage if passage else a.get("goal") == goal_arg
        if not same or (isinstance(out, DispatchOutput) and out.status == "arrived"):
            break
        n += 1
    return n


def _entry_passage(results: list[ToolResultMessage], calls: dict[str, ToolCall]) -> str | None:
    """The passage the robot last arrived through (where the current area was entered)."""
    for r in reversed(results):
        out = _BOX.output_of(r)
        if isinstance(out, DispatchOutput) and out.status == "arrived":
            c = calls.get(r.tool_call_id)
            return ((c.arguments or {}) if c else {}).get("target_passage")
    return None


# "go past the A, the B and the C to ...", "through the A", "via the A": a list of rooms.
_PASS = re.compile(
    r"\b(?:past|through|via|by way of|passing)\s+(?P<rooms>.+?)"
    r"(?=\s+(?:to|into|towards?|and stop|and then|then)\b|[.;:!?]|$)",
    re.IGNORECASE,
)
# "... through the door into the A, then ...": the room each door leads into.
_INTO = re.compile(
    r"\b(?:door|doorway|opening|passage|entrance|arch(?:way)?)\s+(?:in)?to\s+(?P<rooms>.+?)"
    r"(?=,|\s+and\b|\s+then\b|[.;:!?]|$)",
    re.IGNORECASE,
)
# What "through" goes through when it is not a room: "through the door into the A".
_DOOR_WORDS = re.compile(
    r"^(?:the\s+|a\s+|an\s+)?(?:door|doorway|opening|passage|entrance|arch(?:way)?)s?$",
    re.IGNORECASE,
)
_SPLIT = re.compile(r"\s*,\s*(?:and\s+)?|\s+and\s+", re.IGNORECASE)


def rooms_to_pass(m: OsmAGMap, instruction: str) -> list[str]:
    """Area ids of the rooms an instruction names to pass, in the order it names them.

    Each phrase after "past", "through", "via" (split at commas and "and") or after "the door
    into" is grounded; only phrases that ground to one area count, so "through the door" or
    "past the window" add nothing.
    """
    hits: list[tuple[int, str]] = []
    for rx in (_PASS, _INTO):
        for mt in rx.finditer(instruction):
            start = mt.start("rooms")
            for part in _SPLIT.split(mt.group("rooms")):
                if part.strip() and not _DOOR_WORDS.match(part.strip()):
                    hits.append((start, part.strip()))
                start += len(part) + 1
    out: list[str] = []
    for _, phrase in sorted(hits):
        g = ground(m, phrase)
        if g.status != "resolved" or g.place is None or g.place.kind != "area":
            continue
        aid = g.place.area_id
        if not out or out[-1] != aid:
            out.append(aid)
    return out


def spread(items: Sequence[str], k: int) -> list[str]:
    """At most ``k`` of ``items``, evenly spaced and in order, the first and the last kept.

    A route description can name more rooms than ``get_route`` takes (a 250 m trip over two
    floors names 16); pinning the route at evenly spaced ones keeps it on the described way.
    """
    n = len(items)
    if n <= k:
        return list(items)
    if k <= 1:
        return list(items[-1:]) if k == 1 else []
    picks = sorted({round(i * (n - 1) / (k - 1)) for i in range(k)})
    return [items[i] for i in picks]


# "avoid the stairs", "without the lift", "not by the elevator"; "take the lift" avoids stairs.
_AVOID = re.compile(
    r"\b(?:avoid(?:ing)?|without(?:\s+(?:using|taking))?|no|not\s+(?:using|taking|by)|"
    r"don'?t\s+(?:use|take))\s+(?:the\s+|any\s+)?(?P<what>[a-z]+)",
    re.IGNORECASE,
)
_TAKE = re.compile(
    r"(?<!not )(?<!n't )(?<!nt )\b(?:take|use|by)\s+(?:the\s+)?(?P<what>lift|elevator)\b",
    re.IGNORECASE,
)


def kinds_to_avoid(instruction: str) -> list[str]:
    """Area kinds an instruction rules out ("avoid the stairs", "take the lift": stairs)."""
    out = [k for mt in _AVOID.finditer(instruction) if (k := area_kind(mt.group("what")))]
    if _TAKE.search(instruction):
        out.append("stairs")
    return list(dict.fromkeys(out))


def _only_via(out: RouteOutput) -> bool:
    """True when every constraint a route could not meet is a place to pass."""
    return bool(out.unmet) and all(
        u.constraint.startswith("via ") for u in out.unmet if u.relaxable
    )
