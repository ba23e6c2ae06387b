"""What the robot currently believes about the map: closed doors, blocked pairs, blocked areas.

The map itself is immutable; a halt changes the belief. Every change is recorded in ``history``
so a run can be replayed or explained, and the whole state round-trips through a plain dict
(JSON-safe) for saving.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from haltnav_agent.errors import UserError

__all__ = ["BeliefEvent", "BeliefState", "Blocked", "PairKey", "SeenObject", "pair_key"]

PairKey = tuple[str, str, str]
"""``(area, passage, passage)`` with the two passages in sorted order."""

EventKind = Literal[
    "close_passage",
    "open_passage",
    "block_pair",
    "unblock_pair",
    "block_area",
    "unblock_area",
    "see_object",
    "reset",
]
# A loaded log is checked against the type itself, so the two cannot drift apart.
_EVENT_KINDS: tuple[str, ...] = get_args(EventKind)


def pair_key(area: str, p1: str, p2: str) -> PairKey:
    """The canonical key of an (undirected) passage pair inside an area."""
    a, b = sorted((p1, p2))
    return (area, a, b)


@dataclass(frozen=True)
class Blocked:
    """Why something is closed, and since when.

    Attributes:
        reason: Free text, e.g. ``"halted: person in doorway"``.
        at: Unix time of the update.
        source: ``"belief"`` (an update) or ``"map"`` (closed in the file).
    """

    reason: str
    at: float
    source: Literal["belief", "map"] = "belief"


@dataclass(frozen=True)
class BeliefEvent:
    """One change of belief.

    Attributes:
        kind: What changed.
        target: The passage or area id, or ``"area|p1|p2"`` for a pair.
        reason: The reason given.
        at: Unix time.
    """

    kind: EventKind
    target: str
    reason: str
    at: float


@dataclass(frozen=True)
class SeenObject:
    """An object the robot found, where and how.

    Attributes:
        name: The object.
        area: The area it is in.
        x: Metres east.
        y: Metres north.
        level: Its floor.
        source: What saw it (``detector``).
        evidence: How it was seen, for people.
        confidence: 0..1.
        at: Unix time.
    """

    name: str
    area: str
    x: float
    y: float
    level: int
    source: str = "detector"
    evidence: str = ""
    confidence: float = 1.0
    at: float = 0.0


@dataclass
class BeliefState:
    """Closed passages, blocked passage pairs and blocked areas, with a history of updates.

    Mutate it through the :class:`~haltnav_agent.planning.planner.Planner` methods so that the
    planner's search arrays stay in step; the methods here only keep the record.

    Attributes:
        closed: Passage id to why it is closed.
        blocked_pairs: Pair key to why moving between those two doors inside the area is blocked.
        blocked_areas: Area id to why it is impassable.
        history: Every update, oldest first.
        objects: Objects found, oldest first (a later sighting of the same name in the same area
            replaces the earlier one).
    """

    closed: dict[str, Blocked] = field(default_factory=dict)
    blocked_pairs: dict[PairKey, Blocked] = field(default_factory=dict)
    blocked_areas: dict[str, Blocked] = field(default_factory=dict)
    history: list[BeliefEvent] = field(default_factory=list)
    objects: list[SeenObject] = field(default_factory=list)

    def _log(self, kind: EventKind, target: str, reason: str, at: float | None) -> float:
        ts = time.time() if at is None else at
        if isinstance(ts, bool) or not isinstance(ts, int | float) or not math.isfinite(ts):
            # A NaN here would be saved as bare NaN, which strict JSON readers refuse.
            raise UserError(f"belief update time must be a finite number, not {ts!r}")
        self.history.append(BeliefEvent(kind, target, reason, ts))
        return ts

    def close_passage(self, pid: str, reason: str = "", at: float | None = None) -> None:
        """Record that passage ``pid`` is closed."""
        self.closed[pid] = Blocked(reason, self._log("close_passage", pid, reason, at))

    def open_passage(self, pid: str, reason: str = "", at: float | None = None) -> bool:
        """Record that ``pid`` is open again; False if it was not closed."""
        self._log("open_passage", pid, reason, at)
        return self.closed.pop(pid, None) is not None

    def block_pair(self, key: PairKey, reason: str = "", at: float | None = None) -> None:
        """Record that the pair ``key`` cannot be traversed."""
        self.blocked_pairs[key] = Blocked(
            reason, self._log("block_pair", "|".join(key), reason, at)
        )

    def unblock_pair(self, key: PairKey, reason: str = "", at: float | None = None) -> bool:
        """Record that the pair ``key`` is passable again; False if it was not blocked."""
        self._log("unblock_pair", "|".join(key), reason, at)
        return self.blocked_pairs.pop(key, None) is not None

    def block_area(self, aid: str, reason: str = "", at: float | None = None) -> None:
        """Record that area ``aid`` is impassable."""
        self.blocked_areas[aid] = Blocked(reason, self._log("block_area", aid, reason, at))

    def unblock_area(self, aid: str, reason: str = "", at: float | None = None) -> bool:
        """Record that area ``aid`` is passable again; False if it was not blocked."""
        self._log("unblock_area", aid, reason, at)
        return self.blocked_areas.pop(aid, None) is not None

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
    ) -> SeenObject:
        """Record that ``name`` was seen at ``(x, y)`` in ``area``; returns the entry.

        Raises:
            UserError: A position that is not a finite number, or a confidence outside 0..1.
        """
        for what, v in (("x", x), ("y", y)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise UserError(f"see_object: {what} must be a finite number, not {v!r}")
        if not 0.0 <= confidence <= 1.0:
            raise UserError(f"see_object: confidence must be in [0, 1], not {confidence!r}")
        ts = self._log("see_object", f"{area}|{name}", evidence, at)
        entry = SeenObject(name, area, float(x), float(y), level, source, evidence, confidence, ts)
        self.objects = [o for o in self.objects if (o.name, o.area) != (name, area)] + [entry]
        return entry

    def clear(self, reason: str = "", at: float | None = None) -> None:
        """Forget every closure (the history keeps a ``reset`` event; found objects stay)."""
        self._log("reset", "*", reason, at)
        self.closed.clear()
        self.blocked_pairs.clear()
        self.blocked_areas.clear()

    # ---- persistence -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (see :meth:`from_dict`)."""

        def blk(b: Blocked) -> dict[str, Any]:
            return {"reason": b.reason, "at": b.at, "source": b.source}

        return {
            "version": 1,
            "closed": {k: blk(v) for k, v in self.closed.items()},
            "blocked_pairs": [
                {"area": k[0], "p1": k[1], "p2": k[2], **blk(v)}
                for k, v in self.blocked_pairs.items()
            ],
            "blocked_areas": {k: blk(v) for k, v in self.blocked_areas.items()},
            "history": [
                {"kind": e.kind, "target": e.target, "reason": e.reason, "at": e.at}
                for e in self.history
            ],
            "objects": [
                {
                    "name": o.name,
                    "area": o.area,
                    "x": o.x,
                    "y": o.y,
                    "level": o.level,
                    "source": o.source,
                    "evidence": o.evidence,
                    "confidence": o.confidence,
                    "at": o.at,
                }
                for o in self.objects
            ],
        }

    @classmethod
    def from_dict(cls, data: Any) -> BeliefState:
        """Rebuild a state saved with :meth:`to_dict`.

        Raises:
            UserError: ``data`` is not a saved belief state.
        """
        try:
            if not isinstance(data, dict) or data.get("version") != 1:
                raise ValueError("missing or unsupported version")

            def blk(d: dict[str, Any]) -> Blocked:
                src = d.get("source", "belief")
                if src not in ("belief", "map"):
                    raise ValueError(f"bad source {src!r}")
                return Blocked(_text(d.get("reason", "")), _time(d["at"]), src)

            for e in data.get("history", []):
                if e.get("kind") not in _EVENT_KINDS:
                    raise ValueError(f"unknown history event {e.get('kind')!r}")
            return cls(
                closed={str(k): blk(v) for k, v in data.get("closed", {}).items()},
                blocked_pairs={
                    pair_key(str(d["area"]), str(d["p1"]), str(d["p2"])): blk(d)
                    for d in data.get("blocked_pairs", [])
                },
                blocked_areas={str(k): blk(v) for k, v in data.get("blocked_areas", {}).items()},
                history=[
                    BeliefEvent(e["kind"], _text(e["target"]), _text(e["reason"]), _time(e["at"]))
                    for e in data.get("history", [])
                ],
                objects=[
                    SeenObject(
                        _text(o["name"]),
                        _text(o["area"]),
                        float(o["x"]),
                        float(o["y"]),
                        int(o["level"]),
                        _text(o.get("source", "detector")),
                        _text(o.get("evidence", "")),
                        float(o.get("confidence", 1.0)),
                        _time(o["at"]),
                    )
                    for o in data.get("objects", [])
                ],
            )
        except (
            ValueError,
            KeyError,
            TypeError,
            AttributeError,
            OverflowError,
            RecursionError,
        ) as exc:
            raise UserError(f"not a saved belief state: {exc}") from None


def _text(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"expected a string, got {type(value).__name__}")
    return value


def _time(value: Any) -> float:
    """A saved update time: a finite number (JSON has no NaN, and 1e999 parses as inf)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"update time {value!r:.40} is not a number")
    at = float(value)  # OverflowError for an integer past the float range
    if not math.isfinite(at):
        raise ValueError(f"update time {value!r:.40} is not finite")
    return at
