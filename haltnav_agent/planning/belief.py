"""What the robot currently believes about the map, as evidence: who saw what, when, how sure.

The map itself is immutable; observations change the belief. Every belief entry is a piece of
:class:`Evidence` (its source, time, confidence and text, and when it stops being trusted) filed
under one *subject*: a passage (closed, or seen open), a passage pair inside an area (blocked,
or cleared), an area (blocked, or cleared) or an object seen at a place. A subject holds one
entry at a time; a new one replaces it by the merge rule of :func:`supersedes`, which is also
how entries from other robots (a :class:`~haltnav_agent.protocols.BeliefStore`) are folded in.

An entry past its time-to-live is *uncertain*: the planner no longer treats it as a wall but
adds a cost penalty, so a long enough detour is worth a look (see ``belief.toml``).

Every change is recorded in ``history``, and the whole state round-trips through a plain dict
(JSON-safe, :meth:`BeliefState.to_dict`) and through osmAG tags
(:mod:`haltnav_agent.planning.belief_tags`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, TypedDict, Unpack, get_args

from haltnav_agent.errors import UserError
from haltnav_agent.types import (
    BLOCK_KINDS,
    ENTRY_KINDS,
    SOURCE_WORDS,
    SOURCES,
    VERBS,
    Entry,
    EntryKind,
    Evidence,
    PairKey,
    Source,
    StoreBatch,
    finite_value,
    object_key,
    pair_key,
    pair_of,
    text_value,
)

__all__ = [
    "BLOCK_KINDS",
    "ENTRY_KINDS",
    "SOURCES",
    "SOURCE_WORDS",
    "VERBS",
    "BeliefEvent",
    "BeliefPolicy",
    "BeliefState",
    "Blocked",
    "How",
    "Entry",
    "EntryKind",
    "Evidence",
    "PairKey",
    "Source",
    "StoreBatch",
    "object_key",
    "pair_key",
    "supersedes",
]

EventKind = Literal[
    "close_passage",
    "open_passage",
    "block_pair",
    "unblock_pair",
    "block_area",
    "unblock_area",
    "reset",
    "see_object",
    "expire",
    "merge",
]
# A loaded log is checked against the type itself, so the two cannot drift apart.
_EVENT_KINDS: tuple[str, ...] = get_args(EventKind)
_EVENT_OF: dict[str, EventKind] = {
    "passage_closed": "close_passage",
    "passage_open": "open_passage",
    "pair_blocked": "block_pair",
    "pair_open": "unblock_pair",
    "area_blocked": "block_area",
    "area_open": "unblock_area",
    "object_seen": "see_object",
}

_POLES: dict[str, tuple[EntryKind, ...]] = {
    "passage": ("passage_closed", "passage_open"),
    "pair": ("pair_blocked", "pair_open"),
    "area": ("area_blocked", "area_open"),
    "object": ("object_seen",),
}
Blocked = Evidence
"""The name earlier versions used for the evidence behind a block."""

_TIE_S = 1e-6  # evidence times closer than this are the same observation


def supersedes(new: Evidence, old: Evidence) -> bool:
    """The merge rule: whether ``new`` evidence replaces ``old`` for the same subject.

    1. Evidence beats the map: a ``map`` entry (the file's prior) gives way to any other source
       and never replaces one.
    2. Otherwise the later observation wins.
    3. For the same observation time, the higher confidence wins; at equal confidence the
       earlier expiry wins (that is how ``expire`` marks travel between robots).
    4. Anything else keeps ``old``, so merging the same entry twice changes nothing.
    """
    if (new.source == "map") != (old.source == "map"):
        return old.source == "map"
    if abs(new.at - old.at) > _TIE_S:
        return new.at > old.at
    if new.confidence != old.confidence:
        return new.confidence > old.confidence
    inf = math.inf
    return (new.expires if new.expires is not None else inf) < (
        old.expires if old.expires is not None else inf
    )


class How(TypedDict, total=False):
    """Where an update's evidence came from and how sure it is (see :class:`Evidence`)."""

    source: str
    confidence: float


@dataclass(frozen=True)
class BeliefPolicy:
    """How long entries are trusted and what an uncertain one costs (see ``belief.toml``).

    Attributes:
        ttl_s: Seconds of trust per entry kind (None: until cleared).
        ttl_by_source_s: Per source, overriding ``ttl_s`` for every kind.
        uncertain_penalty_m: Metres added to a route through an uncertain entry.
    """

    ttl_s: Mapping[str, float | None]
    ttl_by_source_s: Mapping[str, float | None] = field(default_factory=dict)
    uncertain_penalty_m: float = 3.0

    def ttl(self, kind: str, source: str) -> float | None:
        """Seconds an entry of ``kind`` from ``source`` is trusted; None: until cleared."""
        if source in self.ttl_by_source_s:
            return self.ttl_by_source_s[source]
        return self.ttl_s.get(kind)  # a lifted block (pair_open, area_open) never expires

    @classmethod
    def load(cls, path: str | Path | None = None) -> BeliefPolicy:
        """The packaged policy, with the keys of the TOML file at ``path`` (if any) over it.

        Raises:
            UserError: The file cannot be read, or a key or value is not one this knows.
        """
        from haltnav_agent.resources import packaged_toml, read_toml

        data = packaged_toml("haltnav_agent.planning", "belief.toml")
        if path is not None:
            user = read_toml(path, "belief policy")
            for k, v in user.items():
                data[k] = {**data.get(k, {}), **v} if isinstance(v, dict) else v
        where = f" in {path}" if path is not None else ""
        unknown = set(data) - {"ttl_s", "ttl_by_source_s", "uncertain_penalty_m"}
        if unknown:
            raise UserError(f"unknown belief policy key(s){where}: {', '.join(sorted(unknown))}")
        kinds = set(ENTRY_KINDS) - {"pair_open", "area_open"}
        ttl = {k: _ttl(v, f"ttl_s.{k}{where}") for k, v in data.get("ttl_s", {}).items()}
        by_src = {
            k: _ttl(v, f"ttl_by_source_s.{k}{where}")
            for k, v in data.get("ttl_by_source_s", {}).items()
        }
        bad = (set(ttl) - kinds) | (set(by_src) - set(SOURCES))
        if bad:
            raise UserError(
                f"unknown belief policy name(s){where}: {', '.join(sorted(bad))}; kinds are "
                f"{', '.join(sorted(kinds))}, sources {', '.join(SOURCES)}"
            )
        pen = data.get("uncertain_penalty_m", 3.0)
        if isinstance(pen, bool) or not isinstance(pen, int | float) or not 0 <= pen < math.inf:
            raise UserError(f"uncertain_penalty_m{where} must be a number >= 0, not {pen!r}")
        return cls(ttl, by_src, float(pen))


def _ttl(value: Any, what: str) -> float | None:
    if value == "never":
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise UserError(f'belief policy {what} must be seconds >= 0 or "never", not {value!r}')
    return float(value)


_DEFAULT_POLICY: BeliefPolicy | None = None


def default_policy() -> BeliefPolicy:
    """The packaged :class:`BeliefPolicy` (read once)."""
    global _DEFAULT_POLICY
    if _DEFAULT_POLICY is None:
        _DEFAULT_POLICY = BeliefPolicy.load()
    return _DEFAULT_POLICY


@dataclass(frozen=True)
class BeliefEvent:
    """One change of belief.

    Attributes:
        kind: What changed.
        target: The passage or area id, ``"area|p1|p2"`` for a pair, ``"area|name"`` for an
            object.
        reason: The reason given.
        at: Unix time.
    """

    kind: EventKind
    target: str
    reason: str
    at: float


@dataclass
class BeliefState:
    """Belief entries by subject, with a history of updates.

    Mutate it through the :class:`~haltnav_agent.planning.planner.Planner` methods so that the
    planner's search arrays stay in step; the methods here only keep the record.

    Attributes:
        closed: Passage id to the evidence that it is closed.
        blocked_pairs: Pair key to the evidence that moving between those two doors is blocked.
        blocked_areas: Area id to the evidence that it is impassable.
        seen_open: Passage id to the evidence that it was open (the last pass or reopening).
        objects: ``"area|name"`` to where the object was seen (``Evidence.where``).
        cleared: ``"pair:area|p1|p2"`` or ``"area:id"`` to the evidence that a block was lifted
            (kept so an older block from another robot cannot come back).
        history: Every update, oldest first.
        policy: Time-to-live per kind and the uncertain penalty (not saved).
        sink: Called with every entry recorded here (a store's writer); not for merged ones.
    """

    closed: dict[str, Evidence] = field(default_factory=dict)
    blocked_pairs: dict[PairKey, Evidence] = field(default_factory=dict)
    blocked_areas: dict[str, Evidence] = field(default_factory=dict)
    seen_open: dict[str, Evidence] = field(default_factory=dict)
    objects: dict[str, Evidence] = field(default_factory=dict)
    cleared: dict[str, Evidence] = field(default_factory=dict)
    history: list[BeliefEvent] = field(default_factory=list)
    policy: BeliefPolicy = field(default_factory=default_policy, compare=False, repr=False)
    sink: Callable[[Entry], None] | None = field(default=None, compare=False, repr=False)

    # ---- recording -----------------------------------------------------------------------------

    def _evidence(
        self,
        kind: EntryKind,
        reason: str,
        at: float | None,
        source: str,
        confidence: float,
        where: tuple[float, float, int] | None = None,
    ) -> Evidence:
        ts = time.time() if at is None else at
        if isinstance(ts, bool) or not isinstance(ts, int | float) or not math.isfinite(ts):
            # A NaN here would be saved as bare NaN, which strict JSON readers refuse.
            raise UserError(f"belief update time must be a finite number, not {ts!r}")
        if source not in SOURCES:
            raise UserError(f"unknown evidence source {source!r}; use one of {', '.join(SOURCES)}")
        if isinstance(confidence, bool) or not 0.0 <= confidence <= 1.0:
            raise UserError(f"evidence confidence must be in [0, 1], not {confidence!r}")
        ttl = self.policy.ttl(kind, source)
        return Evidence(
            reason, float(ts), source, float(confidence), None if ttl is None else ts + ttl, where
        )

    def record(self, entry: Entry) -> None:
        """File an observation made here (it always replaces the subject's entry) and log it."""
        self._put(entry)
        self.history.append(
            BeliefEvent(
                _EVENT_OF[entry.kind], entry.target, entry.evidence.reason, entry.evidence.at
            )
        )
        if self.sink is not None:
            self.sink(entry)

    def merge(self, entry: Entry) -> bool:
        """Fold in an entry from elsewhere by :func:`supersedes`; True if it changed the belief."""
        cur = self.current(entry.kind, entry.target)
        if cur is not None and not supersedes(entry.evidence, cur.evidence):
            return False
        if cur == entry:
            return False
        self._put(entry)
        self.history.append(
            BeliefEvent("merge", entry.subject, entry.evidence.reason, entry.evidence.at)
        )
        return True

    def current(self, kind: str, target: str) -> Entry | None:
        """The entry now filed for the subject of ``kind`` (of either polarity) and ``target``."""
        for k in _POLES[kind.split("_")[0]]:
            d, key = self._slot(k, target)
            if key in d:
                return Entry(k, target, d[key])
        return None

    def _slot(self, kind: str, target: str) -> tuple[dict[Any, Evidence], Any]:
        if kind == "passage_closed":
            return self.closed, target
        if kind == "passage_open":
            return self.seen_open, target
        if kind == "pair_blocked":
            return self.blocked_pairs, pair_of(target)
        if kind == "area_blocked":
            return self.blocked_areas, target
        if kind == "pair_open":
            return self.cleared, "pair:" + "|".join(pair_of(target))
        if kind == "area_open":
            return self.cleared, f"area:{target}"
        return self.objects, target

    def _put(self, entry: Entry) -> None:
        for kind in _POLES[entry.kind.split("_")[0]]:
            d, key = self._slot(kind, entry.target)
            if kind == entry.kind:
                d[key] = entry.evidence
            else:
                d.pop(key, None)

    def note(
        self,
        kind: EntryKind,
        target: str,
        reason: str = "",
        at: float | None = None,
        **how: Unpack[How],
    ) -> bool:
        """Record an observation of ``kind`` about ``target``; True if it changed the subject.

        ``how`` is the evidence's ``source`` (default ``"operator"``) and ``confidence``.
        """
        before = self.current(kind, target)
        ev = self._evidence(
            kind, reason, at, how.get("source", "operator"), how.get("confidence", 1.0)
        )
        self.record(Entry(kind, target, ev))
        return before is not None and before.kind != kind

    def close_passage(
        self, pid: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> None:
        """Record that passage ``pid`` is closed (``how``: see :meth:`note`)."""
        self.note("passage_closed", pid, reason, at, **how)

    def open_passage(
        self, pid: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> bool:
        """Record that ``pid`` is open (reopened, or passed); False if it was not closed."""
        return self.note("passage_open", pid, reason, at, **how)

    def block_pair(
        self, key: PairKey, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> None:
        """Record that the pair ``key`` cannot be traversed."""
        self.note("pair_blocked", "|".join(key), reason, at, **how)

    def unblock_pair(
        self, key: PairKey, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> bool:
        """Record that the pair ``key`` is passable again; False if it was not blocked."""
        return self.note("pair_open", "|".join(key), reason, at, **how)

    def block_area(
        self, aid: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> None:
        """Record that area ``aid`` is impassable."""
        self.note("area_blocked", aid, reason, at, **how)

    def unblock_area(
        self, aid: str, reason: str = "", at: float | None = None, **how: Unpack[How]
    ) -> bool:
        """Record that area ``aid`` is passable again; False if it was not blocked."""
        return self.note("area_open", aid, reason, at, **how)

    def see_object(
        self,
        name: str,
        area: str,
        x: float,
        y: float,
        level: int,
        *,
        source: str = "detector",
        evidence: str = "",
        confidence: float = 1.0,
        at: float | None = None,
    ) -> Entry:
        """Record that an object called ``name`` was seen at ``(x, y)`` on ``level`` in ``area``.

        Raises:
            UserError: A coordinate is not finite, or the name or time is bad.
        """
        if not isinstance(name, str) or not name.strip():
            raise UserError(f"object name {name!r} must be non-empty text")
        for v in (x, y):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise UserError(f"object {name!r}: coordinates must be finite numbers, not {v!r}")
        where = (float(x), float(y), int(level))
        ev = self._evidence("object_seen", evidence, at, source, confidence, where)
        entry = Entry("object_seen", object_key(area, name), ev)
        self.record(entry)
        return entry

    def clear(self, reason: str = "", at: float | None = None) -> None:
        """Forget every entry, locally (the history keeps a ``reset`` event)."""
        ts = self._evidence("passage_open", reason, at, "operator", 1.0).at
        self.history.append(BeliefEvent("reset", "*", reason, ts))
        for d in (self.closed, self.blocked_pairs, self.blocked_areas, self.seen_open):
            d.clear()
        self.objects.clear()
        self.cleared.clear()

    def expire(self, older_than_s: float, now: float | None = None) -> list[Entry]:
        """Mark entries observed ``older_than_s`` or more before ``now`` uncertain from ``now``.

        Returns the entries as marked (a store writes them so other robots see the marks too).
        Map entries are the file's prior, not observations, and are left alone.
        """
        t = time.time() if now is None else now
        out = []
        for e in self.entries():
            ev = e.evidence
            if ev.source == "map" or ev.at > t - older_than_s or ev.uncertain(t):
                continue
            marked = Entry(e.kind, e.target, replace(ev, expires=t))
            self._put(marked)
            out.append(marked)
        if out:
            self.history.append(BeliefEvent("expire", "*", f"older than {older_than_s:g} s", t))
        return out

    def copy(self) -> BeliefState:
        """A copy of the entries (an empty history, no sink): for trying updates out."""
        return BeliefState(
            dict(self.closed),
            dict(self.blocked_pairs),
            dict(self.blocked_areas),
            dict(self.seen_open),
            dict(self.objects),
            dict(self.cleared),
            policy=self.policy,
        )

    def entries(self) -> list[Entry]:
        """Every entry, as flat records (closures first, then pairs, areas, objects)."""
        out = [Entry("passage_closed", k, v) for k, v in self.closed.items()]
        out += [Entry("passage_open", k, v) for k, v in self.seen_open.items()]
        out += [Entry("pair_blocked", "|".join(k), v) for k, v in self.blocked_pairs.items()]
        out += [Entry("area_blocked", k, v) for k, v in self.blocked_areas.items()]
        for k, v in self.cleared.items():
            subject, target = k.split(":", 1)
            out.append(Entry("pair_open" if subject == "pair" else "area_open", target, v))
        out += [Entry("object_seen", k, v) for k, v in self.objects.items()]
        return out

    def next_expiry(self) -> float:
        """The earliest time a trusted block becomes uncertain (``inf`` if none will)."""
        times = [
            ev.expires
            for d in (self.closed, self.blocked_pairs, self.blocked_areas)
            for ev in d.values()
            if ev.expires is not None
        ]
        return min(times, default=math.inf)

    # ---- persistence -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (see :meth:`from_dict`); entries keep every field."""

        def blk(e: Entry) -> dict[str, Any]:
            d = e.to_dict()
            del d["kind"], d["target"]
            return d

        def section(kind: str) -> dict[str, Any]:
            return {e.target: blk(e) for e in self.entries() if e.kind == kind}

        return {
            "version": 2,
            "closed": section("passage_closed"),
            "seen_open": section("passage_open"),
            "blocked_pairs": [
                {"area": k[0], "p1": k[1], "p2": k[2], **blk(Entry("pair_blocked", "", v))}
                for k, v in self.blocked_pairs.items()
            ],
            "blocked_areas": section("area_blocked"),
            "cleared": [
                e.to_dict() for e in self.entries() if e.kind in ("pair_open", "area_open")
            ],
            "objects": section("object_seen"),
            "history": [
                {"kind": e.kind, "target": e.target, "reason": e.reason, "at": e.at}
                for e in self.history
            ],
        }

    @classmethod
    def from_dict(cls, data: Any, policy: BeliefPolicy | None = None) -> BeliefState:
        """Rebuild a state saved with :meth:`to_dict` (this version's, or version 1's).

        Raises:
            UserError: ``data`` is not a saved belief state.
        """
        try:
            if not isinstance(data, dict) or data.get("version") not in (1, 2):
                raise ValueError("missing or unsupported version")
            state = cls(policy=policy or default_policy())

            def put(kind: str, target: str, d: dict[str, Any]) -> None:
                state._put(Entry.from_dict({**d, "kind": kind, "target": target}))

            for k, v in _dict(data, "closed").items():
                put("passage_closed", str(k), v)
            for k, v in _dict(data, "seen_open").items():
                put("passage_open", str(k), v)
            for d in _list(data, "blocked_pairs"):
                put("pair_blocked", "|".join(pair_key(d["area"], d["p1"], d["p2"])), d)
            for k, v in _dict(data, "blocked_areas").items():
                put("area_blocked", str(k), v)
            for d in _list(data, "cleared"):
                if d.get("kind") not in ("pair_open", "area_open"):
                    raise ValueError(f"a cleared entry has kind {d.get('kind')!r}")
                state._put(Entry.from_dict(d))
            for k, v in _dict(data, "objects").items():
                if "where" not in v:
                    raise ValueError(f"object {k!r} has no position")
                put("object_seen", str(k), v)
            for e in _list(data, "history"):
                if e.get("kind") not in _EVENT_KINDS:
                    raise ValueError(f"unknown history event {e.get('kind')!r}")
                state.history.append(
                    BeliefEvent(
                        e["kind"],
                        text_value(e["target"]),
                        text_value(e["reason"]),
                        finite_value(e["at"]),
                    )
                )
            return state
        except (
            ValueError,
            KeyError,
            TypeError,
            AttributeError,
            OverflowError,
            RecursionError,
        ) as exc:
            raise UserError(f"not a saved belief state: {exc}") from None


def _dict(data: dict[str, Any], key: str) -> dict[str, Any]:
    v = data.get(key, {})
    if not isinstance(v, dict):
        raise ValueError(f"{key} must be an object")
    return v


def _list(data: dict[str, Any], key: str) -> list[Any]:
    v = data.get(key, [])
    if not isinstance(v, list):
        raise ValueError(f"{key} must be a list")
    return v
