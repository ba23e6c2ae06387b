"""A robot's recording through the halting scorer: scores over time, halts, precision / recall.

:func:`replay_bag` reads a ROS 1 ``.bag`` or a ROS 2 bag (a bag folder with ``metadata.yaml``,
or a bare ``.mcap`` or ``.db3``) with ``rosbags`` (extra ``record``), scores every ``every``-th
colour frame with a scorer from the registry, and writes into ``out``:

- ``scores.csv``: one row per scored frame (time since the bag's start, score, status, whether
  the monitor would halt, the label when labels are given, the scorer's explanation);
- ``scores.png``: the scores over time with the threshold, labelled-blocked ranges shaded;
- ``halts/<t>.png``: the colour frame at the start of each run of halting frames;
- ``report.json``: the counts, and precision and recall when labels are given.

A robot's recording has no map and no snippet, so the scorer is asked about the way straight
ahead: a leg ending ``ahead_m`` in front of the robot (:func:`replay_label` is that question as
a :class:`~haltnav_agent.rvh.evaluation.FrameLabel`). Depth frames are paired with the nearest
colour frame by bag time, within ``sync_s``; the field of view comes from the camera info topic.
The counting is :func:`~haltnav_agent.rvh.evaluation.evaluate_scorer`'s own, so a replay and a
direct evaluation of the same frames agree.

Label files list the time ranges in which the way ahead is blocked, one ``START,END`` (seconds
since the bag's first message) per line; ``#`` starts a comment, and a first line that is not
numbers is a header.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import DependencyMissing, UserError
from haltnav_agent.outputs import WriteOutcome, ensure_dir, write_each, write_image, write_text
from haltnav_agent.protocols import Scorer
from haltnav_agent.rvh.evaluation import FrameLabel, LabelledFrame, ScorerReport, evaluate_scorer
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

__all__ = [
    "AHEAD_M",
    "BagFrame",
    "FrameScore",
    "ReplayResult",
    "camera_hfov",
    "load_labels",
    "read_frames",
    "replay_bag",
    "replay_label",
]

AHEAD_M = 2.0
"""How far ahead the leg the scorer is asked about ends, metres."""
SYNC_S = 0.1
"""Largest time between a colour frame and the depth frame paired with it, seconds."""

Range = tuple[float, float]


def _rosbags() -> tuple[Any, Any]:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise DependencyMissing("rosbags", "record", "Replaying bags") from None
    # Used only for bags that embed no message definitions (Humble-or-older sqlite3 bags).
    return AnyReader, get_typestore(Stores.ROS2_HUMBLE)


@dataclass(frozen=True, eq=False)
class BagFrame:
    """One colour frame of a bag, with its paired depth.

    Attributes:
        index: Position among the colour frames of the topic (0-based, skipped ones counted).
        t_s: Seconds since the bag's first message.
        stamp_ns: The bag's time of the colour message.
        rgb: ``uint8 (H, W, 3)``.
        depth: ``float32`` metres, 0 where unknown; None without a depth topic or partner.
    """

    index: int
    t_s: float
    stamp_ns: int
    rgb: RGBImage
    depth: DepthImage | None


@dataclass(frozen=True)
class FrameScore:
    """The scorer's answer on one frame.

    Attributes:
        index: The frame's index (see :class:`BagFrame`).
        t_s: Seconds since the bag's start.
        score: The score.
        status: The score's status (``ok``, ``unavailable``, ``error``).
        halt: Whether the monitor would halt here (status ok and score below the threshold).
        blocked: The label, when labels were given.
        explanation: The scorer's sentence.
    """

    index: int
    t_s: float
    score: float
    status: str
    halt: bool
    blocked: bool | None
    explanation: str


@dataclass(frozen=True)
class ReplayResult:
    """What a replay found and wrote.

    Attributes:
        status: ``scored``, or ``empty`` when the topic had no frame to score.
        bag: The bag read.
        scorer: The scorer's name.
        threshold: Scores below it halt.
        frames: Every scored frame.
        report: Detection counts and rates against the labels (None without labels).
        hfov_deg: The field of view the scorer was built with (None: its default).
        notes: What the user should know (no camera info, frames without depth ...).
        output: The files written.
    """

    status: Literal["scored", "empty"]
    bag: Path
    scorer: str
    threshold: float
    frames: tuple[FrameScore, ...]
    report: ScorerReport | None = None
    hfov_deg: float | None = None
    notes: tuple[str, ...] = ()
    output: WriteOutcome = field(default_factory=lambda: WriteOutcome("none"))

    @property
    def halts(self) -> tuple[FrameScore, ...]:
        """The first frame of each run of halting frames."""
        return tuple(
            f
            for i, f in enumerate(self.frames)
            if f.halt and (i == 0 or not self.frames[i - 1].halt)
        )

    def summary(self) -> dict[str, Any]:
        """The JSON summary (``report.json``, ``haltnav replay --json``)."""
        out: dict[str, Any] = {
            "status": self.status, "bag": str(self.bag), "scorer": self.scorer,
            "threshold": self.threshold, "frames": len(self.frames),
            "halting_frames": sum(f.halt for f in self.frames),
            "halts": [round(f.t_s, 3) for f in self.halts], "hfov_deg": self.hfov_deg,
            "notes": list(self.notes),
        }  # fmt: skip
        if self.report is not None:
            r = self.report
            out.update(
                precision=r.precision, recall=r.recall, f1=r.f1, accuracy=r.accuracy,
                tp=r.tp, fp=r.fp, fn=r.fn, tn=r.tn, not_ok=r.not_ok,
            )  # fmt: skip
        return out


def replay_label(frame_id: str, blocked: bool, *, ahead_m: float = AHEAD_M) -> FrameLabel:
    """The question a replay asks about a frame: is the way ``ahead_m`` straight ahead free?"""
    return FrameLabel(
        id=frame_id,
        blocked=blocked,
        category="blocked" if blocked else "clear",
        target=(ahead_m, 0.0, None),
        instruction="go straight ahead",
        pose=(0.0, 0.0, None, 0.0),
    )


def load_labels(path: str | Path) -> tuple[Range, ...]:
    """Blocked time ranges from a label file (see the module docstring).

    Raises:
        UserError: The file is missing or a line is not two numbers with START <= END.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise UserError(f"--labels {p}: cannot read it ({exc.strerror or exc})") from None
    ranges: list[Range] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        cells = [c for c in line.replace(",", " ").split() if c]
        try:
            start, end = (float(c) for c in cells)
        except ValueError:
            if not ranges and lineno == 1:
                continue  # a header
            raise UserError(
                f"{p}: line {lineno}: {raw.strip()!r} is not 'START,END' in seconds since the "
                "bag's start"
            ) from None
        if not (math.isfinite(start) and math.isfinite(end)) or end < start:
            raise UserError(f"{p}: line {lineno}: the range {start}..{end} ends before it starts")
        ranges.append((start, end))
    return tuple(ranges)


