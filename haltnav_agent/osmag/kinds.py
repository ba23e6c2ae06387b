"""Room kinds and aliases: what an area is, read from its tags and its name as buildings write them.

Real names are codes (``E1d-F2-WR``, ``E1-ST-09``, ``Toilet-F2``, ``E1-P2``) and descriptive
maps use words ("Nurses' Station", "Staff Kitchen"). The vocabulary is data
(``kinds.toml`` beside this module, extendable with files of the same shape), so a building's
conventions can be added without code. The order of evidence: the area type (stairs, elevator),
tags, the corridor rule, then the name's phrases, words and codes.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.classify import is_corridor
from haltnav_agent.osmag.model import Area, OsmAGMap
from haltnav_agent.resources import packaged_toml, read_toml

__all__ = [
    "AreaKind",
    "KindSpec",
    "KindTable",
    "area_kinds",
    "classify_kind",
    "default_kinds",
    "load_kinds",
    "name_kind",
    "name_parts",
    "stem",
]

# The shortest kind word a compound may end with ("shop" in "Bookshop"; not "bar" in "crowbar").
_COMPOUND_MIN = 4

ROOM = "room"
"""The kind of an area nothing more is known about (a numbered room, say)."""


@lru_cache(maxsize=1 << 16)
def stem(word: str) -> str:
    """A light stem so plurals and ``-ing`` forms meet (``toilets``, ``charging`` -> ``charg``)."""
    w = word.casefold().replace("'", "").replace("\u2019", "")
    for suf, rep in (("ies", "y"), ("sses", "ss"), ("ing", ""), ("ed", "")):
        if w.endswith(suf) and len(w) - len(suf) >= 3:
            w = w[: len(w) - len(suf)] + rep
            break
    else:
        if w.endswith("s") and not w.endswith("ss") and len(w) > 3:
            w = w[:-1]
    if w.endswith("e") and len(w) > 3:
        w = w[:-1]
    return w


_CAMEL = re.compile(r"(?<=[a-z])(?=[A-Z])")


def name_parts(name: str) -> list[str]:
    """A name split where buildings split codes: ``E1d-F2-WR`` -> ``E1d``, ``F2``, ``WR``."""
    return [p for p in re.split(r"[^0-9A-Za-z\u00c0-\uffff']+", _CAMEL.sub(" ", name)) if p]


@dataclass(frozen=True)
class KindSpec:
    """One kind of room.

    Attributes:
        kind: Its key (``toilet``, ``meeting_room``).
        label: How people say it, for messages.
        words: Name words and phrases, stemmed, each a tuple of stems.
        abbrev: Codes matched as a whole name part, upper-cased.
        tags: ``(key, value)`` tags that make an area this kind.
        generic: Any instance will do (the nearest is taken).
    """

    kind: str
    label: str
    words: tuple[tuple[str, ...], ...]
    abbrev: frozenset[str]
    tags: frozenset[tuple[str, str]]
    generic: bool = False


@dataclass(frozen=True)
class AreaKind:
    """An area's kind and the words it answers to.

    Attributes:
        kind: The kind key, ``room`` when nothing says more.
        source: What said so: ``type``, ``tag``, ``corridor``, ``name``, ``code`` or ``none``.
        detail: The tag, word or code that decided, for people.
        aliases: Words the area answers to besides its name (the kind's words and label,
            a code spelt out).
    """

    kind: str
    source: str
    detail: str = ""
    aliases: frozenset[str] = frozenset()


@dataclass(frozen=True)
class KindTable:
    """The kind vocabulary (see ``kinds.toml``)."""

    specs: Mapping[str, KindSpec]

    def spec(self, kind: str) -> KindSpec | None:
        """The spec of ``kind`` (``None`` for ``room`` and unknown kinds)."""
        return self.specs.get(kind)

    def label(self, kind: str) -> str:
        """How people say ``kind``."""
        s = self.specs.get(kind)
        return s.label if s else kind.replace("_", " ")

    def is_generic(self, kind: str) -> bool:
        """Whether any instance of ``kind`` will do."""
        s = self.specs.get(kind)
        return bool(s and s.generic)

    def kinds_named(self, stems: list[str]) -> dict[str, tuple[int, str]]:
        """Kinds whose words occur in ``stems``: kind -> (phrase length, the phrase).

        A phrase inside a longer one that names another kind does not count ("nurse's office"
        is a first-aid room, not an office). A compound counts by its last part
        ("Bookshop", "photocopier").
        """
        # (spec, phrase, compound?, position) keeps the order a plain scan over the table
        # would find them in, so that equal phrases name the kind the same way.
        found: list[tuple[tuple[int, int, int, int], tuple[int, int, str, str]]] = []
        for i, w in enumerate(stems):
            for si, pi, phrase, kind in self._by_first.get(w, ()):
                n = len(phrase)
                if tuple(stems[i : i + n]) == phrase:
                    found.append(((si, pi, 0, i), (i, i + n, kind, " ".join(phrase))))
            if w in self._single_words:
                continue
            for cut in range(len(w) - 3, _COMPOUND_MIN - 1, -1):
                for si, pi, kind in self._heads.get(w[-cut:], ()):
                    found.append(((si, pi, 1, i), (i, i + 1, kind, w)))
        spans = [span for _, span in sorted(found)]
        out: dict[str, tuple[int, str]] = {}
        for a, b, kind, text in spans:
            inside = any(
                a2 <= a and b <= b2 and (b2 - a2) > (b - a) and k2 != kind
                for a2, b2, k2, _ in spans
            )
            if not inside and (b - a) > out.get(kind, (0, ""))[0]:
                out[kind] = (b - a, text)
        return out

    @cached_property
    def _single_words(self) -> frozenset[str]:
        return frozenset(p[0] for s in self.specs.values() for p in s.words if len(p) == 1)

    @cached_property
    def _by_first(self) -> dict[str, list[tuple[int, int, tuple[str, ...], str]]]:
        out: dict[str, list[tuple[int, int, tuple[str, ...], str]]] = {}
        for si, spec in enumerate(self.specs.values()):
            for pi, phrase in enumerate(spec.words):
                out.setdefault(phrase[0], []).append((si, pi, phrase, spec.kind))
        return out

    @cached_property
    def _heads(self) -> dict[str, list[tuple[int, int, str]]]:
        """One-word phrases a compound may end with -> (spec, phrase, kind) positions."""
        out: dict[str, list[tuple[int, int, str]]] = {}
        for si, spec in enumerate(self.specs.values()):
            for pi, phrase in enumerate(spec.words):
                if len(phrase) == 1 and len(phrase[0]) >= _COMPOUND_MIN:
                    out.setdefault(phrase[0], []).append((si, pi, spec.kind))
        return out

    @cached_property
    def abbreviations(self) -> frozenset[str]:
        """Every code some kind reads (``WC``, ``ST``), upper-cased."""
        return frozenset(a for s in self.specs.values() for a in s.abbrev)

    def compound_modifier(self, word: str) -> str | None:
        """The first part of a stemmed compound that ends in a kind word, else ``None``.

        "bookshop" and "bookstore" both give "book", so that the two names meet on what they
        sell while the kind (a shop) is read from the ending as :meth:`kinds_named` does.
        """
        if word in self._single_words:
            return None
        # Longest ending first: "bookstore" splits at "store", not at a shorter kind word.
        for cut in range(len(word) - 3, _COMPOUND_MIN - 1, -1):
            if word[-cut:] in self._heads:
                return word[:-cut]
        return None

    def merged(self, other: KindTable) -> KindTable:
        """This table with ``other``'s kinds added (its words and tags joined to ours)."""
        specs = dict(self.specs)
        for k, s in other.specs.items():
            old = specs.get(k)
            if old is None:
                specs[k] = s
            else:
                specs[k] = KindSpec(
                    k,
                    s.label or old.label,
                    tuple(dict.fromkeys(old.words + s.words)),
                    old.abbrev | s.abbrev,
                    old.tags | s.tags,
                    s.generic or old.generic,
                )
        return KindTable(specs)


