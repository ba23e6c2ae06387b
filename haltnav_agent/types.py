"""The value types every layer shares: poses, observations, snippets, monitor decisions, evidence.

They sit on the ground floor beside :mod:`haltnav_agent.protocols` so that backends, local
policies, the planner, the executor, monitors and the data pipeline can all speak them without
importing one another.

Poses are ``(x, y, level, yaw)`` in the map's local metres; ``yaw`` is in radians, 0 pointing east
(+x) and growing counter-clockwise, so ``yaw = pi/2`` faces north.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Literal, TypeAlias, get_args

import numpy as np
import numpy.typing as npt

__all__ = [
    "GOAL_ARRIVE_RADIUS_M",
    "PASSAGE_ARRIVE_RADIUS_M",
    "SNIPPET_MAX_STEPS",
    "THROUGH_MARGIN_M",
    "Action",
    "ActionSpace",
    "BLOCK_KINDS",
    "ENTRY_KINDS",
    "BlockKind",
    "OpenKind",
    "Entry",
    "EntryKind",
    "Evidence",
    "PairKey",
    "SOURCES",
    "SOURCE_WORDS",
    "Source",
    "StoreBatch",
    "Continue",
    "Decision",
    "DepthImage",
    "DetectionResult",
    "Halt",
    "HaltKind",
    "ObjectDetection",
    "Observation",
    "PerturbResult",
    "Pose",
    "RGBImage",
    "ScoreStatus",
    "Snippet",
    "SnippetResult",
    "SnippetStatus",
    "StepEvent",
    "Target",
    "TraversabilityScore",
    "VERBS",
    "Wait",
    "finite_value",
    "object_key",
    "pair_key",
    "pair_of",
    "text_value",
]

HaltKind = Literal["collision", "visual"]
ScoreStatus = Literal["ok", "unavailable", "error"]

RGBImage: TypeAlias = npt.NDArray[np.uint8]
"""A camera frame: ``uint8`` of shape ``(H, W, 3)``."""
DepthImage: TypeAlias = npt.NDArray[np.float32]
"""Depth in metres, ``float32`` of shape ``(H, W)``; 0 where nothing is in range."""


class Action(IntEnum):
    """Discrete actions with the integer codes shared by VLN-CE, StreamVLN and InternNav."""

    STOP = 0
    FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    LOOK_UP = 4
    LOOK_DOWN = 5


@dataclass(frozen=True)
class ActionSpace:
    """Step sizes of the discrete action space (VLN-CE R2R by default).

    Attributes:
        forward_m: Metres per FORWARD.
        turn_deg: Degrees per TURN_LEFT / TURN_RIGHT.
        allowed: The action codes a backend accepts.
    """

    forward_m: float = 0.25
    turn_deg: float = 15.0
    allowed: tuple[int, ...] = (0, 1, 2, 3)

    @property
    def turn_rad(self) -> float:
        """Turn step in radians."""
        return math.radians(self.turn_deg)


@dataclass(frozen=True)
class Pose:
    """A robot pose on the map.

    Attributes:
        x: Metres east of the map root.
        y: Metres north of the map root.
        level: The map level the robot is on.
        yaw: Heading in radians (0 east, counter-clockwise).
    """

    x: float
    y: float
    level: str | None = None
    yaw: float = 0.0

    def distance_to(self, x: float, y: float) -> float:
        """Planar distance to a point."""
        return math.hypot(x - self.x, y - self.y)

    def as_list(self) -> list[Any]:
        """``[x, y, level, yaw]`` for JSON."""
        return [round(self.x, 4), round(self.y, 4), self.level, round(self.yaw, 4)]


@dataclass(frozen=True)
class Target:
    """A point to reach: ``(x, y)`` on ``level``."""

    x: float
    y: float
    level: str | None = None


@dataclass(frozen=True, eq=False)
class Observation:
    """What a backend returns after a reset or a step.

    Attributes:
        rgb: ``uint8`` image of shape ``(H, W, 3)``.
        depth: ``float32`` metres of shape ``(H, W)``; 0 where nothing is in range.
        pose: The robot pose after the step.
        collided: True when the last action was blocked (fully or partly) by an obstacle.
        step: Steps taken since the last reset.
        hfov_deg: Horizontal field of view of the camera.
        info: Backend-specific extras (never needed by the core).
    """

    rgb: RGBImage
    depth: DepthImage
    pose: Pose
    collided: bool = False
    step: int = 0
    hfov_deg: float = 79.0
    info: Mapping[str, Any] = field(default_factory=dict)


# Where door legs end and what counts as arrived. A door leg's target lies THROUGH_MARGIN_M
# past the door, so PASSAGE_ARRIVE_RADIUS_M still leaves the robot beyond the frame; the goal leg
# ends at a point an object stands near, where a looser radius does.
THROUGH_MARGIN_M = 0.6
PASSAGE_ARRIVE_RADIUS_M = 0.5
GOAL_ARRIVE_RADIUS_M = 0.75
SNIPPET_MAX_STEPS = 200


@dataclass(frozen=True)
class Snippet:
    """One door-to-door leg handed to the local policy.

    Attributes:
        instruction: The natural-language instruction for the leg.
        target: Where the leg ends (just past the target passage, or the goal point).
        target_passage: The passage the leg goes through, if it ends at a door.
        passage_segment: That passage's endpoints in metres, so policies and scorers know where
            the door is (a robot localised on the map knows this).
        from_area: The area the leg starts in.
        to_area: The area the leg ends in.
        arrive_radius: Distance to ``target`` that counts as arrived.
        max_steps: Step budget for the leg.
        index: Position of the leg in the episode.
    """

    instruction: str
    target: Target
    target_passage: str | None = None
    passage_segment: tuple[tuple[float, float], tuple[float, float]] | None = None
    from_area: str | None = None
    to_area: str | None = None
    arrive_radius: float = PASSAGE_ARRIVE_RADIUS_M
    max_steps: int = SNIPPET_MAX_STEPS
    index: int = 0


@dataclass(frozen=True)
class StepEvent:
    """One executed action, as the executor reports it to ``on_step`` subscribers.

    Attributes:
        step: Steps taken in the current snippet, this one included (1-based).
        action: The action code sent to the backend.
        pose: The robot pose after the action.
        collided: True when the backend blocked the action.
        snippet_index: :attr:`Snippet.index` of the running snippet.
    """

    step: int
    action: int
    pose: Pose
    collided: bool
    snippet_index: int = 0
    kind: Literal["step"] = "step"


SnippetStatus = Literal["arrived", "halted", "stopped", "budget_exhausted", "failed"]


@dataclass(frozen=True)
class SnippetResult:
    """How one snippet ended.

    Attributes:
        status: ``arrived`` (within the arrive radius), ``halted`` (the monitor interrupted it),
            ``stopped`` (the policy said STOP elsewhere), ``budget_exhausted`` or ``failed``
            (backend or policy error; see ``message``).
        snippet: The snippet that ran.
        steps: Actions executed.
        collisions: Steps whose action was blocked.
        trajectory: Poses from the start of the snippet to its end.
        final_pose: Where the robot is now.
        halt: The monitor's halt, when ``status == "halted"``.
        message: A short account for people and LLMs.
        stop_called: True when the policy emitted STOP.
        backend_error: For a ``failed`` snippet whose backend or remote policy raised
            :class:`~haltnav_agent.errors.BackendError`: which backend (its URL or name, or
            ``"backend"`` when it did not say); None otherwise. The dispatcher loop ends the
            episode after a few of these in a row.
        waited: Stand-still steps the monitor asked for (:class:`Wait`), counted in ``steps``.
    """

    status: SnippetStatus
    snippet: Snippet
    steps: int
    collisions: int
    trajectory: tuple[Pose, ...]
    final_pose: Pose
    halt: Halt | None = None
    message: str = ""
    stop_called: bool = False
    backend_error: str | None = None
    waited: int = 0

    @property
    def path_length_m(self) -> float:
        """Sum of Euclidean displacements along the trajectory."""
        t = self.trajectory
        return sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in zip(t, t[1:], strict=False))


@dataclass(frozen=True)
class Continue:
    """Keep executing the snippet."""

    kind: Literal["continue"] = "continue"


@dataclass(frozen=True)
class Halt:
    """Stop the snippet now.

    Attributes:
        halt_kind: ``collision`` (bottom-up: repeated bumps) or ``visual`` (top-down: the way to
            the target passage looks blocked).
        reason: A short account for people and LLMs.
        score: The traversability score (visual) or the collision count (collision).
        passage: The passage the halt concerns (the snippet's target), if any.
        step: The executor step at which the halt fired.
        evidence: Scorer-specific details (free width, nearest depth, detections ...).
    """

    halt_kind: HaltKind
    reason: str
    score: float = 0.0
    passage: str | None = None
    step: int = 0
    evidence: Mapping[str, Any] = field(default_factory=dict)
    kind: Literal["halt"] = "halt"


@dataclass(frozen=True)
class Wait:
    """Hold still this step and look again: the way looks blocked, perhaps only for a moment.

    The monitor's patience (a person in the doorway steps aside, a noisy frame is followed by a
    clean one): the executor sends no policy action but one stand-still step (time passes, the
    world moves, the camera looks again), then asks the monitor again. A monitor bounds its own
    waiting and ends it with :class:`Continue` (the way cleared) or :class:`Halt` (it did not).

    Attributes:
        reason: A short account (what looks blocked, how long the robot has waited).
        waited: Stand-still steps so far in this wait, this one included.
    """

    reason: str = ""
    waited: int = 1
    kind: Literal["wait"] = "wait"


Decision = Continue | Halt | Wait


@dataclass(frozen=True)
class TraversabilityScore:
    """A scorer's judgement of the way ahead.

    Attributes:
        score: 1.0 for clearly traversable, 0.0 for clearly blocked.
        explanation: One short sentence.
        scorer: The scorer's name.
        evidence: Numbers behind the score.
        status: ``ok`` when the scorer judged the frame; ``unavailable`` when it could not (no
            depth, passage out of view) and ``error`` when it failed (a server down). Monitors
            never halt on a score whose status is not ``ok``; such a score is neutral (0.5).
    """

    score: float
    explanation: str
    scorer: str = ""
    evidence: Mapping[str, Any] = field(default_factory=dict)
    status: ScoreStatus = "ok"


@dataclass(frozen=True, eq=False)
class PerturbResult:
    """An image edited into an obstructed one.

    Attributes:
        rgb: The edited ``uint8`` image.
        depth: The depth with the obstacle written in, or None (no input depth, or a backend
            that cannot know the obstacle's geometry).
        mask: ``bool`` ``(H, W)``: the pixels the obstacle covers.
        kind: The obstacle kind drawn (``box``, ``cleaning_cart``, ``wet_floor_sign``, ``people``).
        status: ``edited``, or ``unchanged`` when nothing could be placed (see ``message``).
        distance_m: Estimated distance of the obstacle's floor contact from the camera.
        depth_source: How ``distance_m`` was found: ``depth`` or ``horizon`` (pinhole estimate).
        message: A short account.
    """

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32] | None
    mask: npt.NDArray[np.bool_]
    kind: str
    status: Literal["edited", "unchanged"] = "edited"
    distance_m: float | None = None
    depth_source: Literal["depth", "horizon", "none"] = "none"
    message: str = ""


# ---- belief evidence: what a belief entry, a store row and a map tag hold ----------------

PairKey = tuple[str, str, str]
"""``(area, passage, passage)`` with the two passages in sorted order."""

BlockKind = Literal["passage_closed", "pair_blocked", "area_blocked"]
"""The kinds that take a way out of the route search."""
OpenKind = Literal["passage_open", "pair_open", "area_open"]
"""Evidence against a block: a passage seen open, a pair or an area cleared."""
EntryKind = BlockKind | OpenKind | Literal["object_seen"]
"""What an entry says. ``*_open`` entries are kept too: they are evidence against a block."""
BLOCK_KINDS: tuple[str, ...] = get_args(BlockKind)
ENTRY_KINDS: tuple[str, ...] = (*BLOCK_KINDS, *get_args(OpenKind), "object_seen")
# The verb of each kind, in ENTRY_KINDS order, for texts like "closed 12 min ago".
_VERBS = ("closed", "blocked", "blocked", "seen open", "cleared", "cleared", "seen")
VERBS: dict[str, str] = dict(zip(ENTRY_KINDS, _VERBS, strict=True))

Source = Literal["halt", "collision", "operator", "robot", "map", "detector"]
"""Where evidence came from: the visual-halting monitor (a halt, or a pass without one), the
collision monitor, an operator or dispatcher tool, another robot through a shared store, the map
file, or an object detector."""
SOURCES: tuple[str, ...] = get_args(Source)

_WORDS = ("visual halt", "collision", "operator", "another robot", "map file", "object detector")
SOURCE_WORDS: dict[str, str] = dict(zip(SOURCES, _WORDS, strict=True))
"""How texts name each source."""


def pair_key(area: str, p1: str, p2: str) -> PairKey:
    """The canonical key of an (undirected) passage pair inside an area."""
    a, b = sorted((p1, p2))
    return (area, a, b)


def object_key(area: str, name: str) -> str:
    """The target of an ``object_seen`` entry: one entry per object name per area."""
    return f"{area}|{name}"


@dataclass(frozen=True)
class Evidence:
    """One observation behind a belief entry.

    Attributes:
        reason: The evidence text, e.g. ``"halted: person in doorway"``.
        at: Unix time of the observation.
        source: Where it came from (:data:`Source`).
        confidence: How sure the source is, in [0, 1].
        expires: Unix time from which the entry is uncertain; None: trusted until cleared.
        where: For an object seen: ``(x, y, level)``.
    """

    reason: str
    at: float
    source: str = "operator"
    confidence: float = 1.0
    expires: float | None = None
    where: tuple[float, float, int] | None = None

    def uncertain(self, now: float) -> bool:
        """Whether the entry is past its time-to-live at ``now``."""
        return self.expires is not None and now >= self.expires

    def describe(self, verb: str, now: float) -> str:
        """``"closed 12 min ago, visual halt"`` (plus ``", uncertain"`` once expired)."""
        text = f"{verb} {_ago(now - self.at)}, {SOURCE_WORDS.get(self.source, self.source)}"
        return text + (", uncertain" if self.uncertain(now) else "")


@dataclass(frozen=True)
class Entry:
    """A belief entry as one flat record: what a store row, a map tag and a JSON item hold.

    Attributes:
        kind: What it says.
        target: The passage id, ``"area|p1|p2"`` for a pair, the area id, or ``"area|name"``
            for an object.
        evidence: Why.
    """

    kind: EntryKind
    target: str
    evidence: Evidence

    def describe(self, now: float | None = None) -> str:
        """One line: ``"passage P closed 12 min ago, visual halt: person in doorway"``."""
        t = time.time() if now is None else now
        ev = self.evidence
        subject, _, rest = self.kind.partition("_")
        what = {"passage": "passage", "pair": "pair", "area": "area", "object": "object"}[subject]
        target = self.target
        if subject == "pair":
            a, p, q = target.split("|")
            target = f"{p}~{q} in {a}"
        elif subject == "object":
            a, name = target.split("|", 1)
            x, y, lv = ev.where or (0.0, 0.0, 0)
            target = f"{name} in {a} at ({x:.1f}, {y:.1f}) L{lv}"
        verb = VERBS[self.kind]
        why = f": {ev.reason}" if ev.reason else ""
        return f"{what} {target} {ev.describe(verb, t)}{why}"

    @property
    def subject(self) -> str:
        """The slot it fills: ``passage:P``, ``pair:A|p|q``, ``area:A`` or ``object:A|name``."""
        return f"{self.kind.split('_')[0]}:{self.target}"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict (see :meth:`from_dict`)."""
        e = self.evidence
        out: dict[str, Any] = {
            "kind": self.kind,
            "target": self.target,
            "reason": e.reason,
            "at": e.at,
            "source": e.source,
            "confidence": e.confidence,
            "expires": e.expires,
        }
        if e.where is not None:
            out["where"] = list(e.where)
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Entry:
        """Read one record written by :meth:`to_dict`.

        Raises:
            ValueError, KeyError, TypeError: It is not such a record.
        """
        kind = d["kind"]
        if kind not in ENTRY_KINDS:
            raise ValueError(f"unknown entry kind {kind!r}")
        target = text_value(d["target"])
        if kind.startswith("pair_"):
            target = "|".join(pair_of(target))
        return cls(kind, target, _evidence(d))


@dataclass(frozen=True)
class StoreBatch:
    """What a :class:`~haltnav_agent.protocols.BeliefStore` read returns.

    Attributes:
        status: ``"ok"``.
        entries: Entries written after the sequence number asked for, oldest first.
        last_seq: The sequence number of the last of them (or the one asked for, if none).
    """

    status: Literal["ok"]
    entries: tuple[Entry, ...]
    last_seq: int


def pair_of(target: str) -> PairKey:
    """The pair key a ``"area|p1|p2"`` target names (``ValueError`` if it names none)."""
    parts = target.split("|")
    if len(parts) != 3:
        raise ValueError(f"pair target {target!r} is not 'area|p1|p2'")
    return pair_key(*parts)


def _ago(seconds: float) -> str:
    s = max(seconds, 0.0)
    # Under a minute is "just now": ages in a model's prompt stay the same within an episode.
    if s < 60:
        return "just now"
    if s < 3600:
        return f"{s / 60:.0f} min ago"
    if s < 86400 * 2:
        return f"{s / 3600:.1f} h ago"
    return f"{s / 86400:.0f} days ago"


def _evidence(d: Mapping[str, Any]) -> Evidence:
    src = d.get("source", "operator")
    if src == "belief":
        src = "operator"  # version 1 said "belief" for every update made through the API
    if src not in SOURCES:
        raise ValueError(f"bad source {src!r}")
    conf = d.get("confidence", 1.0)
    if isinstance(conf, bool) or not isinstance(conf, int | float) or not 0 <= conf <= 1:
        raise ValueError(f"confidence {conf!r:.40} is not in [0, 1]")
    exp = d.get("expires")
    where = d.get("where")
    if where is not None:
        if not isinstance(where, list | tuple) or len(where) != 3:
            raise ValueError(f"where {where!r:.60} is not [x, y, level]")
        where = (finite_value(where[0]), finite_value(where[1]), int(where[2]))
    return Evidence(
        text_value(d.get("reason", "")),
        finite_value(d["at"]),
        src,
        float(conf),
        None if exp is None else finite_value(exp),
        where,
    )


def text_value(value: Any) -> str:
    """``value`` if it is a string (``ValueError`` otherwise): for reading saved data."""
    if not isinstance(value, str):
        raise ValueError(f"expected a string, got {type(value).__name__}")
    return value


def finite_value(value: Any) -> float:
    """A saved time or coordinate: a finite number (JSON has no NaN, and 1e999 parses as inf)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"update time {value!r:.40} is not a number")
    at = float(value)  # OverflowError for an integer past the float range
    if not math.isfinite(at):
        raise ValueError(f"update time {value!r:.40} is not finite")
    return at


@dataclass(frozen=True)
class ObjectDetection:
    """One object an :class:`~haltnav_agent.protocols.ObjectDetector` found in a frame.

    Attributes:
        name: The object asked for.
        confidence: 0..1.
        bearing: Radians from the camera's heading, positive to the left.
        column: Image column of its centre (pixels, pixel-centre coordinates).
        box: ``(x0, y0, x1, y1)`` in pixels, where the detector gives one.
        distance_m: Forward distance from the camera read from the depth image (None without
            depth there).
        x: Map position (metres east) from the bearing and the depth, if known.
        y: Map position (metres north), if known.
        level: The robot's level.
    """

    name: str
    confidence: float
    bearing: float
    column: float
    box: tuple[float, float, float, float] | None = None
    distance_m: float | None = None
    x: float | None = None
    y: float | None = None
    level: str | None = None

    @property
    def located(self) -> bool:
        """True when the detection has a map position."""
        return self.x is not None and self.y is not None


@dataclass(frozen=True)
class DetectionResult:
    """What a detector made of one frame.

    Attributes:
        detections: The objects found (best first).
        detector: The detector's name.
        status: ``ok``; ``error`` when it failed (a server down: nothing was judged).
        message: The cause of an error, or a short account.
    """

    detections: tuple[ObjectDetection, ...]
    detector: str = ""
    status: Literal["ok", "error"] = "ok"
    message: str = ""
