"""The lexical evidence source: query words against area names, tags, kinds and objects.

Scores are small integers on purpose (2 for a word the area carries, 1.5 for a synonym of one),
so that ties are exact and an ambiguous goal is reported as such instead of being decided by a
rounding difference. Other evidence sources (priors, route cost) add their own weights beside.
"""

from __future__ import annotations

import re
from functools import lru_cache

from haltnav_agent.osmag.kinds import KindTable, default_kinds, name_parts, stem
from haltnav_agent.osmag.model import Area
from haltnav_agent.osmag.text import area_kind

__all__ = ["SYNONYMS", "area_words", "normalise", "query_words", "root", "word_evidence"]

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
    # Titles that differ between countries or buildings.
    "main": ("main", "master"),
    "master": ("master", "main"),
    "principal": ("principal", "head"),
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


# Endings of agent nouns and derived forms ("counsellor", "printer", "florist", "payment");
# what is left must be long enough to say something on its own.
_DERIVED = ("ment", "ist", "ian", "ion", "or", "er")
_ROOT_MIN = 5


@lru_cache(maxsize=1 << 16)
def root(word: str) -> str:
    """A stem with one derivational ending dropped: "counsellor" and "counselling" -> "counsel".

    Only for a second look after the plain stems failed to meet; a root shorter than five
    letters is not shortened ("water" stays "water").
    """
    s = stem(word)
    for suf in _DERIVED:
        if s.endswith(suf) and len(s) - len(suf) >= _ROOT_MIN:
            s = s[: -len(suf)]
            break
    if len(s) > _ROOT_MIN and s[-1] == s[-2] and s[-1] not in "aeiou":
        s = s[:-1]
    return s


def _acronyms(words: list[str]) -> dict[str, str]:
    """Initials of two or three consecutive words: "human resources" -> ``{"HR": ...}``."""
    out = {}
    for n in (2, 3):
        for i in range(len(words) - n + 1):
            run = words[i : i + n]
            if all(len(w) >= 3 and w.isalpha() for w in run):
                out["".join(w[0] for w in run).upper()] = " ".join(run)
    return out


def word_evidence(
    words: list[str], a: Area, table: KindTable | None = None
) -> list[tuple[str, str, float]]:
    """``(source, word, weight)`` for each query word the area carries or has a synonym of.

    Words meet by their stems ("teacher's" meets "Teachers", "toilets" meets "toilet"); failing
    that, by the first part of a compound ending in a kind word ("bookshop" meets "Bookstore"),
    by a root ("counsellor" meets "Counselling") or by initials ("human resources" meets "HR
    Office"; never a code the kind table reads, such as "ST").
    """
    t = table or default_kinds()
    aw = {stem(w) for w in area_words(a)}
    parts = {m for w in aw if (m := t.compound_modifier(w))}
    roots = {root(w) for w in aw}
    codes = {
        p for p in name_parts(a.name or "") if p.isalpha() and p.isupper() and 2 <= len(p) <= 3
    } - t.abbreviations
    out: list[tuple[str, str, float]] = []
    for w in dict.fromkeys(words):
        sw = stem(w)
        mod = t.compound_modifier(sw)
        if sw in aw:
            out.append(("word", w, WORD_WEIGHT))
        elif any(stem(x) in aw for x in SYNONYMS.get(w, (w,))):
            out.append(("synonym", w, SYNONYM_WEIGHT))
        elif sw in parts or (mod is not None and (mod in aw or mod in parts)):
            out.append(("word", w, WORD_WEIGHT))
        elif len(sw) >= _ROOT_MIN and root(w) in roots:
            out.append(("form", w, SYNONYM_WEIGHT))
    for code, phrase in _acronyms(words).items():
        if code in codes:
            out.append(("initials", f"{phrase} -> {code}", WORD_WEIGHT))
    return out
