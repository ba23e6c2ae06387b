"""Messages exchanged with LLM backends: one internal form, converted to wire formats at the edges.

Every message is a frozen pydantic model with a ``kind`` discriminator, so a transcript
serialises to JSON (for cassettes) and back without loss.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

__all__ = [
    "AssistantMessage",
    "LLMResponse",
    "LLMSettings",
    "Message",
    "SystemMessage",
    "ToolCall",
    "ToolResultMessage",
    "ToolSpec",
    "Usage",
    "UserMessage",
    "message_adapter",
]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class ToolCall(_Frozen):
    """One tool call emitted by a model.

    Attributes:
        id: The call id; every call gets exactly one result with this id.
        name: The tool name as the model wrote it (it may not exist).
        arguments: The parsed arguments, or ``None`` when they could not be parsed.
        raw_arguments: The arguments as the model wrote them (a JSON string on the OpenAI wire).
        parse_error: Why ``raw_arguments`` could not be parsed, if it could not.
        repair_note: Set when the backend read a valid call (``arguments``) from
            ``raw_arguments`` that did not parse or carried keys the schema does not name: what
            it kept and dropped, for the tool result to say.
    """

    kind: Literal["tool_call"] = "tool_call"
    id: str
    name: str
    arguments: dict[str, Any] | None = None
    raw_arguments: str = ""
    parse_error: str | None = None
    repair_note: str | None = None


class SystemMessage(_Frozen):
    """The system prompt."""

    kind: Literal["system"] = "system"
    content: str


class UserMessage(_Frozen):
    """A user (or harness) turn."""

    kind: Literal["user"] = "user"
    content: str


class AssistantMessage(_Frozen):
    """A model turn: optional text and any number of tool calls."""

    kind: Literal["assistant"] = "assistant"
    content: str | None = None
    tool_calls: tuple[ToolCall, ...] = ()


class ToolResultMessage(_Frozen):
    """The answer to one tool call.

    Attributes:
        tool_call_id: The id of the call answered.
        name: The tool name.
        content: Compact text for the model.
        is_error: True when the call failed or was rejected; the model may retry.
        data: The structured result as JSON, for wires (MCP), cassettes and apps.
        output: The typed result (a tool's pydantic output model), for in-process readers
            such as the guide and the offline dispatcher. It is never serialised: a message
            rebuilt from JSON has ``None`` here and only ``data``.
    """

    kind: Literal["tool_result"] = "tool_result"
    tool_call_id: str
    name: str
    content: str
    is_error: bool = False
    data: dict[str, Any] | None = None
    output: BaseModel | None = Field(default=None, exclude=True, repr=False)


Message = Annotated[
    SystemMessage | UserMessage | AssistantMessage | ToolResultMessage,
    Field(discriminator="kind"),
]

message_adapter: TypeAdapter[list[Message]] = TypeAdapter(list[Message])


class ToolSpec(_Frozen):
    """A tool offered to the model.

    Attributes:
        name: Tool name.
        description: One paragraph for the model.
        parameters: JSON schema of the arguments object.
        result_schema: JSON schema of the structured result, if any.
    """

    name: str
    description: str
    parameters: dict[str, Any]
    result_schema: dict[str, Any] | None = None


class Usage(_Frozen):
    """Token counts of one model call."""

    prompt_tokens: int = 0
    completion_tokens: int = 0

    @property
    def total_tokens(self) -> int:
        """Prompt plus completion tokens."""
        return self.prompt_tokens + self.completion_tokens


class LLMSettings(_Frozen):
    """Per-call generation settings.

    Attributes:
        temperature: Sampling temperature (0 for greedy).
        max_tokens: Completion token limit.
        tool_choice: ``auto``, ``required``, ``none`` or a tool name.
        allowed_values: Values a constrained decoder may use per argument name
            (for example passage ids), where the backend supports it.
    """

    temperature: float = 0.0
    max_tokens: int = 512
    tool_choice: str = "auto"
    allowed_values: dict[str, tuple[str, ...]] = Field(default_factory=dict)


class LLMResponse(_Frozen):
    """What a backend returns for one call."""

    message: AssistantMessage
    usage: Usage = Usage()
    finish_reason: str = "stop"
    model: str = ""
