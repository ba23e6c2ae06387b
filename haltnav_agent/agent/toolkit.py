"""Typed tools: a function with a pydantic argument model and a pydantic result.

The JSON schema of a tool is derived once from its signature. Executing a call never raises into
the loop: unknown tools, malformed or invalid arguments and tool errors all come back as an error
result the model can read and correct.
"""

from __future__ import annotations

import inspect
import json
import typing
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from pydantic import BaseModel, ValidationError

from haltnav_agent.errors import HaltnavError, ToolRetry
from haltnav_agent.messages import ToolCall, ToolResultMessage, ToolSpec

__all__ = ["Tool", "ToolBox", "ToolOutput"]

Ctx = TypeVar("Ctx")


class ToolOutput(BaseModel):
    """Base of every tool result: a status plus a compact text for the model."""

    status: str

    def to_text(self) -> str:
        """Compact text for the model; subclasses override it."""
        return json.dumps(self.model_dump(mode="json"), separators=(",", ":"))


@dataclass(frozen=True)
class Tool(Generic[Ctx]):
    """One tool: ``fn(ctx, args) -> result`` with its schema derived from the signature.

    Attributes:
        name: The tool name (the function name).
        description: The first paragraph of the docstring.
        args_model: The pydantic model of the arguments.
        result_model: The pydantic model of the result.
        fn: The implementation.
    """

    name: str
    description: str
    args_model: type[BaseModel]
    result_model: type[ToolOutput]
    fn: Callable[[Ctx, Any], ToolOutput]

    @classmethod
    def from_function(cls, fn: Callable[[Ctx, Any], ToolOutput]) -> Tool[Ctx]:
        """Build a tool from ``def name(ctx, args: ArgsModel) -> ResultModel``."""
        hints = typing.get_type_hints(fn)
        params = list(inspect.signature(fn).parameters)
        if len(params) != 2:
            raise TypeError(f"tool {fn.__name__} must take (ctx, args)")
        args_model = hints[params[1]]
        result_model = hints["return"]
        doc = inspect.getdoc(fn) or ""
        description = doc.split("\n\n")[0].replace("\n", " ").strip()
        return cls(fn.__name__, description, args_model, result_model, fn)

    @property
    def spec(self) -> ToolSpec:
        """The tool as offered to a model."""
        params = self.args_model.model_json_schema()
        params.pop("title", None)
        result = self.result_model.model_json_schema()
        return ToolSpec(
            name=self.name,
            description=self.description,
            parameters=params,
            result_schema=result,
        )


class ToolBox(Generic[Ctx]):
    """A set of tools with one place that executes calls safely."""

    def __init__(self, tools: Iterable[Tool[Ctx]]) -> None:
        self._tools = {t.name: t for t in tools}
        self._specs = tuple(t.spec for t in self._tools.values())

    @property
    def names(self) -> tuple[str, ...]:
        """Tool names in declaration order."""
        return tuple(self._tools)

    @property
    def specs(self) -> tuple[ToolSpec, ...]:
        """Every tool's spec, derived once."""
        return self._specs

    def get(self, name: str) -> Tool[Ctx] | None:
        """The tool of that name, if any."""
        return self._tools.get(name)

    def execute(self, ctx: Ctx, call: ToolCall) -> ToolResultMessage:
        """Run one call and answer it; every failure becomes an error result."""
        tool = self._tools.get(call.name)
        if tool is None:
            return self._error(
                call, f"unknown tool {call.name!r}; available tools: {', '.join(self._tools)}"
            )
        if call.arguments is None:
            schema = json.dumps(tool.spec.parameters, separators=(",", ":"))
            return self._error(
                call,
                f"arguments of {call.name} are not a JSON object ({call.parse_error or 'empty'});"
                f" send arguments matching this schema: {schema}",
            )
        try:
            args = tool.args_model.model_validate(call.arguments)
        except ValidationError as exc:
            problems = "; ".join(
                f"{'.'.join(str(p) for p in e['loc']) or 'arguments'}: {e['msg']}"
                for e in exc.errors()
            )
            return self._error(call, f"invalid arguments for {call.name}: {problems}")
        try:
            result = tool.fn(ctx, args)
        except ToolRetry as exc:
            return self._error(call, exc.message)
        except HaltnavError as exc:
            return self._error(call, f"{call.name} failed: {exc.message}")
        return ToolResultMessage(
            tool_call_id=call.id,
            name=call.name,
            content=result.to_text(),
            is_error=result.status == "error",
            data=result.model_dump(mode="json"),
        )

    @staticmethod
    def _error(call: ToolCall, message: str) -> ToolResultMessage:
        return ToolResultMessage(
            tool_call_id=call.id,
            name=call.name,
            content=f"ERROR: {message}",
            is_error=True,
            data={"status": "error", "error": message},
        )

    @staticmethod
    def not_executed(calls: Sequence[ToolCall], why: str) -> list[ToolResultMessage]:
        """Answers for calls that were never run (so every call id has a result)."""
        return [
            ToolResultMessage(
                tool_call_id=c.id,
                name=c.name,
                content=f"not executed: {why}",
                is_error=True,
                data={"status": "not_executed", "error": why},
            )
            for c in calls
        ]
