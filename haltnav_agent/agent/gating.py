"""Guided turns: which tools, and which ids, make sense in the episode's current state.

Large models choose well among all tools. Small local models (SmolLM2-135M) produce valid calls
under constrained decoding but choose poorly: greedy decoding repeats one call. With guidance on,
each turn offers only the tools whose ``prepare`` hook (as in pydantic-ai) claims the state
after the last typed result, with their id arguments narrowed to the values that are valid now:
the passages of the robot's current area, the passage a halt concerns, the episode goal. The
model still writes the call and its text. The hooks live with the tools
(:mod:`haltnav_agent.agent.tools`); this module only asks them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Offer, ToolBox, drop_arguments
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
    return drop_arguments(spec, drop)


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


def guide_turn(
    ctx: NavContext, transcript: Sequence[Message], toolbox: ToolBox[NavContext] | None = None
) -> TurnGuide:
    """What the next turn may call, given the state and the last tool result.

    Args:
        ctx: The episode state.
        transcript: The episode so far; only its last tool result is read.
        toolbox: The tools to ask (the navigation tools by default). A turn no hook claims
            offers every tool.
    """
    if toolbox is None:
        from haltnav_agent.agent.tools import make_toolbox

        toolbox = make_toolbox()
    msg = _last_result(transcript)
    last = toolbox.output_of(msg) if msg is not None else None
    if msg is not None and last is not None and last.status == "error":
        # A rejected call (bad arguments, a wrong id) changed nothing: the same turn again, with
        # the error to read, so the loop's error budget counts the retries.
        turn = _turn_of(transcript, msg.tool_call_id)
        if turn is not None:
            return guide_turn(ctx, transcript[:turn], toolbox)
    offers: list[tuple[str, Offer]] = []
    for tool in toolbox.tools:
        offer = tool.prepare(ctx, last) if tool.prepare is not None else Offer()
        if offer is not None:
            offers.append((tool.name, offer))
    if not offers:
        return TurnGuide(toolbox.names)
    offers.sort(key=lambda item: item[1].rank)  # stable: equal ranks keep toolbox order
    values: dict[str, tuple[str, ...]] = {}
    for _, offer in offers:
        values.update(offer.values)
    return TurnGuide(
        tuple(name for name, _ in offers),
        values,
        {name: offer.drop for name, offer in offers if offer.drop},
    )
