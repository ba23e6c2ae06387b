"""``RouteFollowingLLM``: a deterministic, model-free dispatcher.

It produces the tool calls a good dispatcher would: look at the neighbourhood, get a route,
dispatch the next snippet, and on a halt invalidate the passage (or the blocked stretch inside an
area) and replan. It reads only the messages it is sent, like a real model, so it is the offline
default and a reference for what a model should do.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Sequence
from typing import Any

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

__all__ = ["RouteFollowingLLM"]

_GOAL = re.compile(r"^GOAL:\s*(.+)$", re.MULTILINE)


def _estimate_tokens(text: str) -> int:
    # About four characters per token for English and ids; the dispatcher needs no tokenizer.
    return max(1, len(text) // 4)


class RouteFollowingLLM:
    """Follows the planner's route, snippet by snippet, and reacts to halts.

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
        self.collision_retries = collision_retries
        self.mid_area_m = mid_area_m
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
        results = [m for m in messages if isinstance(m, ToolResultMessage)]
        calls = {c.id: c for m in messages if isinstance(m, AssistantMessage) for c in m.tool_calls}
        if not results:
            return "query_osmag_subgraph", {"center": "robot", "hops": 2}
        last = results[-1]
        data = last.data or {}
        if last.is_error:
            streak = 0
            for r in reversed(results):
                if not r.is_error:
                    break
                streak += 1
            if streak >= 2:
                return "finish", {"success": False, "message": f"giving up: {last.content[:300]}"}
            return "get_route", {"goal": goal}
        if last.name == "query_osmag_subgraph":
            return "get_route", {"goal": goal}
        if last.name in ("get_route", "replan"):
            return self._follow(data, goal)
        if last.name in ("invalidate_passage", "block_area", "block_passage_pair"):
            return "replan", {}
        if last.name == "dispatch_snippet":
            call = calls.get(last.tool_call_id)
            return self._after_dispatch(data, call, results, calls, goal)
        return "get_route", {"goal": goal}

    def _follow(self, route: dict[str, Any], goal: str) -> tuple[str, dict[str, Any]]:
        if route.get("status") != "ok":
            why = str(route.get("message", ""))[:300]
            return "finish", {"success": False, "message": f"no route: {why}"}
        names = route.get("area_names") or []
        nxt = route.get("next_passage")
        if nxt:
            return "dispatch_snippet", {
                "instruction": self._phrase(route, names),
                "target_passage": nxt,
            }
        here = (names[0] if names else "room").replace("_", " ")
        obj = route.get("goal_object")
        text = (
            f"Go to the {obj} in the {here} and stop there."
            if obj
            else (f"Go into the middle of the {here} and stop there.")
        )
        return "dispatch_snippet", {"instruction": text, "goal": "goal"}

    def _after_dispatch(
        self,
        data: dict[str, Any],
        call: ToolCall | None,
        results: list[ToolResultMessage],
        calls: dict[str, ToolCall],
        goal: str,
    ) -> tuple[str, dict[str, Any]]:
        status = data.get("status")
        args = (call.arguments or {}) if call else {}
        passage = data.get("passage") or args.get("target_passage")
        if status == "arrived" and data.get("at_goal") and args.get("goal") is not None:
            where = data.get("area_name") or "the goal"
            return "finish", {"success": True, "message": f"arrived in {where}"}
        if status == "arrived":
            return "get_route", {"goal": goal}
        if status == "halted" and data.get("halt_kind") == "visual" and passage:
            return self._invalidate(data, passage, results, calls)
        tries = _attempts(results, calls, passage, args.get("goal"))
        if status == "halted" and call is not None:
            # A collision halt is weak evidence: retry, then treat the passage as blocked.
            if tries <= self.collision_retries:
                return "dispatch_snippet", dict(args)
            if passage:
                reason = data.get("reason") or "repeated collisions"
                return "invalidate_passage", {"passage_id": passage, "reason": str(reason)[:200]}
        limit = self.invalidate_after_failures
        if passage and limit is not None and tries >= limit:
            reason = data.get("reason") or f"snippet {status} {tries} times"
            return "invalidate_passage", {"passage_id": passage, "reason": str(reason)[:200]}
        if passage is None and tries > self.collision_retries:
            msg = f"could not reach the goal: {status}"
            return "finish", {"success": False, "message": msg}
        return "get_route", {"goal": goal}

    def _invalidate(
        self,
        data: dict[str, Any],
        passage: str,
        results: list[ToolResultMessage],
        calls: dict[str, ToolCall],
    ) -> tuple[str, dict[str, Any]]:
        reason = str(data.get("reason") or "blocked")[:200]
        ev = data.get("evidence") or {}
        obstacle = ev.get("nearest_obstacle_m")
        door = ev.get("passage_distance_m")
        entry = _entry_passage(results, calls)
        area = data.get("area")
        mid_area = (
            isinstance(obstacle, int | float)
            and isinstance(door, int | float)
            and door - obstacle >= self.mid_area_m
        )
        # Halted again at a passage whose stretch was already blocked: the robot is past that
        # stretch (routes start at the robot), so it is the passage itself that is blocked.
        already = any(
            c.name == "block_passage_pair" and (c.arguments or {}).get("to_passage") == passage
            for c in calls.values()
        )
        if mid_area and entry and area and entry != passage and not already:
            return "block_passage_pair", {
                "area_id": area,
                "from_passage": entry,
                "to_passage": passage,
                "reason": reason,
            }
        return "invalidate_passage", {"passage_id": passage, "reason": reason}

    def _phrase(self, route: dict[str, Any], names: list[str]) -> str:
        if self.map is not None and route.get("areas") and route.get("passages"):
            from haltnav_agent.agent.prompts import phrase_snippet

            try:
                p = self.map.passage(route["passages"][0])
                return phrase_snippet(self.map, route["areas"][0], p)
            except Exception:  # phrasing is cosmetic; never let it stop the episode
                pass
        src = names[0] if names else "area"
        dst = names[1] if len(names) > 1 else "next area"
        return f"Leave the {src} through the door into the {dst}."


def _text(m: Message) -> str:
    if isinstance(m, AssistantMessage):
        return (m.content or "") + "".join(c.name + c.raw_arguments for c in m.tool_calls)
    return m.content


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
        if r.name != "dispatch_snippet":
            if r.name in ("invalidate_passage", "block_passage_pair", "replan"):
                break
            continue
        c = calls.get(r.tool_call_id)
        a = (c.arguments or {}) if c else {}
        same = a.get("target_passage") == passage if passage else a.get("goal") == goal_arg
        status = (r.data or {}).get("status")
        if not same or status == "arrived":
            break
        n += 1
    return n


def _entry_passage(results: list[ToolResultMessage], calls: dict[str, ToolCall]) -> str | None:
    """The passage the robot last arrived through (where the current area was entered)."""
    for r in reversed(results):
        if r.name == "dispatch_snippet" and (r.data or {}).get("status") == "arrived":
            c = calls.get(r.tool_call_id)
            return ((c.arguments or {}) if c else {}).get("target_passage")
    return None