def _blocked(t_s: float, ranges: Sequence[Range]) -> bool:
    return any(a <= t_s <= b for a, b in ranges)


# ---- decoding ------------------------------------------------------------------------------

_COLOUR = {"rgb8": (3, False), "bgr8": (3, True), "rgba8": (4, False), "bgra8": (4, True)}


def _rows(msg: Any, dtype: str, channels: int) -> npt.NDArray[Any]:
    h, w = int(msg.height), int(msg.width)
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    data = np.frombuffer(bytes(msg.data), np.uint8)
    rows = data[: h * int(msg.step)].reshape(h, int(msg.step))
    px = rows[:, : w * channels * dt.itemsize].copy().view(dt)
    return px.reshape(h, w, channels) if channels > 1 else px.reshape(h, w)


def decode_rgb(msg: Any, msgtype: str, topic: str) -> RGBImage:
    """A ``sensor_msgs/Image`` or ``CompressedImage`` as ``uint8 (H, W, 3)`` RGB.

    Raises:
        UserError: An encoding this reader does not know.
    """
    import cv2

    if msgtype.endswith("CompressedImage"):
        bgr = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise UserError(f"{topic}: cannot decode a {msg.format!r} compressed image")
        return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), np.uint8)
    enc = str(msg.encoding).lower()
    if enc in _COLOUR:
        channels, bgr_order = _COLOUR[enc]
        px = _rows(msg, "u1", channels)[:, :, :3]
        return np.ascontiguousarray(px[:, :, ::-1] if bgr_order else px, np.uint8)
    if enc in ("mono8", "8uc1"):
        return np.repeat(_rows(msg, "u1", 1)[:, :, None], 3, axis=2)
    raise UserError(
        f"{topic}: colour encoding {msg.encoding!r} is not supported; use rgb8, bgr8, rgba8, "
        "bgra8, mono8 or a jpeg/png CompressedImage"
    )


