"""The commonsense prior: needs, activities and objects to room kinds, name words and objects.

The prior is data (``prior.toml`` beside this module), reviewable and extendable: a user's file
of the same shape is merged with :meth:`Prior.merged`. It is written from general knowledge,
never from a labelled request set (that would be tuning to the test).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.kinds import name_parts, stem
from haltnav_agent.resources import packaged_toml, read_toml

__all__ = [
    "ASK_MIN",
    "KIND_CUE_MIN",
    "Cue",
    "Prior",
    "PriorEntry",
    "default_prior",
    "load_prior",
    "query_stems",
]


ASK_MIN = 0.9
"""How well an entry must serve an object or a kind to be how a person asks for it."""

KIND_CUE_MIN = 0.8
"""How well an entry must serve a kind for a request naming that kind to meet the entry."""

# Words a cue may contain that say nothing on their own ("the facilities", "a break").
_CUE_STOP = frozenset({"the", "a", "an", "to", "my", "of", "i", "me", "some", "for", "in", "on"})


def query_stems(text: str) -> list[str]:
    """The stemmed words of a request (``"Wash my hands"`` -> ``wash``, ``my``, ``hand``)."""
    return [stem(w) for w in name_parts(text.casefold())]


@dataclass(frozen=True)
class PriorEntry:
    """One need or activity.

    Attributes:
        cues: Stemmed cue phrases; the entry applies when every word of one occurs.
        cue_text: The cues as written, for evidence.
        kinds: Room kind -> weight.
        words: Stemmed name word -> weight.
        objects: Object name (case-folded) -> weight.
        asks: How a person asks for the need ("heat my lunch" in "somewhere to heat my lunch").
    """

    cues: tuple[frozenset[str], ...]
    cue_text: tuple[str, ...]
    kinds: Mapping[str, float]
    words: Mapping[str, float]
    objects: Mapping[str, float]
    asks: tuple[str, ...] = ()


@dataclass(frozen=True)
class Cue:
    """A prior entry a request met, and the cue that met it.

    Attributes:
        entry: The entry.
        cue: The cue as written (or the phrase that named a kind, for a kind's cue).
        floor: Kinds the entry weighs below this are left out: a request that names a kind
            meets the entries that kind serves, and only their close substitutes count.
    """

    entry: PriorEntry
    cue: str
    floor: float = 0.0


@dataclass(frozen=True)
class Prior:
    """The prior's entries."""

    entries: tuple[PriorEntry, ...]

    def cues_in(self, stems: list[str]) -> list[Cue]:
        """The entries whose cue occurs in ``stems``, each with its longest cue met."""
        have = set(stems)
        out = []
        for e in self.entries:
            met = [(len(c), t) for c, t in zip(e.cues, e.cue_text, strict=True) if c <= have]
            if met:
                out.append(Cue(e, max(met)[1]))
        return out

    def cues_for_kinds(self, named: Mapping[str, str], met: Sequence[Cue] = ()) -> list[Cue]:
        """Entries a named kind serves well (weight at least :data:`KIND_CUE_MIN`).

        Args:
            named: Kind -> the phrase that named it.
            met: Cues already met; their entries are not repeated.
        """
        seen = {id(c.entry) for c in met}
        out = []
        for e in self.entries:
            hit = [ph for k, ph in named.items() if e.kinds.get(k, 0.0) >= KIND_CUE_MIN]
            if hit and id(e) not in seen:
                out.append(Cue(e, hit[0], KIND_CUE_MIN))
        return out

    def ask_for(self, obj: str | None, kinds: Iterable[str]) -> str | None:
        """How a person asks for what ``obj`` or a room of ``kinds`` serves best, if known.

        The entry that names the object (else the kind) at the highest weight, at least
        :data:`ASK_MIN`, gives its first ask; the object is looked at before the kinds.
        """
        for keys, sort in (((obj.casefold(),) if obj else (), "objects"), (tuple(kinds), "kinds")):
            best: tuple[float, str] = (0.0, "")
            for e in self.entries:
                table = e.objects if sort == "objects" else e.kinds
                w = max((table.get(k, 0.0) for k in keys), default=0.0)
                if e.asks and w > best[0]:
                    best = (w, e.asks[0])
            if best[0] >= ASK_MIN:
                return best[1]
        return None

    def merged(self, other: Prior) -> Prior:
        """This prior with ``other``'s entries added."""
        return Prior(self.entries + other.entries)


def _weights(raw: object, where: str, key: str) -> dict[str, float]:
    if not isinstance(raw, dict):
        raise UserError(f"{where}: {key} must be a table of name = weight")
    out = {}
    for k, v in raw.items():
        if not isinstance(v, int | float) or not 0 < float(v) <= 1:
            raise UserError(f"{where}: {key}.{k} = {v!r}: a weight must be a number in (0, 1]")
        out[str(k)] = float(v)
    return out


def _parse(data: Mapping[str, object], where: str) -> Prior:
    raw_entries = data.get("entry", [])
    if not isinstance(raw_entries, list):
        raise UserError(f"{where}: use [[entry]] tables")
    entries = []
    for i, raw in enumerate(raw_entries):
        at = f"{where}: entry {i + 1}"
        if not isinstance(raw, dict) or not isinstance(raw.get("cues"), list) or not raw["cues"]:
            raise UserError(f"{at}: needs a non-empty list of cues")
        # An object that serves the need names it too ("where's the oven" -> cooking).
        objects_raw = raw.get("objects", {})
        named_objects = list(objects_raw) if isinstance(objects_raw, dict) else []
        cue_text = tuple(dict.fromkeys([*(str(c) for c in raw["cues"]), *named_objects]))
        cues = tuple(frozenset(query_stems(c)) - _CUE_STOP for c in cue_text)
        if not all(cues):
            raise UserError(f"{at}: a cue has no words")
        words = {stem(k): w for k, w in _weights(raw.get("words", {}), at, "words").items()}
        objects = {
            k.casefold(): w for k, w in _weights(raw.get("objects", {}), at, "objects").items()
        }
        asks = raw.get("asks", [])
        if not isinstance(asks, list) or not all(isinstance(a, str) and a.strip() for a in asks):
            raise UserError(f'{at}: asks must be a list of phrases ("heat my lunch")')
        kinds = _weights(raw.get("kinds", {}), at, "kinds")
        entries.append(PriorEntry(cues, cue_text, kinds, words, objects, tuple(asks)))
    return Prior(tuple(entries))


def load_prior(path: str | Path) -> Prior:
    """A prior from a TOML file of ``prior.toml``'s shape.

    Raises:
        UserError: The file cannot be read or is not of that shape (the message names it).
    """
    return _parse(read_toml(path, "prior"), str(path))


@lru_cache(maxsize=1)
def default_prior() -> Prior:
    """The prior shipped with the package."""
    return _parse(packaged_toml("haltnav_agent.grounding", "prior.toml"), "prior.toml")
