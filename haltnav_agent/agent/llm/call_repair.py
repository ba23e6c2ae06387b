"""Read the call inside a tool call's arguments that do not parse as JSON.

Small models on servers without constrained decoding often write a correct call and then keep
going: they copy the tool schema after the last argument (``"instruction": "go", "description":
"What the robot should do.", "parameters": {...``), or are cut off at ``max_tokens`` inside that
junk. The whole text is then no JSON, so the call is rejected, and a greedy model repeats the
same text on every retry. What a mature client does with such a reply is read the part that is
a call: the arguments object's leading ``"key": value`` pairs whose keys the tool's schema names,
up to the first key it does not name (where the model left the call), a value that does not
parse, or the object's end (anything after a complete object is trailing junk). The call is
repaired only when every required argument was read and each value has its schema's JSON type;
otherwise it stays a parse error. A well-formed call with only its schema's keys is never
touched; one that parsed but carries a schema copy inside the object is read the same way.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from haltnav_agent.messages import ToolCall, ToolSpec

__all__ = ["CallRepair", "repair_arguments", "repair_call"]

_DECODER = json.JSONDecoder()
_WS = " \t\n\r"
_SHOWN = 40
_TYPES: dict[str, tuple[type, ...]] = {
    "string": (str,),
    "integer": (int,),
    "number": (int, float),
    "boolean": (bool,),
    "object": (dict,),
    "array": (list,),
    "null": (type(None),),
}


@dataclass(frozen=True)
class CallRepair:
    """What was read from arguments that do not parse.

    Attributes:
        status: ``repaired`` (``arguments`` is a valid call) or ``unrepairable`` (``reason``
            says why; the call stays a parse error).
        arguments: The arguments read, when repaired.
        dropped: What followed the read arguments (shortened), empty when the object was only
            left unclosed.
        reason: Why the text could not be repaired.
    """

    status: Literal["repaired", "unrepairable"]
    arguments: dict[str, Any] | None = None
    dropped: str = ""
    reason: str = ""

    @property
    def note(self) -> str:
        """The sentence the tool result gives the model about the repair."""
        read = json.dumps(self.arguments, ensure_ascii=False)
        if self.dropped:
            return (
                f"your call's arguments did not parse as JSON; read them as {read} and ignored "
                f"what followed ({self.dropped}). Send only the arguments object"
            )
        return f"your call's arguments were not closed; read them as {read}"


def _skip(text: str, i: int) -> int:
    while i < len(text) and text[i] in _WS:
        i += 1
    return i


def _type_ok(value: Any, prop: Any) -> bool:
    if not isinstance(prop, Mapping):
        return True
    kinds = prop.get("type")
    names = [kinds] if isinstance(kinds, str) else kinds if isinstance(kinds, list) else []
    if not names:
        return True
    for name in names:
        allowed = _TYPES.get(name) if isinstance(name, str) else None
        if allowed is None:
            return True  # a type this check does not know: the tool's own validation decides
        # bool is an int in Python, never a JSON number.
        if isinstance(value, allowed) and not (isinstance(value, bool) and bool not in allowed):
            return True
    return False


def _shown(rest: str) -> str:
    rest = rest.strip()
    if not rest:
        return ""
    head = rest if len(rest) <= _SHOWN else rest[:_SHOWN] + "..."
    return f"{len(rest)} characters from {head}"


def repair_arguments(text: str, schema: Mapping[str, Any]) -> CallRepair:
    """Read the call in ``text``, the arguments a model wrote, against the tool's ``schema``.

    Args:
        text: The arguments as written (they do not parse as JSON).
        schema: The tool's JSON Schema (``properties``, ``required``).
    """
    props = schema.get("properties")
    props = props if isinstance(props, Mapping) else {}
    required = [k for k in schema.get("required") or () if isinstance(k, str)]
    i = _skip(text, 0)
    if not text.startswith("{", i):
        return CallRepair("unrepairable", reason="the arguments do not start with '{'")
    i += 1
    read: dict[str, Any] = {}
    stop = len(text)
    while True:
        i = _skip(text, i)
        if text.startswith("}", i):
            stop = i + 1
            break
        if read:
            if not text.startswith(",", i):
                stop = i
                break
            i = _skip(text, i + 1)
        start = i
        try:
            key, i = _DECODER.raw_decode(text, i)
            i = _skip(text, i)
            if not (isinstance(key, str) and text.startswith(":", i)):
                raise ValueError("no key")
            value, i = _DECODER.raw_decode(text, _skip(text, i + 1))
        except (ValueError, RecursionError):
            stop = start
            break
        if key not in props or key in read:
            stop = start  # the model left the call here (a schema copy, a repeated key)
            break
        if not _type_ok(value, props[key]):
            return CallRepair(
                "unrepairable", reason=f"argument {key!r} does not have its schema's type"
            )
        read[key] = value
    missing = [k for k in required if k not in read]
    if missing:
        return CallRepair(
            "unrepairable", reason=f"required arguments not read: {', '.join(missing)}"
        )
    if not read and not props:
        return CallRepair("unrepairable", reason="nothing to read")
    return CallRepair("repaired", arguments=read, dropped=_shown(text[stop:]))


def repair_call(call: ToolCall, tools: Sequence[ToolSpec]) -> ToolCall:
    """``call`` with the arguments read from its text, when it did not parse and can be repaired.

    A call that parsed is read the same way when it holds keys its schema does not name after
    the ones it does (a schema copied inside the object: ``{"goal": "lab", "description": ...,
    "type": "string"}``), so that a greedy model does not repeat the rejected call forever; the
    note tells the model what was ignored. Calls that parsed with only known keys, name no
    offered tool or cannot be repaired come back unchanged.
    """
    spec = next((t for t in tools if t.name == call.name), None)
    if spec is None:
        return call
    if call.arguments is not None:
        props = spec.parameters.get("properties")
        known = set(props) if isinstance(props, Mapping) else set()
        if not set(call.arguments) - known:
            return call
    elif call.parse_error is None:
        return call
    fix = repair_arguments(call.raw_arguments, spec.parameters)
    if fix.status != "repaired":
        return call
    return call.model_copy(
        update={"arguments": fix.arguments, "parse_error": None, "repair_note": fix.note}
    )
