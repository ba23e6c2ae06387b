"""Typed tools: a function with a pydantic argument model and a pydantic result.

The JSON schema of a tool is derived once from its signature; id arguments are declared with
:class:`IdOf` annotations, so the values they may take (enums for constrained decoding) come from
the signature too. A tool's optional ``prepare`` hook (as in pydantic-ai) says how a guided turn
offers it, given the state and the last typed result. Executing a call never raises into the
loop: unknown tools, malformed or invalid arguments and tool errors all come back as an error
result the model can read and correct. The typed result stays on the message (``output``);
``data`` is its JSON form for wires and cassettes.
"""

from __future__ import annotations

import inspect
import json
import types
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, Generic, TypeVar, Union, get_args, get_origin

from pydantic import BaseModel, ConfigDict, ValidationError

from haltnav_agent.errors import HaltnavError, ToolRetry
from haltnav_agent.messages import ToolCall, ToolResultMessage, ToolSpec

__all__ = [
    "IdOf",
    "Offer",
    "Prepare",
    "Tool",
    "ToolArgs",
    "ToolBox",
    "ToolError",
    "ToolOutput",
    "drop_arguments",
    "id_arguments",
]

Ctx = TypeVar("Ctx")


class ToolOutput(BaseModel):
    """Base of every tool result: a status plus a compact text for the model."""

    status: str

    def to_text(self) -> str:
        """Compact text for the model; subclasses override it."""
        return json.dumps(self.model_dump(mode="json"), separators=(",", ":"))


class ToolError(ToolOutput):
    """The typed result of a call that failed, was rejected or was never run.

    Attributes:
        status: ``error``, or ``not_executed`` for a call after the episode ended.
        tool: The tool the call named.
        error: What went wrong, as the model reads it.
    """

    status: str = "error"
    tool: str = ""
    error: str = ""


class ToolArgs(BaseModel):
    """Base of tool argument models: unknown arguments are an error the model can read."""

    model_config = ConfigDict(extra="forbid")


@dataclass(frozen=True)
class IdOf:
    """Marks a string argument as an id of some kind of map element.

    Used as ``Annotated[str, IdOf("passage")]``; the JSON schema is unchanged, and the context
    that renders a tool says which values each kind allows now.

    Attributes:
        kind: The kind of element (``passage``, ``area``, ``place``...).
        keywords: Words allowed besides the ids (``robot``, ``goal``), listed first.
    """

    kind: str
    keywords: tuple[str, ...] = ()


@dataclass(frozen=True)
class Offer:
    """How a guided turn offers one tool, as its ``prepare`` hook decides.

    Attributes:
        values: Narrowed allowed values per argument name (the first is the one expected).
        drop: Optional arguments left out of the schema this turn.
        rank: Offered tools are listed by rank (lowest first), then in toolbox order.
    """

    values: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    drop: tuple[str, ...] = ()
    rank: int = 0


Prepare = Callable[[Ctx, ToolOutput | None], Offer | None]
"""``prepare(ctx, last)``: the offer for a guided turn after the typed result ``last`` of the
last call (a :class:`ToolError` when it failed, ``None`` at the start), or ``None`` to leave the
tool out of that turn."""


def _id_of(annotation: Any) -> IdOf | None:
    if get_origin(annotation) is Annotated:
        hit = next((x for x in annotation.__metadata__ if isinstance(x, IdOf)), None)
        return hit if hit is not None else _id_of(get_args(annotation)[0])
    if get_origin(annotation) in (Union, types.UnionType):
        return next((h for a in get_args(annotation) if (h := _id_of(a)) is not None), None)
    return None


def id_arguments(args_model: type[BaseModel]) -> dict[str, IdOf]:
    """The arguments of a model declared as ids, by name."""
    out: dict[str, IdOf] = {}
    for name, info in args_model.model_fields.items():
        hit = next((x for x in info.metadata if isinstance(x, IdOf)), None) or _id_of(
            info.annotation
        )
        if hit is not None:
            out[name] = hit
    return out


def drop_arguments(spec: ToolSpec, drop: Sequence[str]) -> ToolSpec:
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