def decode_depth(msg: Any, msgtype: str, topic: str) -> DepthImage:
    """A depth image as ``float32`` metres (0 = no reading).

    ``16UC1``/``mono16`` are millimetres, ``32FC1`` metres; a ``compressedDepth`` PNG is
    millimetres after its 12-byte header.

    Raises:
        UserError: An encoding this reader does not know.
    """
    import cv2

    if msgtype.endswith("CompressedImage"):
        raw = np.frombuffer(bytes(msg.data), np.uint8)
        if "compresseddepth" in str(msg.format).lower():
            raw = raw[12:]
        mm = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED)
        if mm is None or mm.dtype != np.uint16:
            raise UserError(f"{topic}: cannot decode {msg.format!r} as 16-bit millimetre depth")
        return (mm.astype(np.float32) / 1000.0).astype(np.float32)
    enc = str(msg.encoding).lower()
    if enc in ("16uc1", "mono16"):
        return (_rows(msg, "u2", 1).astype(np.float32) / 1000.0).astype(np.float32)
    if enc == "32fc1":
        d = _rows(msg, "f4", 1).astype(np.float32)
        return np.where(np.isfinite(d) & (d > 0.0), d, 0.0).astype(np.float32)
    raise UserError(
        f"{topic}: depth encoding {msg.encoding!r} is not supported; use 16UC1 (mm), 32FC1 (m) "
        "or compressedDepth"
    )


def _hfov(msg: Any) -> float | None:
    # ROS 1 names the intrinsics K, ROS 2 k.
    k = msg.k if hasattr(msg, "k") else msg.K
    fx, w = float(k[0]), int(msg.width)
    return math.degrees(2.0 * math.atan(w / (2.0 * fx))) if fx > 0 and w > 0 else None


# ---- reading -------------------------------------------------------------------------------


@contextmanager
def _reader(bag: Path) -> Iterator[Any]:
    """An open ``AnyReader`` over the bag; its failures as :class:`UserError` naming it."""
    any_reader, store = _rosbags()
    if not bag.exists():
        raise UserError(f"bag {bag} does not exist; give a .bag file, a ROS 2 bag folder, or a "
                        ".mcap/.db3 file")  # fmt: skip
    reader = any_reader([bag], default_typestore=store)
    try:
        reader.open()
    except Exception as exc:  # rosbags raises its own error types for every kind of bad bag
        raise UserError(f"cannot read bag {bag}: {exc}") from None
    try:
        yield reader
    finally:
        reader.close()


_IMAGES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
_INFO = ("sensor_msgs/msg/CameraInfo",)


def _topic(
    reader: Any, topic: str | None, what: str, bag: Path, types: Sequence[str] = _IMAGES
) -> Any:
    if topic is None:
        return None
    connections = {c.topic: c for c in reader.connections}
    conn = connections.get(topic)
    if conn is None or conn.msgtype not in types:
        found = sorted(t for t, c in connections.items() if c.msgtype in types)
        why = "is not in" if conn is None else f"is a {conn.msgtype} topic in"
        raise UserError(
            f"{what} topic {topic!r} {why} {bag}; its {' or '.join(types)} topics: "
            f"{', '.join(found) or 'none'}"
        )
    return conn


def camera_hfov(bag: str | Path, topic: str) -> float | None:
    """The horizontal field of view of the first ``CameraInfo`` on ``topic`` (None: none).

    Raises:
        DependencyMissing: ``rosbags`` is not installed.
        UserError: The bag cannot be read or has no such CameraInfo topic.
    """
    path = Path(bag)
    with _reader(path) as reader:
        conn = _topic(reader, topic, "--camera-info", path, _INFO)
        for _, _, raw in reader.messages(connections=[conn]):
            return _hfov(reader.deserialize(raw, conn.msgtype))
    return None


def read_frames(
    bag: str | Path,
    rgb_topic: str,
    *,
    depth_topic: str | None = None,
    every: int = 1,
    sync_s: float = SYNC_S,
) -> Iterator[BagFrame]:
    """The colour frames of a bag (every ``every``-th), each with its nearest depth frame.

    Raises:
        DependencyMissing: ``rosbags`` is not installed.
        UserError: The bag cannot be read, a topic is not in it, or an encoding is unknown.
    """
    if every < 1:
        raise UserError(f"--every must be at least 1, got {every}")
    path = Path(bag)
    with _reader(path) as reader:
        rgb_c = _topic(reader, rgb_topic, "--rgb", path)
        depth_c = _topic(reader, depth_topic, "--depth", path)
        yield from _pair(reader, rgb_c, depth_c, every, sync_s)


