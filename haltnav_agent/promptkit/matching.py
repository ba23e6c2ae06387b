"""How a replayed request or a rendered prompt is compared with its recording: the normalisers.

Comparing characters makes a cassette break on a dependency's last float bit (a route of
10.85 m printed as ``10.9`` on one install and ``10.8`` on another). A :class:`Matcher` compares
through normalisers instead, as VCR-style tools match requests on chosen parts:

* **Numbers as numbers.** A decimal number (one written with a point or an exponent, such as a
  distance, a cost or a pose) matches a recorded one within ``rel_tol`` of the larger, or within
  ``last_digit`` units of the last printed digit (``10.9`` vs ``10.8``: rounding flipped).
  Integers must match exactly: they are passage and area ids, step counts and hops, where one off
  is a different thing. Numbers glued to letters (``L1``, ``call_3``) are words, not numbers.
* **Ignored fields.** ``ignore`` lists JSON paths into the structured parts of a request, whose
  values are then rendered as ``<ignored>`` on both sides: ``arguments.reason`` (every tool
  call's ``reason`` argument), ``data.pose`` (every tool result's data; compared only with
  ``compare_data``), ``parameters.properties.*.description`` (the tool schemas). ``*`` matches any
  key or list index. A path may start with a tool name to apply to that tool only:
  ``dispatch_snippet.data.evidence``.
* **Replaced text.** ``replace`` lists ``(regex, replacement)`` pairs applied to both rendered
  texts first, for volatile text the structure does not isolate (timestamps, uuids, host names).

Everything else, words above all, is compared exactly, so a changed word of a prompt still fails
with a diff naming it. Numbers that matched are shown as recorded, so a failure's diff shows only
what really differs. ``Matcher.exact()`` compares characters.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from typing import Any

from haltnav_agent.errors import UserError
from haltnav_agent.promptkit.snapshots import describe_diff

__all__ = ["IGNORED", "PARTS", "Matcher"]

PARTS = ("arguments", "data", "parameters")
"""The structured parts of a request that ``ignore`` paths can name."""

IGNORED = "<ignored>"
"""What an ignored value is rendered as."""

# ASCII digits only: '²' or Arabic-Indic digits are text. Not preceded by a word character or a
# point (``L1``, ``call_3``, ``.5`` inside ``1.2.5``), not followed by a digit or ``.digit``.
_NUMBER = re.compile(r"(?<![\w.])-?[0-9]+(?:\.[0-9]+)?(?:[eE][-+]?[0-9]+)?(?!\.?[0-9])")
_SPACE = re.compile(r"(\s+)")
_MASK = "\x00#"


@dataclass(frozen=True)
class _Token:
    text: str
    number: bool

    @property
    def key(self) -> str:
        return _MASK if self.number else self.text


def _tokens(text: str) -> list[_Token]:
    out: list[_Token] = []

    def words(gap: str) -> None:
        out.extend(_Token(w, False) for w in _SPACE.split(gap) if w)

    pos = 0
    for m in _NUMBER.finditer(text):
        words(text[pos : m.start()])
        out.append(_Token(m.group(), True))
        pos = m.end()
    words(text[pos:])
    return out


def _is_decimal(text: str) -> bool:
    return "." in text or "e" in text or "E" in text


@dataclass(frozen=True)
class _Path:
    tool: str | None
    part: str
    keys: tuple[str, ...]


def _parse_path(path: str) -> _Path:
    parts = path.split(".")
    if any(not p for p in parts):
        raise UserError(f"ignore path {path!r} has an empty segment; write e.g. 'data.pose'")
    tool = None
    if parts[0] not in PARTS:
        tool, parts = parts[0], parts[1:]
    if not parts or parts[0] not in PARTS:
        raise UserError(
            f"ignore path {path!r} must start with one of {', '.join(PARTS)} "
            "(optionally after a tool name, e.g. 'get_route.data.cost_m')"
        )
    return _Path(tool, parts[0], tuple(parts[1:]))


def _blank(value: Any, keys: Sequence[str]) -> Any:
    """``value`` with what ``keys`` reaches replaced by :data:`IGNORED` (a copy; no mutation)."""
    if not keys:
        return IGNORED
    head, rest = keys[0], keys[1:]
    if isinstance(value, Mapping):
        return {k: _blank(v, rest) if head in ("*", str(k)) else v for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_blank(v, rest) if head in ("*", str(i)) else v for i, v in enumerate(value)]
    return value


@dataclass(frozen=True)
class Matcher:
    """The normalisers a request or prompt goes through before it is compared.

    Args:
        rel_tol: Relative tolerance of decimal numbers (of the larger magnitude).
        last_digit: Units of the last printed digit two decimals may differ by (of the coarser
            of the two; ``0`` turns the rule off).
        ignore: JSON paths of structured fields rendered as ``<ignored>`` (see the module doc).
        replace: ``(regex, replacement)`` pairs applied to both texts before comparing.

    Raises:
        UserError: A tolerance is negative or not finite, a path does not name a part, or a
            regex does not compile.
    """

    rel_tol: float = 0.02
    last_digit: int = 1
    ignore: tuple[str, ...] = ()
    replace: tuple[tuple[str, str], ...] = ()
    _paths: tuple[_Path, ...] = field(default=(), init=False, repr=False, compare=False)
    _patterns: tuple[tuple[re.Pattern[str], str], ...] = field(
        default=(), init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rel_tol) and self.rel_tol >= 0):
            raise UserError(f"rel_tol must be a finite number >= 0, not {self.rel_tol!r}")
        if isinstance(self.last_digit, bool) or self.last_digit < 0:
            raise UserError(f"last_digit must be an integer >= 0, not {self.last_digit!r}")
        ignore, replace = tuple(self.ignore), tuple(tuple(r) for r in self.replace)
        object.__setattr__(self, "ignore", ignore)
        object.__setattr__(self, "replace", replace)
        object.__setattr__(self, "_paths", tuple(_parse_path(p) for p in ignore))
        patterns = []
        for item in replace:
            if len(item) != 2:
                raise UserError(f"replace entries are (regex, replacement) pairs, not {item!r}")
            try:
                patterns.append((re.compile(item[0]), item[1]))
            except re.error as exc:
                raise UserError(f"replace regex {item[0]!r} does not compile: {exc}") from None
        object.__setattr__(self, "_patterns", tuple(patterns))

    @classmethod
    def exact(cls) -> Matcher:
        """A matcher that compares characters (no tolerance, nothing ignored)."""
        return cls(rel_tol=0.0, last_digit=0)

    def structured(self, part: str, tool: str, value: Any) -> Any:
        """A tool's ``part`` (arguments, data or parameters) with the ignored paths blanked."""
        for p in self._paths:
            if p.part == part and p.tool in (None, tool):
                value = _blank(value, p.keys)
        return value

    def normalise(self, text: str) -> str:
        """``text`` after the ``replace`` rules."""
        for pattern, replacement in self._patterns:
            text = pattern.sub(replacement, text)
        return text

    def numbers_match(self, recorded: str, now: str) -> bool:
        """Whether two number tokens match: integers exactly, decimals within the tolerances."""
        if recorded == now:
            return True
        if not (_is_decimal(recorded) and _is_decimal(now)):
            return False
        try:
            a, b = Decimal(recorded), Decimal(now)
            if not (a.is_finite() and b.is_finite()):
                return False
            diff = abs(a - b)
            if diff <= Decimal(repr(self.rel_tol)) * max(abs(a), abs(b)):
                return True
            coarse = max(int(a.as_tuple().exponent), int(b.as_tuple().exponent))
            return diff <= self.last_digit * Decimal(1).scaleb(coarse)
        except (ArithmeticError, InvalidOperation, ValueError):
            return False

    def align(self, recorded: str, now: str) -> str:
        """``now`` with every number that matches its recorded counterpart written as recorded.

        Both texts go through :meth:`normalise` first. Numbers are paired where the text around
        them lines up, so a changed word elsewhere still lets the numbers match.
        """
        rec, cur = _tokens(self.normalise(recorded)), _tokens(self.normalise(now))
        out = [t.text for t in cur]
        if [t.key for t in rec] == [t.key for t in cur]:
            pairs: Iterable[tuple[int, int]] = zip(range(len(rec)), range(len(cur)), strict=True)
        else:
            import difflib

            matcher = difflib.SequenceMatcher(
                None, [t.key for t in rec], [t.key for t in cur], autojunk=False
            )
            pairs = (
                (i1 + k, j1 + k)
                for op, i1, i2, j1, _ in matcher.get_opcodes()
                if op == "equal"
                for k in range(i2 - i1)
            )
        for i, j in pairs:
            if rec[i].number and self.numbers_match(rec[i].text, cur[j].text):
                out[j] = rec[i].text
        return "".join(out)

    def diff(self, recorded: str, now: str, recorded_name: str, now_name: str) -> str:
        """The readable diff of what differs after normalising; empty when they match."""
        if recorded == now:
            return ""
        return describe_diff(
            self.normalise(recorded), self.align(recorded, now), recorded_name, now_name
        )