def _parse(data: Mapping[str, object], where: str) -> KindTable:
    specs: dict[str, KindSpec] = {}
    for kind, raw in data.items():
        if not isinstance(raw, dict):
            raise UserError(f"{where}: [{kind}] must be a table with words, abbrev, tags")
        try:
            words = tuple(tuple(stem(w) for w in name_parts(p)) for p in raw.get("words", []))
            tags = frozenset(tuple(t.split("=", 1)) for t in raw.get("tags", []))
            abbrev = frozenset(str(a).upper() for a in raw.get("abbrev", []))
        except (TypeError, AttributeError) as exc:
            raise UserError(f"{where}: [{kind}]: words/abbrev/tags must be lists of text") from exc
        if any(len(t) != 2 for t in tags):
            raise UserError(f"{where}: [{kind}]: each tag must read key=value")
        specs[kind] = KindSpec(
            kind,
            str(raw.get("label", kind.replace("_", " "))),
            tuple(w for w in words if w),
            abbrev,
            frozenset((k.strip(), v.strip().lower()) for k, v in tags),
            bool(raw.get("generic", False)),
        )
    return KindTable(specs)


def load_kinds(path: str | Path) -> KindTable:
    """A kind table from a TOML file of ``kinds.toml``'s shape.

    Raises:
        UserError: The file cannot be read or is not of that shape (the message names it).
    """
    return _parse(read_toml(path, "kinds"), str(path))


