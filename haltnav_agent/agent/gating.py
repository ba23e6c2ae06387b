"""Guided turns: which tools, and which ids, make sense in the episode's current state.

Large models choose well among all tools. Small local models (SmolLM2-135M) produce valid calls
under constrained decoding but choose poorly: greedy decoding repeats one call. With guidance on,
each turn offers only the tools that fit the state (``prepare`` in pydantic-ai's terms) and
narrows id arguments to the values that are valid now: the passages of the robot's current area,
the passage a halt concerns, the episode goal. The model still writes the call and its text.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.messages import AssistantMessage, Message, ToolResultMessage, ToolSpec

__all__ = ["TurnGuide", "guide_turn", "narrow_spec"]


@dataclass(frozen=True)
class TurnGuide:
    """The tools and argument values offered for one turn.

    Attributes:
        tools: Tool names offered.
        allowed_values: Narrowed values per argument name.
        drop: Optional arguments left out of a tool's schema this turn, by tool name.
    """

    tools: tuple[str, ...]
    allowed_values: dict[str, tuple[str, ...]] = field(default_factory=dict)
    drop: dict[str, tuple[str, ...]] = field(default_factory=dict)


def narrow_spec(spec: ToolSpec, drop: Sequence[str]) -> ToolSpec:
    """The spec without the given (optional) arguments and without a branch choice over them."""
    if not drop:
        return spec
    params = dict(spec.parameters)
    props = {k: v for k, v in (params.get("properties") or {}).items() if k not in drop}
    params["properties"] = props
    required = [k for k in params.get("required", []) if k not in drop]
    # Of an "exactly one of" choice, the branch left standing becomes required.
    branches = [
        b.get("required", [])
        for b in (params.pop("oneOf", None) or params.pop("anyOf", None) or [])
        if isinstance(b, dict)
    ]
    kept = [b for b in branches if b and not set(b) & set(drop)]
    if len(kept) == 1:
        required += [k for k in kept[0] if k not in required]
    params["required"] = required
    return spec.model_copy(update={"parameters": params})


def _last_result(transcript: Sequence[Message]) -> ToolResultMessage | None:
    for m in reversed(transcript):
        if isinstance(m, ToolResultMessage):
            return m
    return None


def _turn_of(transcript: Sequence[Message], call_id: str) -> int | None:
    """The index of the assistant message that made the call ``call_id``."""
    for i in range(len(transcript) - 1, -1, -1):
        m = transcript[i]
        if isinstance(m, AssistantMessage) and any(c.id == call_id for c in m.tool_calls):
            return i
    return None


def guide_turn(ctx: NavContext, transcript: Sequence[Message]) -> TurnGuide:
    """What the next turn may call, given the state and the last tool result."""
    last = _last_result(transcript)
    data = (last.data or {}) if last is not None else {}
    name = last.name if last is not None else ""
    area = ctx.robot_area()
    closed = set(ctx.planner.belief.closed)
    open_doors = tuple(p.id for p in ctx.map.passages_of(area or "") if p.id not in closed)
    goal = (ctx.goal.query,) if ctx.goal else ()
    if last is not None and (last.data or {}).get("status") == "error":
        # A rejected call (bad arguments, a wrong id) changed nothing: the same turn again, with
        # the error to read, so the loop's error budget counts the retries.
        turn = _turn_of(transcript, last.tool_call_id)
        if turn is not None:
            return guide_turn(ctx, transcript[:turn])
    if last is None or last.is_error and name not in ("dispatch_snippet",):
        return TurnGuide(("get_route",), {"goal": goal})
    if name in ("invalidate_passage", "block_passage_pair", "block_area"):
        return TurnGuide(("replan",))
    if name in ("get_route", "replan"):
        if data.get("status") != "ok":
            return TurnGuide(("finish",), {"success": ("false",)})
        nxt = data.get("next_passage")
        if nxt:
            # The route's next door first: small models copy the first allowed value readily.
            ordered = (nxt, *(p for p in open_doors if p != nxt))
            return TurnGuide(
                ("dispatch_snippet",), {"target_passage": ordered}, {"dispatch_snippet": ("goal",)}
            )
        return TurnGuide(
            ("dispatch_snippet",), {"goal": ("goal",)}, {"dispatch_snippet": ("target_passage",)}
        )
    if name == "dispatch_snippet":
        status = data.get("status")
        if ctx.at_goal() and status == "arrived" and data.get("passage") is None:
            return TurnGuide(("finish",), {"success": ("true",)})
        if status == "halted" and data.get("passage"):
            p = str(data["passage"])
            return TurnGuide(
                ("invalidate_passage", "dispatch_snippet"),
                {"passage_id": (p,), "target_passage": (p,)},
                {"dispatch_snippet": ("goal",)},
            )
        return TurnGuide(("get_route",), {"goal": goal})
    return TurnGuide(("get_route",), {"goal": goal})
