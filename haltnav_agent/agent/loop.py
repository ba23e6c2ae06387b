"""The GGTD loop: the model calls tools, one turn at a time, until the episode ends.

Tool calls run sequentially in the order the model emitted them, and every call gets exactly one
result (calls after an ending one are answered "not executed"). Call ids are unique in an episode:
a backend sees only a window of the transcript and may repeat an earlier id, which the loop then
replaces. Budgets end the loop with a distinct status: iterations (I_max), tokens, malformed
calls, idle turns, and snippets failed in a row by a broken backend (``backend_error``, naming
it: redispatching to a dead policy server only burns the iteration budget).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.episode import EpisodeStatus
from haltnav_agent.agent.events import LLMCalled, ToolExecuted
from haltnav_agent.agent.gating import guide_turn, narrow_spec
from haltnav_agent.agent.prompts import PromptSet
from haltnav_agent.agent.toolkit import ToolBox
from haltnav_agent.errors import HaltnavError, UserError
from haltnav_agent.messages import (
    AssistantMessage,
    LLMSettings,
    Message,
    SystemMessage,
    ToolResultMessage,
    UserMessage,
)
from haltnav_agent.osmag.text import render_subgraph
from haltnav_agent.protocols import LLMBackend

__all__ = [
    "LoopConfig",
    "LoopResult",
    "NO_GOAL_STATE",
    "allowed_values",
    "goal_state",
    "run_loop",
    "task_message",
    "unique_call_ids",
]


@dataclass(frozen=True)
class LoopConfig:
    """Budgets and prompt shaping of the loop.

    Attributes:
        max_iterations: Model calls allowed (the paper's I_max).
        calls_per_room_searched: Model calls each finished room search adds to
            ``max_iterations``: a search for an object the map does not place visits rooms one by
            one, about five calls each, so a large building's search would spend I_max on its
            first dozen rooms.
        max_tokens: Prompt plus completion tokens allowed.
        max_consecutive_errors: Error results in a row (malformed or invalid calls) allowed.
        max_backend_failures: Snippets in a row that a backend or remote policy failed
            (:attr:`SnippetResult.backend_error`) before the episode ends ``backend_error``.
        max_idle_turns: Turns in a row without a tool call allowed.
        window_messages: Recent transcript messages resent each turn; older ones are
            summarised through the history H_i in the task message.
        subgraph_hops: Hops of the neighbourhood rendered into the task message.
        settings: Generation settings passed to the backend.
        guided: Offer each turn only the tools and ids that fit the episode's state (see
            :mod:`haltnav_agent.agent.gating`); for small local models.
    """

    max_iterations: int = 60
    calls_per_room_searched: int = 6
    max_tokens: int = 400_000
    max_consecutive_errors: int = 4
    max_backend_failures: int = 3
    max_idle_turns: int = 2
    window_messages: int = 16
    subgraph_hops: int = 1
    settings: LLMSettings = field(default_factory=LLMSettings)
    guided: bool = False

    def __post_init__(self) -> None:
        if self.calls_per_room_searched < 0:
            raise UserError(
                f"calls_per_room_searched must be >= 0, got {self.calls_per_room_searched}"
            )
        if self.max_backend_failures < 1:
            raise UserError(f"max_backend_failures must be >= 1, got {self.max_backend_failures}")


@dataclass(frozen=True)
class LoopResult:
    """How the loop ended (the Navigator turns it into an Episode)."""

    status: EpisodeStatus
    message: str
    llm_calls: int
    prompt_tokens: int
    completion_tokens: int
    transcript: tuple[Message, ...]


def allowed_values(
    ctx: NavContext, toolbox: ToolBox[NavContext] | None = None
) -> dict[str, tuple[str, ...]]:
    """Values each id argument of the tools may take, for constrained decoding.

    The arguments and their kinds come from the tools' signatures (``IdOf`` annotations).
    """
    from haltnav_agent.agent.tools import NAV_TOOLS
    from haltnav_agent.agent.tools.ids import allowed_values as from_signatures

    return from_signatures(ctx, toolbox.tools if toolbox is not None else NAV_TOOLS)


def _window(transcript: Sequence[Message], n: int) -> list[Message]:
    """The last ``n`` messages, cut so that it starts at an assistant turn (keeps call pairs)."""
    tail = list(transcript[-n:]) if n > 0 else []
    while tail and not isinstance(tail[0], AssistantMessage):
        tail.pop(0)
    return tail


def unique_call_ids(message: AssistantMessage, used: set[str]) -> AssistantMessage:
    """``message`` with every call id that is empty or already in ``used`` replaced.

    New ids are ``call_<n>`` with the lowest free ``n`` above ``len(used)``; ``used`` gains every
    id of the returned message.
    """
    calls, changed = [], False
    for call in message.tool_calls:
        cid = call.id
        if not cid or cid in used:
            n = len(used) + 1
            while f"call_{n}" in used:
                n += 1
            cid, changed = f"call_{n}", True
            call = call.model_copy(update={"id": cid})
        used.add(cid)
        calls.append(call)
    return message.model_copy(update={"tool_calls": tuple(calls)}) if changed else message


NO_GOAL_STATE = "none yet (find_places with the user's words, then set_goal)"
"""What the task message says before the dispatcher set a goal; the offline one reads it."""


def goal_state(ctx: NavContext) -> str:
    """The committed goal for the task message: the place, its level and what comes after it."""
    g = ctx.goal
    if g is None:
        return NO_GOAL_STATE
    what = f"the {g.object_name} in {g.place.name}" if g.object_name else g.place.name
    if g.search_object:
        what = f"search {g.place.name} for the {g.search_object}"
    also = f"; then {', '.join(p.name for p in g.alternatives)}" if g.alternatives else ""
    return f"{what} (area {g.area_id}, level {g.place.level}){also}"


def task_message(ctx: NavContext, prompts: PromptSet, goal: str, hops: int) -> UserMessage:
    """The user turn of one iteration: goal, robot, neighbourhood and history H_i."""
    area = ctx.robot_area()
    names = ctx.map.areas[area].label if area is not None and area in ctx.map.areas else "unknown"
    sub = (
        render_subgraph(
            ctx.map,
            area,
            hops,
            robot_area=area,
            goal_area=ctx.goal.area_id if ctx.goal else None,
            belief=ctx.planner.belief.entries(),
            now=ctx.clock(),
        ).text
        if area is not None
        else "(robot position unknown)"
    )
    p = ctx.pose
    return UserMessage(
        content=prompts.task_message(
            goal=goal,
            goal_state=goal_state(ctx),
            robot_area=names,
            pose=f"({p.x:.1f}, {p.y:.1f}) level {p.level}",
            subgraph=sub,
            history=ctx.history_text(),
        )
    )


def run_loop(
    llm: LLMBackend,
    ctx: NavContext,
    toolbox: ToolBox[NavContext],
    prompts: PromptSet,
    goal: str,
    config: LoopConfig,
) -> LoopResult:
    """Drive the episode with ``llm`` until it finishes or a budget runs out."""
    transcript: list[Message] = []
    system = SystemMessage(content=prompts.system)
    calls = prompt_tokens = completion_tokens = errors = idle = 0
    used_ids: set[str] = set()

    def result(status: EpisodeStatus, message: str) -> LoopResult:
        return LoopResult(
            status, message, calls, prompt_tokens, completion_tokens, tuple(transcript)
        )

    for iteration in itertools.count():
        if iteration >= _call_budget(ctx, config):
            break
        if ctx.cancel.is_set():
            return result("cancelled", "cancelled by the host application")
        task = task_message(ctx, prompts, goal, config.subgraph_hops)
        messages: list[Message] = [system, task, *_window(transcript, config.window_messages)]
        if not transcript:
            transcript.append(task)
        # Per turn: the refs find_places listed become values set_goal may take.
        settings = config.settings.model_copy(
            update={"allowed_values": allowed_values(ctx, toolbox)}
        )
        specs, turn_settings = toolbox.specs, settings
        if config.guided:
            guide = guide_turn(ctx, transcript, toolbox)
            by_name = {sp.name: sp for sp in toolbox.specs}
            specs = tuple(narrow_spec(by_name[n], guide.drop.get(n, ())) for n in guide.tools)
            turn_settings = settings.model_copy(
                update={
                    "allowed_values": {**settings.allowed_values, **guide.allowed_values},
                    "tool_choice": "required",
                }
            )
        try:
            response = llm.complete(messages, specs, turn_settings)
        except HaltnavError as exc:
            return result("llm_error", f"the dispatcher model failed: {exc.message}")
        calls += 1
        prompt_tokens += response.usage.prompt_tokens
        completion_tokens += response.usage.completion_tokens
        msg = unique_call_ids(response.message, used_ids)
        transcript.append(msg)
        ctx.events.emit(
            LLMCalled(
                iteration,
                response.usage.prompt_tokens,
                response.usage.completion_tokens,
                tuple(c.name for c in msg.tool_calls),
            )
        )
        if prompt_tokens + completion_tokens > config.max_tokens:
            transcript.extend(toolbox.not_executed(msg.tool_calls, "token budget exhausted"))
            return result(
                "token_budget",
                f"the token budget ({config.max_tokens}) ran out after {calls} model calls",
            )
        if not msg.tool_calls:
            idle += 1
            if idle > config.max_idle_turns:
                return result("no_finish", "the model stopped calling tools without finish")
            transcript.append(
                UserMessage(content="Call one of the tools; call finish when the episode is over.")
            )
            continue
        idle = 0
        for i, call in enumerate(msg.tool_calls):
            backend_down = ctx.backend_failures() >= config.max_backend_failures
            if ctx.finished is not None or ctx.cancel.is_set() or backend_down:
                transcript.extend(
                    toolbox.not_executed(msg.tool_calls[i:], "the episode already ended")
                )
                break
            answer: ToolResultMessage = toolbox.execute(ctx, call)
            transcript.append(answer)
            ctx.events.emit(
                ToolExecuted(call.name, call.arguments, answer.is_error, answer.content[:200])
            )
            errors = errors + 1 if answer.is_error else 0
        if ctx.finished is not None:
            return result(ctx.finished, ctx.finish_message)
        failures = ctx.backend_failures()
        if failures >= config.max_backend_failures:
            last = ctx.snippet_results[-1]
            return result(
                "backend_error",
                f"the backend {last.backend_error} failed {failures} snippets in a row; "
                f"the last error: {last.message}",
            )
        if errors >= config.max_consecutive_errors:
            return result(
                "malformed_calls",
                f"{errors} invalid tool calls in a row; the last error was fed back each time",
            )
        if ctx.total_steps >= ctx.max_total_steps:
            return result(
                "env_step_budget", f"the robot's step budget ({ctx.max_total_steps}) ran out"
            )
    return result(
        "step_budget", f"the dispatcher's iteration budget ({_call_budget(ctx, config)}) ran out"
    )


def _call_budget(ctx: NavContext, config: LoopConfig) -> int:
    return config.max_iterations + config.calls_per_room_searched * len(ctx.searches)
