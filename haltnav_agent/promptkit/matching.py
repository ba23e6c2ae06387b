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

import difflib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from typing import Any

from haltnav_agent.errors import UserError
from haltnav_agent.promptkit.diffs import describe_diff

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


def _tokens(text: str) -> list[tuple[str, bool]]:
    """Words, spaces and numbers of ``text`` as ``(text, is_number)``, in order."""
    out: list[tuple[str, bool]] = []
    pos = 0
    for m in _NUMBER.finditer(text):
        out.extend((w, False) for w in _SPACE.split(text[pos : m.start()]) if w)
        out.append((m.group(), True))
        pos = m.end()
    out.extend((w, False) for w in _SPACE.split(text[pos:]) if w)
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
        tol = self.rel_tol
        if isinstance(tol, bool) or not isinstance(tol, int | float) or not 0 <= tol < math.inf:
            raise UserError(f"rel_tol must be a finite number >= 0, not {tol!r}")
        if not isinstance(self.last_digit, int) or isinstance(self.last_digit, bool):
            raise UserError(f"last_digit must be an integer >= 0, not {self.last_digit!r}")
        if self.last_digit < 0:
            raise UserError(f"last_digit must be an integer >= 0, not {self.last_digit!r}")
        for name in ("ignore", "replace"):
            if isinstance(getattr(self, name), str):
                raise UserError(f"{name} takes a tuple of entries, not one string")
        ignore = tuple(self.ignore)
        replace = tuple(tuple(r) if isinstance(r, list | tuple) else (r,) for r in self.replace)
        object.__setattr__(self, "ignore", ignore)
        object.__setattr__(self, "replace", replace)
        if not all(isinstance(p, str) for p in ignore):
            raise UserError(f"ignore paths are strings such as 'data.pose', not {ignore!r}")
        object.__setattr__(self, "_paths", tuple(_parse_path(p) for p in ignore))
        patterns = []
        for item in replace:
            if len(item) != 2 or not all(isinstance(x, str) for x in item):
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

        Both texts go through :meth:`normalise` first. Lines are paired where their words line
        up (numbers masked), then numbers within a pair of lines, so a changed word elsewhere
        still lets the numbers match.
        """
        rec = self.normalise(recorded).splitlines(keepends=True)
        cur = self.normalise(now).splitlines(keepends=True)
        out = list(cur)
        rec_keys = [_NUMBER.sub(_MASK, line) for line in rec]
        cur_keys = [_NUMBER.sub(_MASK, line) for line in cur]
        lines = difflib.SequenceMatcher(None, rec_keys, cur_keys, autojunk=False)
        for op, i1, i2, j1, j2 in lines.get_opcodes():
            if op not in ("equal", "replace"):
                continue
            for i, j in zip(range(i1, i2), range(j1, j2), strict=False):
                if rec[i] != cur[j]:
                    out[j] = self._align_line(rec[i], cur[j], rec_keys[i] == cur_keys[j])
        return "".join(out)

    def _align_line(self, rec: str, cur: str, same_words: bool) -> str:
        if same_words:
            numbers = _NUMBER.findall(rec)
            if len(numbers) == len(_NUMBER.findall(cur)):  # unless the text holds the mask
                it = iter(numbers)

                def pick(m: re.Match[str]) -> str:
                    was = next(it)
                    return was if self.numbers_match(was, m.group()) else m.group()

                return _NUMBER.sub(pick, cur)
        a, b = _tokens(rec), _tokens(cur)
        out = [text for text, _ in b]
        key_a = [_MASK if number else text for text, number in a]
        key_b = [_MASK if number else text for text, number in b]
        words = difflib.SequenceMatcher(None, key_a, key_b, autojunk=False)
        for op, i1, i2, j1, _ in words.get_opcodes():
            if op != "equal":
                continue
            for k in range(i2 - i1):
                (was, number), now = a[i1 + k], b[j1 + k][0]
                if number and self.numbers_match(was, now):
                    out[j1 + k] = was
        return "".join(out)

    def diff(self, recorded: str, now: str, recorded_name: str, now_name: str) -> str:
        """The readable diff of what differs after normalising; empty when they match."""
        if recorded == now:
            return ""
        return describe_diff(
            self.normalise(recorded), self.align(recorded, now), recorded_name, now_name
        )