def _pair(reader: Any, rgb_c: Any, depth_c: Any, every: int, sync_s: float) -> Iterator[BagFrame]:
    start = int(reader.start_time)
    sync_ns = int(sync_s * 1e9)
    last_depth: tuple[int, DepthImage] | None = None
    pending: list[tuple[int, int, RGBImage, tuple[int, DepthImage] | None]] = []
    n = 0

    def done(item: tuple[Any, ...], after: tuple[int, DepthImage] | None) -> BagFrame:
        index, t, rgb, before = item
        near = [d for d in (before, after) if d is not None and abs(d[0] - t) <= sync_ns]
        depth = min(near, key=lambda d: abs(d[0] - t))[1] if near else None
        return BagFrame(index, (t - start) / 1e9, t, rgb, depth)

    wanted = [c for c in (rgb_c, depth_c) if c is not None]
    for conn, t, raw in reader.messages(connections=wanted):
        if conn is depth_c:
            depth = (t, decode_depth(reader.deserialize(raw, conn.msgtype), conn.msgtype,
                                     conn.topic))  # fmt: skip
            # Later depth frames are farther from the waiting colour frames: they are decided.
            for item in pending:
                yield done(item, depth)
            pending, last_depth = [], depth
        else:
            if n % every == 0:
                rgb = decode_rgb(reader.deserialize(raw, conn.msgtype), conn.msgtype, conn.topic)
                item = (n, t, rgb, last_depth)
                if depth_c is None:
                    yield done(item, None)
                else:
                    pending.append(item)
            n += 1
    for item in pending:
        yield done(item, None)


# ---- scoring -------------------------------------------------------------------------------


class _Tap:
    """A scorer that keeps every answer (evaluate_scorer counts, the replay plots)."""

    def __init__(self, inner: Scorer) -> None:
        self.inner = inner
        self.name = inner.name
        self.answers: list[TraversabilityScore] = []

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        res = self.inner.score(rgb, depth, snippet, pose)
        self.answers.append(res)
        return res


def replay_bag(
    bag: str | Path,
    rgb_topic: str,
    *,
    depth_topic: str | None = None,
    camera_info_topic: str | None = None,
    scorer: str = "depth",
    scorer_options: Mapping[str, Any] | None = None,
    every: int = 1,
    labels: str | Path | Sequence[Range] | None = None,
    out: str | Path | None = None,
    threshold: float = 0.5,
    ahead_m: float = AHEAD_M,
    sync_s: float = SYNC_S,
) -> ReplayResult:
    """Score a bag's camera frames and, with ``out``, write the files of the module docstring.

    Args:
        bag: A ROS 1 ``.bag``, a ROS 2 bag folder, or a ``.mcap``/``.db3`` file.
        rgb_topic: The colour image topic (``sensor_msgs/Image`` or ``CompressedImage``).
        depth_topic: The depth image topic (needed by the ``depth`` scorer).
        camera_info_topic: A ``sensor_msgs/CameraInfo`` topic for the field of view.
        scorer: A scorer's registry name; it gets ``hfov_deg`` from the camera info when its
            factory takes one.
        scorer_options: Its constructor options.
        every: Score every N-th colour frame.
        labels: A label file, or the blocked ranges themselves (seconds since the bag's start).
        out: The output folder (made if missing); None writes nothing.
        threshold: Scores below it halt (the monitor's ``tau_s``).
        ahead_m: How far ahead the leg the scorer judges ends.
        sync_s: Largest time between a colour frame and its depth frame.

    Raises:
        DependencyMissing: ``rosbags`` is not installed.
        UserError: A bad bag, topic, label file or scorer.
    """
    from haltnav_agent.registry import SCORERS

    ranges = load_labels(labels) if isinstance(labels, str | Path) else labels
    notes: list[str] = []
    hfov = None if camera_info_topic is None else camera_hfov(bag, camera_info_topic)
    if camera_info_topic is None:
        notes.append("no --camera-info: the scorer assumes its default field of view")
    elif hfov is None:
        notes.append(f"no usable camera info on {camera_info_topic}: the scorer's default field "
                     "of view")  # fmt: skip
    frames = read_frames(bag, rgb_topic, depth_topic=depth_topic, every=every, sync_s=sync_s)
    first = next(frames, None)
    built: Scorer = SCORERS.build(
        scorer, optional={} if hfov is None else {"hfov_deg": hfov}, **dict(scorer_options or {})
    )
    tap = _Tap(built)
    kept: list[BagFrame] = []
    without_depth = 0

    def labelled() -> Iterator[LabelledFrame]:
        nonlocal without_depth
        if first is None:
            return
        for fr in (first, *frames):
            kept.append(fr)
            without_depth += depth_topic is not None and fr.depth is None
            label = replay_label(str(fr.index), _blocked(fr.t_s, ranges or ()), ahead_m=ahead_m)
            yield LabelledFrame(label, fr.rgb, fr.depth)

    report = evaluate_scorer(tap, labelled(), threshold=threshold, warmup=0)
    if without_depth:
        notes.append(f"{without_depth} frames had no depth frame within {sync_s} s")
    scored = tuple(
        FrameScore(
            fr.index,
            fr.t_s,
            float(a.score),
            a.status,
            a.status == "ok" and a.score < threshold,
            None if ranges is None else _blocked(fr.t_s, ranges),
            a.explanation,
        )  # fmt: skip
        for fr, a in zip(kept, tap.answers, strict=True)
    )
    result = ReplayResult(
        status="scored" if scored else "empty", bag=Path(bag), scorer=built.name,
        threshold=threshold, frames=scored, report=None if ranges is None else report,
        hfov_deg=hfov, notes=tuple(notes),
    )  # fmt: skip
    if out is None:
        return result
    onsets = {f.index for f in result.halts}
    halt_images = {fr.index: fr.rgb for fr in kept if fr.index in onsets}
    return _write(result, Path(out), halt_images, ranges or ())


