"""Reads a synthesized dataset back: one typed record per JSONL line, validated."""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.evaluation import LabelledFrame
from haltnav_agent.synth.imageio import read_depth, read_rgb
from haltnav_agent.synth.types import PlanContext, frame_label
from haltnav_agent.types import Pose, Snippet

__all__ = ["DatasetRecord", "load_split", "split_frames"]

_SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class DatasetRecord:
    """One example of a dataset split.

    Attributes:
        id: The frame id.
        split: ``train``, ``val`` or ``test``.
        prompt: The user turn's text.
        answer: The assistant's answer (``halt`` or ``continue``).
        label: ``halt`` or ``no_halt``.
        obstacle_kind: The obstacle (``none`` for a clear frame).
        scene: The split unit.
        image: Absolute path of the RGB image.
        depth: Absolute path of the depth PNG, if any.
        meta: The line's full ``meta`` object.
    """

    id: str
    split: str
    prompt: str
    answer: str
    label: str
    obstacle_kind: str
    scene: str
    image: Path
    depth: Path | None
    meta: Mapping[str, Any]

    @property
    def is_halt(self) -> bool:
        """True for a ``halt`` example."""
        return self.label == "halt"

    def rgb(self) -> npt.NDArray[np.uint8]:
        """Load the RGB image."""
        return read_rgb(self.image)

    def depth_m(self) -> npt.NDArray[np.float32] | None:
        """Load the depth in metres, if the example has one."""
        return None if self.depth is None else read_depth(self.depth)

    def pose(self) -> Pose | None:
        """The camera pose on the map, if known."""
        p = self.meta.get("pose")
        if not p:
            return None
        return Pose(float(p["x"]), float(p["y"]), p.get("level"), float(p["yaw"]))

    def context(self) -> PlanContext:
        """The plan context the example was made with."""
        m = self.meta
        seg = m.get("passage_segment")
        tgt = m.get("target")
        return PlanContext(
            route_areas=tuple(m.get("route_areas") or ()),
            instruction=str(m.get("instruction") or ""),
            target_passage=m.get("passage"),
            from_area=m.get("from_area"),
            to_area=m.get("to_area"),
            passage_segment=None if not seg else ((seg[0][0], seg[0][1]), (seg[1][0], seg[1][1])),
            target=None if not tgt else (tgt[0], tgt[1]),
        )

    def snippet(self) -> Snippet:
        """A snippet with the example's context, for scorers."""
        pose = self.pose()
        return self.context().snippet(None if pose is None else pose.level)

    def frame(self, *, use_depth: bool = True) -> LabelledFrame:
        """The example as a labelled frame for scorer evaluation (images loaded now).

        Its category is ``"<obstacle_kind> (<label>)"``; ``use_depth=False`` withholds the
        depth (an RGB-only camera).
        """
        label = frame_label(
            self.id, self.label, self.obstacle_kind, self.scene, self.context(), self.pose()
        )
        return LabelledFrame(label, self.rgb(), self.depth_m() if use_depth else None)


def _text(content: Any) -> str:
    if isinstance(content, str):
        return content
    return "".join(p.get("text", "") for p in content if isinstance(p, dict))


def _parse(line: str, where: str, root: Path, split: str) -> DatasetRecord:
    try:
        row = json.loads(line)
        msgs = row["messages"]
        user = next(m for m in msgs if m["role"] == "user")
        asst = next(m for m in msgs if m["role"] == "assistant")
        prompt, answer = _text(user["content"]), _text(asst["content"]).strip()
        meta = row["meta"]
        image = row["images"][0]
        depth = meta.get("depth")
    except (
        json.JSONDecodeError,
        KeyError,
        IndexError,
        StopIteration,
        TypeError,
        AttributeError,
    ) as exc:
        raise UserError(f"{where}: not a dataset line ({type(exc).__name__}: {exc})") from None
    return DatasetRecord(
        id=str(meta.get("id", "")),
        split=split,
        prompt=prompt,
        answer=answer,
        label=str(meta.get("label", "")),
        obstacle_kind=str(meta.get("obstacle_kind", "none")),
        scene=str(meta.get("scene", "")),
        image=root / image,
        depth=None if not depth else root / depth,
        meta=meta,
    )


def load_split(root: str | Path, split: str) -> list[DatasetRecord]:
    """The records of one split of the dataset in ``root``.

    Raises:
        UserError: Unknown split, missing file, or a malformed line (named by file and line).
    """
    if split not in _SPLITS:
        raise UserError(f"unknown split {split!r}; choose one of {', '.join(_SPLITS)}")
    base = Path(root)
    path = base / f"{split}.jsonl"
    if not path.is_file():
        raise UserError(f"{path} does not exist; is {base} a dataset made by 'haltnav synth'?")
    out = []
    with path.open(encoding="utf-8") as fh:
        for i, line in enumerate(fh, 1):
            if line.strip():
                out.append(_parse(line, f"{path}:{i}", base, split))
    return out


def split_frames(
    records: Sequence[DatasetRecord], *, use_depth: bool = True
) -> Iterator[LabelledFrame]:
    """The records as labelled frames, loading each one's images when it is reached."""
    for r in records:
        yield r.frame(use_depth=use_depth)
