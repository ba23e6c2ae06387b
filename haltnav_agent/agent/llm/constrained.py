"""Schema-constrained decoding of one Hermes ``<tool_call>``: the model only picks valid tokens.

The decoder writes the JSON itself and asks the model only where there is a choice: the tool
name, each argument value (allowed strings and enums through a token trie, numbers digit by digit
within their bounds, booleans, free strings up to a length), and which optional arguments to
give. Whatever the model prefers, the result is a parsed call that validates against the tool's
schema. Works on numpy logits from any :class:`TokenLM`.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from haltnav_agent.agent.llm.json_numbers import (
    SCALE,
    number_bounds,
    number_complete,
    number_feasible,
)
from haltnav_agent.agent.llm.vocab import BoolMask, TokenTrie, VocabIndex
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import ToolSpec

__all__ = ["CALL_PREFIX", "CALL_SUFFIX", "ConstrainedCall", "SchemaDecoder", "TokenLM"]

CALL_PREFIX = '<tool_call>\n{"name": "'
CALL_SUFFIX = "}\n</tool_call>"
_TAG = re.compile(r"</?tool_call>|</?tool_response>|<tools>|</tools>")


class TokenLM(Protocol):
    """A language model fed token by token (keeping its own cache)."""

    def feed(self, ids: Sequence[int]) -> npt.NDArray[np.floating[Any]]:
        """Append ``ids`` and return the logits of the next token."""
        ...


@dataclass(frozen=True)
class ConstrainedCall:
    """A tool call produced by constrained decoding.

    Attributes:
        status: ``"ok"`` (the decoder raises rather than return a bad call).
        name: The chosen tool.
        arguments: The arguments, valid against the tool's schema.
        text: The text the model was made to write.
        tokens: Tokens appended after the prompt (forced and chosen).
        choices: Tokens where the model actually chose among several.
    """

    status: str
    name: str
    arguments: dict[str, Any]
    text: str
    tokens: int
    choices: int


class SchemaDecoder:
    """Drives a :class:`TokenLM` through one constrained tool call.

    Args:
        lm: The model (a fresh cache per call).
        vocab: Its vocabulary index.
        temperature: 0 for greedy; otherwise softmax sampling over the allowed tokens.
        rng: Random generator for sampling.
        max_string_chars: Length cap of free strings without ``maxLength``.
        max_string_tokens: Token cap of one free string.
        max_array_items: Item cap of arrays without a smaller ``maxItems``.
        max_depth: Nesting limit of objects and arrays.
    """

    def __init__(
        self,
        lm: TokenLM,
        vocab: VocabIndex,
        *,
        temperature: float = 0.0,
        rng: np.random.Generator | None = None,
        max_string_chars: int = 120,
        max_string_tokens: int = 48,
        max_array_items: int = 4,
        max_depth: int = 6,
    ) -> None:
        self.lm, self.vocab = lm, vocab
        self.temperature = temperature
        self.rng = rng or np.random.default_rng(0)
        self.max_string_chars = max_string_chars
        self.max_string_tokens = max_string_tokens
        self.max_array_items = max_array_items
        self.max_depth = max_depth
        self._pending: list[int] = []
        self._logits: npt.NDArray[np.floating[Any]] | None = None
        self._out: list[int] = []
        self._choices = 0
        self._allowed: Mapping[str, Sequence[str]] = {}
        self._defs: Mapping[str, Any] = {}

    # ---- the call ----

    def tool_call(
        self,
        prompt_ids: Sequence[int],
        tools: Sequence[ToolSpec],
        *,
        allowed_values: Mapping[str, Sequence[str]] | None = None,
        tool_choice: str = "auto",
    ) -> ConstrainedCall:
        """Generate one call to one of ``tools`` after the prompt.

        Args:
            prompt_ids: The rendered prompt, ending where the assistant turn starts.
            tools: The tools offered.
            allowed_values: Allowed strings per argument name (at any depth): if the argument is
                given, only these values are possible.
            tool_choice: A tool name forces that tool; anything else lets the model choose.

        Raises:
            LLMError: No tools, an unknown forced tool, an empty allowed set for a required
                argument, or a schema the decoder cannot satisfy.
        """
        if not tools:
            raise LLMError("constrained decoding needs at least one tool")
        by_name = {t.name: t for t in tools}
        if tool_choice in by_name:
            names = [tool_choice]
        elif tool_choice in ("auto", "required", "none"):
            names = list(by_name)
        else:
            raise LLMError(f"tool_choice {tool_choice!r} is not one of {', '.join(by_name)}")
        self._pending, self._out, self._choices = list(prompt_ids), [], 0
        self._logits = None
        self._allowed = allowed_values or {}
        self.force(CALL_PREFIX)
        name = self.choose([json.dumps(n, ensure_ascii=False)[1:] for n in names])
        name = json.loads('"' + name)
        spec = by_name[name]
        self._defs = spec.parameters.get("$defs") or spec.parameters.get("definitions") or {}
        self.force(', "arguments": ')
        arguments = self._object(spec.parameters, depth=0)
        self.force(CALL_SUFFIX)
        return ConstrainedCall(
            status="ok",
            name=name,
            arguments=arguments,
            text=self.vocab.decode(self._out),
            tokens=len(self._out),
            choices=self._choices,
        )

    # ---- token plumbing ----

    def force(self, text: str) -> None:
        """Append ``text`` without asking the model."""
        ids = self.vocab.encode(text)
        self._pending.extend(ids)
        self._out.extend(ids)

    def _commit(self, tok: int) -> None:
        self._pending.append(tok)
        self._out.append(tok)

    def _pick(self, allowed: BoolMask | Sequence[int]) -> int:
        """The model's preferred token among ``allowed`` (not yet committed)."""
        if isinstance(allowed, np.ndarray):
            idx = np.flatnonzero(allowed)
        else:
            idx = np.asarray(list(allowed), dtype=np.int64)
        if idx.size == 0:
            raise LLMError("constrained decoding reached a point where no token is allowed")
        if idx.size == 1:
            return int(idx[0])
        if self._pending:
            self._logits = self.lm.feed(self._pending)
            self._pending = []
        assert self._logits is not None
        self._choices += 1
        scores = np.asarray(self._logits, dtype=np.float64)[idx]
        scores = np.where(np.isfinite(scores), scores, -1e30)
        if self.temperature <= 0:
            return int(idx[int(np.argmax(scores))])
        z = (scores - scores.max()) / self.temperature
        p = np.exp(z)
        return int(self.rng.choice(idx, p=p / p.sum()))

    def choose(self, candidates: Sequence[str], *, end_ids: Sequence[int] = ()) -> str:
        """Let the model write one of ``candidates`` (by token trie) and return it.

        ``end_ids`` are tokens that mean "the value ends here"; they resolve a candidate that
        is a prefix of another (``1`` and ``10``) and are never committed.
        """
        node: TokenTrie = self.vocab.trie(tuple(candidates))
        while True:
            if node.value is not None and (not node.children or not end_ids):
                return node.value
            options = list(node.children)
            if node.value is not None:
                options += [t for t in end_ids if t not in node.children]
            tok = self._pick(options)
            if tok not in node.children:
                assert node.value is not None
                return node.value
            self._commit(tok)
            node = node.children[tok]

    # ---- values by schema ----

    def _resolve(self, schema: Any) -> dict[str, Any]:
        if not isinstance(schema, dict):
            return {}
        ref = schema.get("$ref")
        if isinstance(ref, str):
            target = self._defs.get(ref.rsplit("/", 1)[-1])
            if not isinstance(target, dict):
                raise LLMError(f"constrained decoding cannot resolve $ref {ref!r}")
            merged = {k: v for k, v in schema.items() if k != "$ref"}
            return {**self._resolve(target), **merged}
        parts = schema.get("allOf")
        if isinstance(parts, list) and len(parts) == 1:
            merged = {k: v for k, v in schema.items() if k != "allOf"}
            return {**self._resolve(parts[0]), **merged}
        return schema

    def _value(self, schema: Any, key: str | None, depth: int) -> Any:
        if depth > self.max_depth:
            raise LLMError(f"constrained decoding: schema nested deeper than {self.max_depth}")
        s = self._resolve(schema)
        kind = _first_type(s.get("type"))
        if key is not None and key in self._allowed:
            return self._allowed_value(list(self._allowed[key]), kind, key)
        if "const" in s:
            self.force(json.dumps(s["const"], ensure_ascii=False))
            return s["const"]
        if isinstance(s.get("enum"), list) and s["enum"]:
            return self._enum(s["enum"])
        branches = s.get("anyOf") or s.get("oneOf")
        if isinstance(branches, list) and branches:
            resolved = [self._resolve(b) for b in branches]
            concrete = [b for b in resolved if _first_type(b.get("type")) != "null"] or resolved
            values = [v for b in concrete for v in _enum_values(b)]
            if values and all(_enum_values(b) for b in concrete):
                return self._enum(values)
            return self._value(concrete[0], None, depth)
        if kind == "string" or kind is None and not s.get("properties"):
            return self._free_string(s)
        if kind in ("integer", "number"):
            return self._number(s, integer=kind == "integer")
        if kind == "boolean":
            return self.choose(["true", "false"]) == "true"
        if kind == "null":
            self.force("null")
            return None
        if kind == "array":
            return self._array(s, depth)
        return self._object(s, depth + 1)

    def _allowed_value(self, values: list[str], kind: str | None, key: str) -> Any:
        if not values:
            raise LLMError(f"constrained decoding: no allowed values for argument {key!r}")
        if kind in ("integer", "number") and all(_is_number(v) for v in values):
            return self._enum([json.loads(v) for v in values])
        if kind == "boolean" and all(v in ("true", "false") for v in values):
            return self._enum([v == "true" for v in values])
        return self._enum(values)

    def _enum(self, values: Sequence[Any]) -> Any:
        texts = {json.dumps(v, ensure_ascii=False): v for v in values}
        if all(isinstance(v, str) for v in values):
            self.force('"')
            chosen = self.choose([t[1:] for t in texts])
            return texts['"' + chosen]
        return texts[self.choose(list(texts), end_ids=self.vocab.terminators)]

    def _object(self, schema: Mapping[str, Any], depth: int) -> dict[str, Any]:
        """An object: required keys, then a required-set branch, then optional keys.

        A top-level ``oneOf``/``anyOf`` of required-sets ("give exactly one of a or b") gets one
        branch, chosen by the model; the other keys are the model's to give or not. Allowed
        values narrow a key's value but never force the key itself.
        """
        props: Mapping[str, Any] = schema.get("properties") or {}
        required = [k for k in props if k in set(schema.get("required") or [])]
        self.force("{")
        out: dict[str, Any] = {}

        def emit(key: str, *, prefix: bool = True) -> None:
            if prefix:
                self.force(("" if not out else ", ") + json.dumps(key, ensure_ascii=False) + ": ")
            out[key] = self._value(props[key], key, depth)

        for key in required:
            emit(key)
        dropped = self._one_branch(schema, props, out, emit)
        optional = [k for k in props if k not in out and k not in dropped]
        while optional:
            sep = ", " if out else ""
            keys = {sep + json.dumps(k, ensure_ascii=False) + ": ": k for k in optional}
            picked = self.choose([*keys, "}"])
            if picked == "}":
                return out
            key = keys[picked]
            optional.remove(key)
            emit(key, prefix=False)
        self.force("}")
        return out

    def _one_branch(
        self,
        schema: Mapping[str, Any],
        props: Mapping[str, Any],
        out: dict[str, Any],
        emit: Any,
    ) -> set[str]:
        """Satisfy one required-set branch; returns keys the other ``oneOf`` branches own."""
        exclusive = isinstance(schema.get("oneOf"), list)
        branches = [
            [k for k in b["required"] if k in props]
            for b in (schema.get("oneOf") or schema.get("anyOf") or [])
            if isinstance(b, dict) and isinstance(b.get("required"), list)
        ]
        branches = [b for b in branches if b]
        if not branches:
            return set()
        chosen = next((b for b in branches if all(k in out for k in b)), None)
        if chosen is None:
            sep = ", " if out else ""
            openers: dict[str, list[str]] = {}
            for b in branches:
                first = next(k for k in b if k not in out)
                openers.setdefault(sep + json.dumps(first, ensure_ascii=False) + ": ", b)
            picked = self.choose(list(openers))
            chosen = openers[picked]
            emit(next(k for k in chosen if k not in out), prefix=False)
            for key in chosen:
                if key not in out:
                    emit(key)
        if not exclusive:
            return set()
        return {k for b in branches if b is not chosen for k in b if k not in chosen}

    def _array(self, schema: Mapping[str, Any], depth: int) -> list[Any]:
        lo = int(schema.get("minItems") or 0)
        hi = min(int(schema.get("maxItems", self.max_array_items)), max(lo, self.max_array_items))
        if hi <= 0:
            self.force("[]")
            return []
        self.force("[")
        items: list[Any] = []
        # At least one item: an empty "[]" is a choice the model cannot weigh before any item.
        while True:
            items.append(self._value(schema.get("items", {}), None, depth + 1))
            if len(items) >= hi:
                break
            if len(items) < lo:
                self.force(", ")
            elif self.choose([", ", "]"]) == "]":
                return items
        self.force("]")
        return items

    def _free_string(self, schema: Mapping[str, Any]) -> str:
        min_len = max(1, int(schema.get("minLength") or 0))
        max_len = max(min_len, int(schema.get("maxLength") or self.max_string_chars))
        v = self.vocab
        self.force('"')
        toks: list[int] = []
        length = 0
        for _ in range(max(self.max_string_tokens, min_len)):
            room = max_len - length
            if room <= 0:
                break
            allowed = v.string_safe & (v.lengths <= room)
            n = v.close_len
            allowed = allowed | (v.closing & (n <= room) & (length + n >= min_len))
            while True:
                tok = self._pick(allowed)
                head = v.texts[tok][: n[tok]] if v.closing[tok] else v.texts[tok]
                # A tag inside a value would end the <tool_call> block early for every parser.
                if not _TAG.search(v.decode(toks) + head):
                    break
                allowed = allowed.copy()
                allowed[tok] = False
            if v.closing[tok]:
                # The model ends the string: keep the characters its token had before the
                # quote ('."' -> '.'); what followed the quote is the schema's to write.
                self.force(head + '"')
                return v.decode(toks) + head
            self._commit(tok)
            toks.append(tok)
            length += int(v.lengths[tok])
        self.force('"')
        return v.decode(toks)

    def _number(self, schema: Mapping[str, Any], *, integer: bool) -> int | float:
        """A JSON number within the schema's bounds, written token by token by the model."""
        scale = 1 if integer else SCALE
        lo, hi = number_bounds(schema, scale)
        v = self.vocab
        text = ""
        while True:
            cont = [t for t in v.numeric_ids if number_feasible(text + v.texts[t], lo, hi, scale)]
            done = number_complete(text, lo, hi, scale)
            if done and not cont:
                break
            tok = self._pick(cont + (v.terminators if done else []))
            if tok not in cont:
                break
            self._commit(tok)
            text += v.texts[tok]
        value = json.loads(text)
        return int(value) if integer else value


def _first_type(kind: Any) -> str | None:
    if isinstance(kind, list):
        concrete = [k for k in kind if k != "null"]
        return concrete[0] if concrete else "null"
    return kind if isinstance(kind, str) else None


def _enum_values(schema: Mapping[str, Any]) -> list[Any]:
    if "const" in schema:
        return [schema["const"]]
    return list(schema.get("enum") or [])


def _is_number(text: str) -> bool:
    try:
        return isinstance(json.loads(text), int | float)
    except json.JSONDecodeError:
        return False