@lru_cache(maxsize=1)
def default_kinds() -> KindTable:
    """The kind table shipped with the package."""
    return _parse(packaged_toml("haltnav_agent.osmag", "kinds.toml"), "kinds.toml")


# "MR" is the men's room where the building pairs it with "WR" (women's); elsewhere a meeting
# room. Codes that only the pairing decides are resolved with the map in view.
_PAIRED = {"MR": ("WR", "toilet", "meeting_room")}


def _by_tags(a: Area, table: KindTable) -> tuple[str, str] | None:
    tags = {(k, v.strip().lower()) for k, v in a.tags.items()}
    for s in table.specs.values():
        hit = s.tags & tags
        if hit:
            k, v = sorted(hit)[0]
            return s.kind, f"{k}={v}"
    return None


def _by_name(
    name: str, table: KindTable, codes_seen: frozenset[str]
) -> tuple[str, str, str] | None:
    parts = name_parts(name)
    stems = [stem(p) for p in parts]
    named = table.kinds_named(stems)
    if named:
        # Longest phrase, then the one that ends last (the head noun of "Staff Kitchen").
        def key(k: str) -> tuple[int, int]:
            n, phrase = named[k]
            ph = tuple(phrase.split())
            ends = [i + n for i in range(len(stems) - n + 1) if tuple(stems[i : i + n]) == ph]
            return n, max(ends)

        best = max(named, key=key)
        return best, "name", named[best][1]
    for p in reversed(parts):
        up = p.upper()
        if up in _PAIRED:
            mate, yes, no = _PAIRED[up]
            return (yes if mate in codes_seen else no), "code", p
        for s in table.specs.values():
            if up in s.abbrev:
                return s.kind, "code", p
    return None


def name_kind(name: str, table: KindTable | None = None) -> str:
    """The kind a name alone says (``room`` when it says none): "Staff Kitchen" -> kitchen."""
    named = _by_name(name, table or default_kinds(), frozenset())
    return named[0] if named is not None else ROOM


def _codes(m: OsmAGMap) -> frozenset[str]:
    return frozenset(p.upper() for a in m.areas.values() for p in name_parts(a.name or ""))


def classify_kind(
    a: Area, table: KindTable | None = None, codes_seen: Iterable[str] = ()
) -> AreaKind:
    """The kind of one area; ``codes_seen`` are the map's name parts (for paired codes)."""
    t = table or default_kinds()
    seen = frozenset(codes_seen)
    kind, source, detail = ROOM, "none", ""
    if a.area_type in ("stairs", "elevator"):
        kind, source, detail = a.area_type, "type", a.area_type
    elif (tagged := _by_tags(a, t)) is not None:
        kind, source, detail = tagged[0], "tag", tagged[1]
    elif is_corridor(a):
        kind, source, detail = "corridor", "corridor", a.name or ""
    if source == "none" and a.name:
        named = _by_name(a.name, t, seen)
        if named is not None:
            kind, source, detail = named
    aliases: set[str] = set()
    spec = t.spec(kind)
    if spec is not None:
        aliases.update(" ".join(w) for w in spec.words)
        aliases.add(spec.label)
    return AreaKind(kind, source, detail, frozenset(aliases))


def area_kinds(m: OsmAGMap, table: KindTable | None = None) -> dict[str, AreaKind]:
    """The kind of every area of ``m``, by id."""
    seen = _codes(m)
    return {aid: classify_kind(a, table, seen) for aid, a in m.areas.items()}