# ---- files ---------------------------------------------------------------------------------


def _csv(result: ReplayResult) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["index", "t_s", "score", "status", "halt", "blocked", "explanation"])
    for f in result.frames:
        blocked = "" if f.blocked is None else int(f.blocked)
        w.writerow([f.index, f"{f.t_s:.3f}", f"{f.score:.4f}", f.status, int(f.halt), blocked,
                    f.explanation])  # fmt: skip
    return buf.getvalue()


def score_plot(result: ReplayResult, ranges: Sequence[Range]) -> npt.NDArray[np.uint8]:
    """Scores over time (BGR, for ``cv2``): blocked ranges shaded, halts red, threshold dashed."""
    import cv2

    w, h, pad = 900, 360, 50
    img = np.full((h, w, 3), 255, np.uint8)
    times = [f.t_s for f in result.frames] or [0.0]
    t0, t1 = min(times), max(max(times), min(times) + 1e-6)

    def x_of(t: float) -> int:
        return int(pad + (t - t0) / (t1 - t0) * (w - 2 * pad))

    def y_of(s: float) -> int:
        return int(h - pad - min(max(s, 0.0), 1.0) * (h - 2 * pad))

    for a, b in ranges:
        cv2.rectangle(
            img, (x_of(max(a, t0)), pad), (x_of(min(b, t1)), h - pad), (215, 215, 245), -1
        )
    cv2.rectangle(img, (pad, pad), (w - pad, h - pad), (0, 0, 0), 1)
    for x in range(pad, w - pad, 12):
        yt = y_of(result.threshold)
        cv2.line(img, (x, yt), (min(x + 6, w - pad), yt), (120, 120, 120), 1)
    pts = [(x_of(f.t_s), y_of(f.score)) for f in result.frames]
    for p, q in zip(pts, pts[1:], strict=False):
        cv2.line(img, p, q, (160, 90, 20), 1, cv2.LINE_AA)
    for f, p in zip(result.frames, pts, strict=True):
        if f.halt:
            cv2.circle(img, p, 3, (30, 30, 220), -1)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(img, f"{result.scorer} score over time (s); halts red, threshold dashed, "
                     "labelled blocked shaded", (pad, 30), font, 0.45, (0, 0, 0), 1)  # fmt: skip
    for s in (0.0, 0.5, 1.0):
        cv2.putText(img, f"{s:.1f}", (10, y_of(s) + 4), font, 0.4, (0, 0, 0), 1)
    for t in (t0, t1):
        cv2.putText(img, f"{t:.1f}", (x_of(t) - 10, h - pad + 18), font, 0.4, (0, 0, 0), 1)
    return img


def _write(
    result: ReplayResult, out: Path, halt_images: Mapping[int, RGBImage], ranges: Sequence[Range]
) -> ReplayResult:
    import cv2

    ensure_dir(out)
    jobs: list[tuple[Path, Any]] = [
        (out / "scores.csv", lambda p: write_text(p, _csv(result))),
        (out / "scores.png", lambda p: write_image(p, score_plot(result, ranges))),
        (out / "report.json", lambda p: write_text(p, json.dumps(result.summary(), indent=2))),
    ]
    for f in result.halts:
        bgr = cv2.cvtColor(halt_images[f.index], cv2.COLOR_RGB2BGR)
        jobs.append((out / "halts" / f"{f.t_s:010.3f}.png", lambda p, b=bgr: write_image(p, b)))
    return dataclasses.replace(result, output=write_each(jobs))
