"""The halting head: a small RGB-D CNN trained on a synthesized dataset, usable as an RVH scorer.

Inputs are the frame resized to 128x96 (RGB plus depth clipped to 8 m) and five geometry
numbers: whether a target passage is known, the sine and cosine of its bearing, its distance
(clipped to 8 m, scaled) and whether depth is present. Weights are saved as safetensors (or a
torch ``state_dict`` with ``weights_only`` loading); pickled objects are never loaded.
Training and inference need torch (extra ``[train]``).
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import DependencyMissing, UserError
from haltnav_agent.outputs import ensure_parent, write_bytes
from haltnav_agent.synth.types import passage_geometry
from haltnav_agent.types import Pose, Snippet, TraversabilityScore

if TYPE_CHECKING:
    from haltnav_agent.synth.head_net import HaltingHeadNet, HeadConfig
    from haltnav_agent.synth.records import DatasetRecord

__all__ = [
    "HaltingHeadScorer",
    "HeadTrainResult",
    "geometry_features",
    "load_head",
    "prepare_image",
    "save_head",
    "train_head",
]

_FORMAT = "haltnav-halting-head"


def _torch() -> Any:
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


def save_head(net: HaltingHeadNet, cfg: HeadConfig, path: str | Path) -> Path:
    """Save weights: safetensors by default, a torch ``state_dict`` for ``.pt``/``.pth``.

    Raises:
        OutputError: The file cannot be written (missing folders are made).
    """
    torch = _torch()
    p = Path(path)
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    meta = {"format": _FORMAT, **cfg.to_dict()}
    if p.suffix in (".pt", ".pth"):
        buf = io.BytesIO()
        torch.save({"state_dict": state, "config": meta}, buf)
        data = buf.getvalue()
    else:
        from safetensors.torch import save

        data = save(state, metadata=meta)
    # Serialised in memory first, so that a full disk is an OutputError, not a torn file.
    write_bytes(p, data)
    return p


def load_head(path: str | Path) -> tuple[HaltingHeadNet, HeadConfig]:
    """Load a head saved by :func:`save_head`, in eval mode.

    Raises:
        UserError: Missing file, not a halting head, or weights that do not fit.
    """
    torch = _torch()
    from haltnav_agent.synth.head_net import HaltingHeadNet, HeadConfig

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
    if meta.get("format") != _FORMAT:
        raise UserError(f"{p} is not a halting head (format {meta.get('format')!r})")
    try:
        cfg = HeadConfig.from_dict(dict(meta))
        net = HaltingHeadNet(cfg)
        net.load_state_dict(state)
    except (RuntimeError, ValueError) as exc:
        raise UserError(f"{p}: weights do not fit the halting head: {exc}") from None
    net.eval()
    return net, cfg


@dataclass(frozen=True)
class HeadTrainResult:
    """How a training run ended.

    Attributes:
        status: ``trained``.
        weights: Where the best weights were saved.
        epochs: Epochs run.
        best_epoch: The epoch (1-based) whose weights were kept (lowest validation loss).
        train_frames: Training examples.
        val_frames: Validation examples.
        history: Per epoch: ``train_loss``, ``val_loss``, ``val_precision``, ``val_recall``.
        seconds: Wall time.
    """

    status: Literal["trained"]
    weights: Path
    epochs: int
    best_epoch: int
    train_frames: int
    val_frames: int
    history: tuple[dict[str, float], ...] = field(default_factory=tuple)
    seconds: float = 0.0


def _arrays(
    records: Sequence[DatasetRecord], cfg: HeadConfig
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    n = len(records)
    imgs = np.empty((n, 4, cfg.height, cfg.width), np.uint8)
    extras = np.empty((n, cfg.extras), np.float32)
    labels = np.empty(n, np.float32)
    for i, r in enumerate(records):
        depth = r.depth_m()
        imgs[i] = prepare_image(r.rgb(), depth, cfg.width, cfg.height, cfg.depth_max_m)
        dist, bearing = passage_geometry(r.pose(), r.context().passage_segment)
        extras[i] = geometry_features(dist, bearing, depth is not None)
        labels[i] = 1.0 if r.is_halt else 0.0
    return imgs, extras, labels


def _pr(pred: npt.NDArray[np.bool_], truth: npt.NDArray[np.bool_]) -> tuple[float, float]:
    tp = float(np.sum(pred & truth))
    return (tp / max(1.0, float(pred.sum())), tp / max(1.0, float(truth.sum())))


def train_head(
    data_dir: str | Path,
    out: str | Path,
    *,
    epochs: int = 20,
    batch_size: int = 64,
    lr: float = 2e-3,
    seed: int = 0,
    depth_dropout: float = 0.25,
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
) -> HeadTrainResult:
    """Train the head on ``data_dir``'s train split, keep the epoch best on val, save to ``out``.

    ``depth_dropout`` is the share of training samples whose depth is withheld (the head then
    learns an RGB-only mode for cameras without depth).

    Raises:
        UserError: The dataset is missing or its train split is empty or one-class.
        DependencyMissing: torch is not installed.
        OutputError: ``out`` cannot be written.
    """
    torch = _torch()
    from haltnav_agent.synth.head_net import HaltingHeadNet, HeadConfig
    from haltnav_agent.synth.records import load_split

    t0 = time.perf_counter()
    if epochs < 1:
        raise UserError(f"epochs must be at least 1, got {epochs}")
    ensure_parent(out)  # before training, so that a bad --out does not cost the epochs
    train_recs, val_recs = load_split(data_dir, "train"), load_split(data_dir, "val")
    labels_seen = {r.is_halt for r in train_recs}
    if len(labels_seen) < 2:
        raise UserError(f"{data_dir}: the train split needs both halt and no_halt examples")
    cfg = HeadConfig()
    torch.manual_seed(seed)
    gen = np.random.default_rng(seed)
    x_img, x_ext, y = _arrays(train_recs, cfg)
    v_img, v_ext, v_y = _arrays(val_recs, cfg) if val_recs else (None, None, None)
    net = HaltingHeadNet(cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=lr, total_steps=epochs * math.ceil(len(y) / batch_size)
    )
    pos = float(y.sum())
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=torch.tensor((len(y) - pos) / max(pos, 1.0)))
    history: list[dict[str, float]] = []
    best: tuple[float, int, dict[str, Any]] | None = None
    for epoch in range(1, epochs + 1):
        net.train()
        order = gen.permutation(len(y))
        total = 0.0
        for start in range(0, len(y), batch_size):
            idx = order[start : start + batch_size]
            img = torch.from_numpy(x_img[idx].astype(np.float32) / 255.0)
            ext = torch.from_numpy(x_ext[idx].copy())
            # Mirror half the batch (and the bearing with it), and jitter brightness: the
            # simulator's corridors are more symmetric and evenly lit than real ones.
            flip = torch.from_numpy(gen.random(len(idx)) < 0.5)
            img[flip] = img[flip].flip(-1)
            ext[flip, 1] = -ext[flip, 1]
            gain = torch.from_numpy(gen.uniform(0.75, 1.25, (len(idx), 1, 1, 1)).astype(np.float32))
            img[:, :3] = (img[:, :3] * gain).clamp(0, 1)
            # Withhold depth now and then so the head also works from RGB alone.
            drop = torch.from_numpy(gen.random(len(idx)) < depth_dropout)
            img[drop, 3] = 0.0
            ext[drop, 4] = 0.0
            loss = loss_fn(net(img, ext), torch.from_numpy(y[idx]))
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(idx)
        stats = {"train_loss": total / len(y)}
        if v_img is not None and v_ext is not None and v_y is not None:
            logits = _predict(net, v_img, v_ext)
            stats["val_loss"] = float(loss_fn(torch.from_numpy(logits), torch.from_numpy(v_y)))
            stats["val_precision"], stats["val_recall"] = _pr(logits > 0, v_y > 0.5)
        history.append(stats)
        key = stats.get("val_loss", stats["train_loss"])
        if best is None or key < best[0]:
            best = (key, epoch, {k: v.clone() for k, v in net.state_dict().items()})
        if on_epoch is not None:
            on_epoch(epoch, stats)
    assert best is not None
    net.load_state_dict(best[2])
    path = save_head(net, cfg, out)
    return HeadTrainResult(
        status="trained",
        weights=path,
        epochs=epochs,
        best_epoch=best[1],
        train_frames=len(y),
        val_frames=len(val_recs),
        history=tuple(history),
        seconds=time.perf_counter() - t0,
    )


def _predict(
    net: HaltingHeadNet, imgs: npt.NDArray[np.uint8], extras: npt.NDArray[np.float32]
) -> npt.NDArray[np.float32]:
    torch = _torch()
    net.eval()
    out = []
    with torch.inference_mode():
        for s in range(0, len(imgs), 256):
            img = torch.from_numpy(imgs[s : s + 256].astype(np.float32) / 255.0)
            out.append(net(img, torch.from_numpy(extras[s : s + 256])).numpy())
    return np.concatenate(out).astype(np.float32) if out else np.zeros(0, np.float32)


class HaltingHeadScorer:
    """The trained head as an RVH :class:`~haltnav_agent.protocols.Scorer` (score = 1 - P(halt)).

    Args:
        weights: A file saved by :func:`save_head` / ``haltnav train head``.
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
        self._torch = _torch()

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
        self,
        rgb: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32] | None,
        snippet: Snippet,
        pose: Pose,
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
