"""The halting head as an RVH scorer: a small RGB-D CNN trained by ``haltnav train head``.

Inputs are the frame resized to 128x96 (RGB plus depth clipped to 8 m) and five geometry
numbers: whether a target passage is known, the sine and cosine of its bearing, its distance
(clipped to 8 m, scaled) and whether depth is present. Weights are safetensors (or a torch
``state_dict`` loaded with ``weights_only``); pickled objects are never loaded. Inference needs
torch (extra ``[train]``); training lives in :mod:`haltnav_agent.synth.head`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import DependencyMissing, UserError
from haltnav_agent.rvh.geometry import passage_geometry
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

if TYPE_CHECKING:
    from haltnav_agent.rvh.head_net import HaltingHeadNet, HeadConfig

__all__ = [
    "HEAD_FORMAT",
    "HaltingHeadScorer",
    "geometry_features",
    "head_torch",
    "load_head",
    "prepare_image",
]

HEAD_FORMAT = "haltnav-halting-head"
"""The ``format`` metadata of a saved head."""


def head_torch() -> Any:
    """The torch module, or DependencyMissing naming the extra."""
    try:
        import torch
    except ImportError:
        raise DependencyMissing("torch", "train", "The halting head") from None
    return torch


def geometry_features(
    distance_m: float | None, bearing_rad: float | None, has_depth: bool
) -> npt.NDArray[np.float32]:
    """The five extra inputs; zeros (and flag 0) where the passage is unknown."""
    if distance_m is None or bearing_rad is None:
        return np.array([0.0, 0.0, 0.0, 0.0, float(has_depth)], np.float32)
    return np.array(
        [
            1.0,
            math.sin(bearing_rad),
            math.cos(bearing_rad),
            min(distance_m, 8.0) / 8.0,
            float(has_depth),
        ],
        np.float32,
    )


def prepare_image(
    rgb: npt.NDArray[np.uint8],
    depth: npt.NDArray[np.float32] | None,
    width: int,
    height: int,
    depth_max_m: float,
) -> npt.NDArray[np.uint8]:
    """``uint8`` ``(4, height, width)``: RGB, then depth scaled so 255 = ``depth_max_m``."""
    small = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
    out = np.empty((4, height, width), np.uint8)
    out[:3] = np.moveaxis(small, 2, 0)
    if depth is None:
        out[3] = 0
    else:
        # Nearest keeps the no-return zeros from smearing into nearby valid depth.
        d = cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
        out[3] = np.clip(np.nan_to_num(d) / depth_max_m * 255.0, 0, 255).astype(np.uint8)
    return out


def load_head(path: str | Path) -> tuple[HaltingHeadNet, HeadConfig]:
    """Load a head saved by :func:`haltnav_agent.synth.head.save_head`, in eval mode.

    Raises:
        UserError: Missing file, not a halting head, or weights that do not fit.
    """
    torch = head_torch()
    from haltnav_agent.rvh.head_net import HaltingHeadNet, HeadConfig

    p = Path(path)
    if not p.is_file():
        raise UserError(f"halting head weights {str(p)!r} do not exist")
    try:
        if p.suffix in (".pt", ".pth"):
            blob = torch.load(p, map_location="cpu", weights_only=True)
            state, meta = blob["state_dict"], blob["config"]
        else:
            from safetensors import safe_open
            from safetensors.torch import load_file

            with safe_open(str(p), framework="pt") as fh:
                meta = fh.metadata() or {}
            state = load_file(str(p))
    except Exception as exc:  # noqa: BLE001 - any decoder failure means "not our file"
        raise UserError(f"{p} is not a readable weights file: {exc}") from None
    if meta.get("format") != HEAD_FORMAT:
        raise UserError(f"{p} is not a halting head (format {meta.get('format')!r})")
    try:
        cfg = HeadConfig.from_dict(dict(meta))
        net = HaltingHeadNet(cfg)
        net.load_state_dict(state)
    except (RuntimeError, ValueError) as exc:
        raise UserError(f"{p}: weights do not fit the halting head: {exc}") from None
    net.eval()
    return net, cfg


class HaltingHeadScorer:
    """The trained head as an RVH :class:`~haltnav_agent.protocols.Scorer` (score = 1 - P(halt)).

    Args:
        weights: A file saved by ``haltnav train head`` (``synth.head.save_head``).
        name: The scorer's name in scores and monitor statistics.
        threads: Torch threads per call (restored afterwards); None leaves torch's setting.

    Raises:
        UserError: The weights file is missing or not a halting head.
        DependencyMissing: torch is not installed.
    """

    def __init__(
        self, weights: str | Path, *, name: str = "halting_head", threads: int | None = 1
    ) -> None:
        self.name = name
        self.threads = threads
        self.weights = Path(weights)
        self._net, self._cfg = load_head(self.weights)
        self._torch = head_torch()

    def p_halt(
        self,
        rgb: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32] | None,
        distance_m: float | None,
        bearing_rad: float | None,
    ) -> float:
        """P(halt) for one frame and the passage's distance and bearing (None if unknown)."""
        cfg = self._cfg
        img = prepare_image(rgb, depth, cfg.width, cfg.height, cfg.depth_max_m)
        ext = geometry_features(distance_m, bearing_rad, depth is not None)
        torch = self._torch
        # One frame through a ~100k-parameter net gains nothing from intra-op threads, and
        # loses a lot (5 ms -> 70 ms measured) when the simulator or planner share the cores.
        old = torch.get_num_threads()
        if self.threads is not None:
            torch.set_num_threads(self.threads)
        try:
            with torch.inference_mode():
                x = torch.from_numpy(img[None].astype(np.float32) / 255.0)
                logit = self._net(x, torch.from_numpy(ext[None]))
        finally:
            if self.threads is not None:
                torch.set_num_threads(old)
        return float(torch.sigmoid(logit)[0])

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """Score the way to ``snippet``'s target passage as seen from ``pose``."""
        seg = snippet.passage_segment
        if seg is None:
            seg = ((snippet.target.x, snippet.target.y), (snippet.target.x, snippet.target.y))
        dist, bearing = passage_geometry(pose, seg)
        p = self.p_halt(rgb, depth, dist, bearing)
        where = snippet.target_passage or "the target"
        verdict = "looks blocked" if p >= 0.5 else "looks free"
        return TraversabilityScore(
            score=1.0 - p,
            explanation=f"the way to {where} {verdict} (P(halt) {p:.2f})",
            scorer=self.name,
            evidence={
                "p_halt": round(p, 4),
                "distance_m": None if dist is None else round(dist, 3),
                "bearing_deg": None if bearing is None else round(math.degrees(bearing), 1),
            },
        )
