"""The lexical evidence source: query words against area names, tags, kinds and objects.

Scores are small integers on purpose (2 for a word the area carries, 1.5 for a synonym of one),
so that ties are exact and an ambiguous goal is reported as such instead of being decided by a
rounding difference. Other evidence sources (priors, route cost) add their own weights beside.
"""

from __future__ import annotations

import re

from haltnav_agent.osmag.kinds import stem
from haltnav_agent.osmag.model import Area
from haltnav_agent.osmag.text import area_kind

__all__ = ["SYNONYMS", "area_words", "normalise", "query_words", "word_evidence"]

_STOP = {
    "the", "a", "an", "to", "me", "take", "go", "goto", "please", "bring", "get", "find",
    "navigate", "drive", "move", "towards", "toward", "room", "of", "my", "i", "want", "need",
    "can", "you", "would", "like", "head", "walk", "into", "at", "is", "where", "there",
    "and", "or", "with", "for", "some", "somewhere", "something", "here", "around", "this",
    "that", "it", "in", "on", "do", "does", "have", "has", "am", "are", "be", "let", "us", "we",
    "our", "your", "nearest", "closest", "just", "s", "d", "ll", "m", "re", "ve", "any", "how",
    "what", "which", "show", "needs", "going", "got",
}  # fmt: skip

SYNONYMS: dict[str, tuple[str, ...]] = {
    "restroom": ("restroom", "toilet", "wc", "bathroom", "lavatory", "washroom"),
    "toilet": ("restroom", "toilet", "wc", "bathroom", "lavatory", "washroom"),
    "bathroom": ("bathroom", "restroom", "toilet", "wc", "shower", "washroom"),
    "loo": ("restroom", "toilet", "wc", "bathroom"),
    "wc": ("restroom", "toilet", "wc", "bathroom"),
    "kitchen": ("kitchen", "kitchenette", "pantry"),
    "kitchenette": ("kitchenette", "kitchen", "pantry"),
    "bedroom": ("bedroom", "bed"),
    "lounge": ("lounge", "living", "sofa"),
    "living": ("living", "lounge", "sofa"),
    "elevator": ("elevator", "lift"),
    "lift": ("elevator", "lift"),
    "stairs": ("stairs", "staircase", "stairwell"),
    "meeting": ("meeting", "conference"),
    "office": ("office", "desk"),
}
"""Words people use for a kind of room, mapped to the words found in names, tags and objects."""

WORD_WEIGHT = 2.0
SYNONYM_WEIGHT = 1.5


def _tokens(text: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", text.casefold())


def normalise(text: str) -> str:
    """Lower-case words joined by single spaces ("Coffee-Machine" -> "coffee machine")."""
    return " ".join(_tokens(text))


def query_words(text: str) -> list[str]:
    """The words of a query that can name something (stop words dropped)."""
    return [w for w in _tokens(text) if w not in _STOP]


def area_words(a: Area) -> set[str]:
    """The words an area answers to: its name, kind, room/amenity tags and objects."""
    words = set(_tokens(a.name or ""))
    words.add(area_kind(a))
    for k in ("room", "amenity", "indoor", "name:en"):
        if k in a.tags:
            words.update(_tokens(a.tags[k]))
    for o in a.objects:
        words.update(_tokens(o))
    return words


def word_evidence(words: list[str], a: Area) -> list[tuple[str, str, float]]:
    """``(source, word, weight)`` for each query word the area carries or has a synonym of.

    Words meet by their stems ("teacher's" meets "Teachers", "toilets" meets "toilet").
    """
    aw = {stem(w) for w in area_words(a)}
    out: list[tuple[str, str, float]] = []
    for w in dict.fromkeys(words):
        if stem(w) in aw:
            out.append(("word", w, WORD_WEIGHT))
        elif any(stem(x) in aw for x in SYNONYMS.get(w, (w,))):
            out.append(("synonym", w, SYNONYM_WEIGHT))
    return out