@dataclass(frozen=True)
class Tool(Generic[Ctx]):
    """One tool: ``fn(ctx, args) -> result`` with its schema derived from the signature.

    Attributes:
        name: The tool name (the function name).
        description: The first paragraph of the docstring.
        args_model: The pydantic model of the arguments.
        result_model: The pydantic model of the result.
        fn: The implementation.
        prepare: How a guided turn offers the tool (see :data:`Prepare`); ``None`` offers it
            unchanged in every turn.
        id_args: The arguments declared with :class:`IdOf`, by name.
    """

    name: str
    description: str
    args_model: type[BaseModel]
    result_model: type[ToolOutput]
    fn: Callable[[Ctx, Any], ToolOutput]
    prepare: Prepare[Ctx] | None = None
    id_args: Mapping[str, IdOf] = field(default_factory=dict)

    @classmethod
    def from_function(
        cls, fn: Callable[[Ctx, Any], ToolOutput], *, prepare: Prepare[Ctx] | None = None
    ) -> Tool[Ctx]:
        """Build a tool from ``def name(ctx, args: ArgsModel) -> ResultModel``."""
        hints = typing.get_type_hints(fn)
        params = list(inspect.signature(fn).parameters)
        if len(params) != 2:
            raise TypeError(f"tool {fn.__name__} must take (ctx, args)")
        args_model = hints[params[1]]
        result_model = hints["return"]
        doc = inspect.getdoc(fn) or ""
        description = doc.split("\n\n")[0].replace("\n", " ").strip()
        return cls(
            fn.__name__,
            description,
            args_model,
            result_model,
            fn,
            prepare,
            id_arguments(args_model),
        )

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

    def render(
        self,
        values: Mapping[str, Sequence[str]] | None = None,
        drop: Sequence[str] = (),
        *,
        enums: bool = False,
    ) -> ToolSpec:
        """The spec for one turn: ``drop`` left out and, with ``enums``, ``values`` as enums."""
        spec = drop_arguments(self.spec, drop)
        if enums and values:
            from haltnav_agent.agent.codecs.common import with_allowed_values

            spec = with_allowed_values(spec, values)
        return spec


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
    def tools(self) -> tuple[Tool[Ctx], ...]:
        """The tools in declaration order."""
        return tuple(self._tools.values())

    @property
    def specs(self) -> tuple[ToolSpec, ...]:
        """Every tool's spec, derived once."""
        return self._specs

    def get(self, name: str) -> Tool[Ctx] | None:
        """The tool of that name, if any."""
        return self._tools.get(name)

    def output_of(self, message: ToolResultMessage) -> ToolOutput | None:
        """The typed result of an answer (a :class:`ToolError` for a failed call).

        A message rebuilt from JSON (a cassette) has lost its typed result; it is validated
        again from ``data`` with the named tool's result model. ``None`` for another box's tool.
        """
        if isinstance(message.output, ToolOutput):
            return message.output
        data = message.data or {}
        if message.is_error:
            return ToolError(
                status=str(data.get("status", "error")),
                tool=message.name,
                error=str(data.get("error", message.content)),
            )
        tool = self._tools.get(message.name)
        if tool is None or message.data is None:
            return None
        try:
            return tool.result_model.model_validate(message.data)
        except ValidationError:
            return None

    def execute(self, ctx: Ctx, call: ToolCall) -> ToolResultMessage:
        """Run one call and answer it; every failure becomes an error result.

        A call the backend repaired (``repair_note``) gets the note after its answer, so the
        model learns what of its text was read.
        """
        answer = self._execute(ctx, call)
        if call.repair_note is None:
            return answer
        return answer.model_copy(
            update={"content": f"{answer.content}\n(note: {call.repair_note})"}
        )

    def _execute(self, ctx: Ctx, call: ToolCall) -> ToolResultMessage:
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
            output=result,
        )

    @staticmethod
    def _error(call: ToolCall, message: str) -> ToolResultMessage:
        return ToolResultMessage(
            tool_call_id=call.id,
            name=call.name,
            content=f"ERROR: {message}",
            is_error=True,
            data={"status": "error", "error": message},
            output=ToolError(tool=call.name, error=message),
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
                output=ToolError(status="not_executed", tool=c.name, error=why),
            )
            for c in calls
        ]
