"""Levels and ordinals in requests: "the second-floor bathroom", "upstairs", "the other one".

Floors are counted from the lowest level of the map ("the first floor" is its lowest, as in
American use and in maps that number floors from 1); a level named outright ("level 2",
"floor 0") is taken by its name where the map has one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["LevelRef", "parse_level"]

_ORDINALS = {
    "first": 1, "1st": 1, "second": 2, "2nd": 2, "third": 3, "3rd": 3, "fourth": 4, "4th": 4,
    "fifth": 5, "5th": 5, "sixth": 6, "6th": 6, "seventh": 7, "7th": 7, "eighth": 8, "8th": 8,
}  # fmt: skip
_NUMBERS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "zero": 0}
_FLOOR = r"(?:floor|level|storey|story|fl)"
_ORD_RE = re.compile(
    rf"\b(?P<ord>{'|'.join(_ORDINALS)}|ground|top|bottom|lowest|highest|upper|lower|basement)"
    rf"[\s-]*{_FLOOR}\b"
)
_NUM_RE = re.compile(rf"\b{_FLOOR}\s*(?P<num>\d+|{'|'.join(_NUMBERS)})\b")
_REL_RE = re.compile(
    r"\b(?P<rel>upstairs|downstairs|up\s*stairs|down\s*stairs|"
    r"on\s+(?:this|my|the\s+same)\s+(?:floor|level))\b"
)
_OTHER_RE = re.compile(r"\b(?:the\s+)?(?:other|another|different)\b")


@dataclass(frozen=True)
class LevelRef:
    """What a request says about the level and the instance.

    Attributes:
        level: The level asked for, when the request names one the map has.
        phrase: The words that said so ("second floor"), for messages.
        missing: The request names a level the map does not have (``level`` is ``None``).
        other: The request asks for another instance than the one here ("the other ...").
        text: The request with those words removed.
    """

    level: str | None = None
    phrase: str = ""
    missing: bool = False
    other: bool = False
    text: str = ""


def _nth(levels: tuple[str, ...], n: int) -> str | None:
    return levels[n - 1] if 1 <= n <= len(levels) else None


def parse_level(text: str, levels: tuple[str, ...], here_level: str | None = None) -> LevelRef:
    """Read a level or "other" from ``text`` (lower-cased words).

    Args:
        text: The request, lower-cased.
        levels: The map's levels, lowest first.
        here_level: The robot's level, for "upstairs", "downstairs" and "this floor".
    """
    low = text.casefold()
    other = bool(_OTHER_RE.search(low))
    low = _OTHER_RE.sub(" ", low)
    level: str | None = None
    phrase = ""
    found = False
    if mt := _ORD_RE.search(low):
        found, phrase = True, mt.group(0)
        word = mt["ord"]
        if word in ("ground", "bottom", "lowest", "basement", "lower"):
            level = levels[0] if levels else None
        elif word in ("top", "highest", "upper"):
            level = levels[-1] if levels else None
        else:
            level = _nth(levels, _ORDINALS[word])
    elif mt := _NUM_RE.search(low):
        found, phrase = True, mt.group(0)
        raw = mt["num"]
        n = int(raw) if raw.isdigit() else _NUMBERS[raw]
        level = str(n) if str(n) in levels else _nth(levels, n)
    elif (mt := _REL_RE.search(low)) and here_level in levels:
        # "Upstairs" names a level only where there is one; otherwise the word stays in the
        # request for what it says about stairs and lifts.
        i = levels.index(here_level) if here_level is not None else 0
        rel = mt["rel"].replace(" ", "")
        if rel.startswith("up"):
            level = levels[i + 1] if i + 1 < len(levels) else None
        elif rel.startswith("down"):
            level = levels[i - 1] if i >= 1 else None
        else:
            level = here_level
        if level is not None:
            found, phrase = True, mt.group(0)
    if phrase:
        low = low.replace(phrase, " ")
    return LevelRef(level, phrase.strip(), found and level is None, other, " ".join(low.split()))
