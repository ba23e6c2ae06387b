"""Records every dispatcher turn of offline episodes, and diffs two recordings.

A refactor that must not change behaviour is checked by recording before and after:

    PYTHONPATH=OLD_CHECKOUT python tools/record_episodes.py record before.json
    PYTHONPATH=NEW_CHECKOUT python tools/record_episodes.py record after.json
    python tools/record_episodes.py compare before.json after.json

Each bundled map gets up to three goals (rooms with objects, and a room by name) from the room
farthest away, with no obstacle and with a closed door that leaves a detour. Free turns are
driven by ``RouteFollowingLLM``; guided turns by a greedy stand-in for a small model (the first
offered tool, the first allowed value), so the guide's offers are exercised too. A turn records
the messages sent, the tool schemas offered, the settings (allowed values) and the reply.
"""

from __future__ import annotations

import contextlib
import json
import re
import sys
from collections.abc import Sequence
from typing import Any

from haltnav_agent.agent.demo import choose_blocked_door
from haltnav_agent.agent.factory import build_sim_session, default_start
from haltnav_agent.agent.llm.route_following import RouteFollowingLLM
from haltnav_agent.agent.loop import LoopConfig
from haltnav_agent.agent.navigator import NavigatorConfig
from haltnav_agent.errors import UserError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    LLMSettings,
    Message,
    ToolCall,
    ToolSpec,
    UserMessage,
    message_adapter,
)
from haltnav_agent.protocols import LLMBackend
from haltnav_agent.resources import bundled_maps


class Recorder:
    """Wraps a backend and keeps each turn as JSON."""

    def __init__(self, inner: LLMBackend, log: list[dict[str, Any]]) -> None:
        self.inner, self.log = inner, log

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """Answer with the wrapped backend and record the turn."""
        reply = self.inner.complete(messages, tools, settings)
        self.log.append({
            "messages": message_adapter.dump_python(list(messages), mode="json"),
            "tools": [t.model_dump(mode="json") for t in tools],
            "settings": settings.model_dump(mode="json"),
            "reply": reply.model_dump(mode="json"),
        })  # fmt: skip
        return reply


class GreedyPicker:
    """A stand-in for a small guided model: the first offered tool, the first allowed value."""

    def __init__(self) -> None:
        self.calls = 0

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """One call to the first offered tool."""
        tool = tools[0]
        goal = next(
            hit.group(1)
            for m in messages
            if isinstance(m, UserMessage) and (hit := re.search(r"GOAL: (.*)", m.content))
        )
        props = tool.parameters.get("properties", {})
        args: dict[str, Any] = {}
        for name in tool.parameters.get("required", []):
            allowed = settings.allowed_values.get(name)
            if allowed:
                args[name] = allowed[0]
            elif props[name].get("type") == "boolean":
                args[name] = True
            else:
                args[name] = goal if name == "goal" else "go on"
        self.calls += 1
        call = ToolCall(id=f"p{self.calls}", name=tool.name, arguments=args)
        return LLMResponse(message=AssistantMessage(tool_calls=(call,)))


def record(path: str) -> None:
    """Run the episodes and write the recording."""
    out: dict[str, Any] = {}
    picker = GreedyPicker()
    for map_path in bundled_maps():
        name = map_path.stem
        probe = build_sim_session(name)
        m = probe.map
        rooms = [a for a in m.leaf_areas() if a.area_type == "room" and a.objects]
        goals = [rooms[-1].id, rooms[len(rooms) // 2].id, rooms[0].name or rooms[0].id]
        for guided in (False, True):
            for goal in goals:
                start = default_start(m, probe.planner, goal)
                cases: list[tuple[str, ...]] = [()]
                with contextlib.suppress(UserError):  # no door whose closing leaves a detour
                    cases.append((choose_blocked_door(m, probe.planner, start, goal),))
                for closed in cases:
                    log: list[dict[str, Any]] = []
                    inner: LLMBackend = picker if guided else RouteFollowingLLM(m)
                    cfg = NavigatorConfig(loop=LoopConfig(guided=guided))
                    s = build_sim_session(
                        name, llm=Recorder(inner, log), obstacles=closed, config=cfg
                    )
                    ep = s.navigator.run(goal, start=start)
                    key = f"{name}|{goal}|{','.join(closed)}|guided={guided}"
                    out[key] = {
                        "status": ep.status,
                        "steps": ep.steps,
                        "message": ep.message,
                        "transcript": message_adapter.dump_python(list(ep.transcript), mode="json"),
                        "turns": log,
                    }
                    print(key, ep.status, ep.steps, flush=True)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=1, sort_keys=True)


def compare(before: str, after: str) -> int:
    """Print the first difference of each episode; the number of episodes that differ."""
    with open(before, encoding="utf-8") as f:
        a = json.load(f)
    with open(after, encoding="utf-8") as f:
        b = json.load(f)
    differ = 0
    for key in sorted(a.keys() | b.keys()):
        x, y = a.get(key), b.get(key)
        if x is None or y is None:
            print(f"{key}: only in {'after' if x is None else 'before'}")
            differ += 1
            continue
        if x == y:
            continue
        differ += 1
        for field in ("status", "steps", "message"):
            if x[field] != y[field]:
                print(f"{key}: {field} {x[field]!r} -> {y[field]!r}")
        for i, (p, q) in enumerate(zip(x["turns"], y["turns"], strict=False)):
            diff = [f for f in ("messages", "tools", "settings", "reply") if p[f] != q[f]]
            if diff:
                print(f"{key}: turn {i} differs in {', '.join(diff)}")
                break
    print(f"episodes: {len(a)} before, {len(b)} after; differing: {differ}")
    return differ


def main() -> None:
    """``record OUT.json`` or ``compare BEFORE.json AFTER.json``."""
    if len(sys.argv) == 3 and sys.argv[1] == "record":
        record(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(1 if compare(sys.argv[2], sys.argv[3]) else 0)
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
