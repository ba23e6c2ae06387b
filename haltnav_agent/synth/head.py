"""Training the halting head (a small RGB-D CNN) on a synthesized dataset.

The head's inputs, its loading and its use as an RVH scorer live in
:mod:`haltnav_agent.rvh.head_scorer` (re-exported here for old imports). Weights are saved as
safetensors (or a torch ``state_dict``); training needs torch (extra ``[train]``).
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.outputs import ensure_parent, write_bytes
from haltnav_agent.rvh.geometry import passage_geometry
from haltnav_agent.rvh.head_scorer import (
    HEAD_FORMAT,
    HaltingHeadScorer,
    geometry_features,
    head_torch,
    load_head,
    prepare_image,
)

if TYPE_CHECKING:
    from haltnav_agent.rvh.head_net import HaltingHeadNet, HeadConfig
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


def save_head(net: HaltingHeadNet, cfg: HeadConfig, path: str | Path) -> Path:
    """Save weights: safetensors by default, a torch ``state_dict`` for ``.pt``/``.pth``.

    Raises:
        OutputError: The file cannot be written (missing folders are made).
    """
    torch = head_torch()
    p = Path(path)
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    meta = {"format": HEAD_FORMAT, **cfg.to_dict()}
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
    torch = head_torch()
    from haltnav_agent.rvh.head_net import HaltingHeadNet, HeadConfig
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
    torch = head_torch()
    net.eval()
    out = []
    with torch.inference_mode():
        for s in range(0, len(imgs), 256):
            img = torch.from_numpy(imgs[s : s + 256].astype(np.float32) / 255.0)
            out.append(net(img, torch.from_numpy(extras[s : s + 256])).numpy())
    return np.concatenate(out).astype(np.float32) if out else np.zeros(0, np.float32)
