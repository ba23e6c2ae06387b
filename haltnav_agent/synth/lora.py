"""LoRA supervised fine-tuning of a vision-language halting model (extra ``[train]``).

A plain torch loop over the dataset's train split: each example is the chat-templated user turn
(image + plan context + question) followed by the answer, and the loss is the negative
log-likelihood of the answer tokens only (prompt and padding are masked with -100). The
adapter is saved with peft; the scorer that loads it back (``lora_vlm``) lives in
:mod:`haltnav_agent.rvh.lora_scorer` (re-exported here). Models load from local folders only.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from haltnav_agent.errors import BackendError, UserError
from haltnav_agent.outputs import ensure_dir, output_errors, write_text
from haltnav_agent.rvh.lora_scorer import (
    ADAPTER_META,
    AnswerEncoder,
    LoraHaltingModel,
    load_adapter,
    load_base_model,
    lora_deps,
)
from haltnav_agent.rvh.prompting import ANSWERS

__all__ = [
    "DEFAULT_TARGET_MODULES",
    "LoraHaltingModel",
    "LoraTrainResult",
    "load_adapter",
    "train_lora",
]

# The language model's attention projections; the vision tower (which also has q_proj ...)
# stays frozen. Module names follow transformers' LLaVA / Qwen-VL / Idefics layouts.
DEFAULT_TARGET_MODULES = r".*language_model.*\.(q_proj|k_proj|v_proj|o_proj)"
_META = "haltnav_lora.json"


@dataclass(frozen=True)
class LoraTrainResult:
    """How a LoRA run ended.

    Attributes:
        status: ``trained``.
        adapter_dir: Where the adapter (peft files, processor, haltnav_lora.json) was saved.
        base_model: The base model folder.
        steps: Optimiser steps run.
        losses: Answer-token NLL per step.
        trainable_params: LoRA parameters trained.
        seconds: Wall time.
    """

    status: Literal["trained"]
    adapter_dir: Path
    base_model: Path
    steps: int
    losses: tuple[float, ...]
    trainable_params: int
    seconds: float


def _pil(path: Path) -> Any:
    from PIL import Image

    with Image.open(path) as im:
        return im.convert("RGB")


def train_lora(
    data_dir: str | Path,
    model_path: str | Path,
    out_dir: str | Path,
    *,
    steps: int = 200,
    batch_size: int = 2,
    lr: float = 2e-4,
    rank: int = 8,
    alpha: int = 16,
    dropout: float = 0.05,
    target_modules: str | Sequence[str] = DEFAULT_TARGET_MODULES,
    seed: int = 0,
    on_step: Callable[[int, float], None] | None = None,
) -> LoraTrainResult:
    """Fine-tune a LoRA adapter on ``data_dir``'s train split and save it to ``out_dir``.

    Raises:
        UserError: No dataset, no model folder, or no module matches ``target_modules``.
        DependencyMissing: torch, transformers or peft is not installed.
        BackendError: The model does not load.
        OutputError: ``out_dir`` cannot be written.
    """
    torch, _, peft = lora_deps()
    from haltnav_agent.synth.records import load_split

    t0 = time.perf_counter()
    if steps < 1 or batch_size < 1:
        raise UserError(f"steps and batch size must be positive, got {steps} and {batch_size}")
    ensure_dir(out_dir)  # before training, so that a bad --out does not cost the steps
    records = load_split(data_dir, "train")
    if not records:
        raise UserError(f"{data_dir}: the train split is empty")
    torch.manual_seed(seed)
    processor, base = load_base_model(model_path)
    targets = target_modules if isinstance(target_modules, str) else list(target_modules)
    cfg = peft.LoraConfig(r=rank, lora_alpha=alpha, lora_dropout=dropout, target_modules=targets)
    try:
        model = peft.get_peft_model(base, cfg)
    except ValueError as exc:
        raise UserError(
            f"LoRA target modules {targets!r} match nothing in the model: {exc}"
        ) from None
    enc = AnswerEncoder(processor)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=lr)
    order = np.random.default_rng(seed).permutation(len(records))
    losses: list[float] = []
    model.train()
    for step in range(steps):
        idx = [order[(step * batch_size + j) % len(records)] for j in range(batch_size)]
        recs = [records[i] for i in idx]
        batch = enc.batch(
            [_pil(r.image) for r in recs], [r.prompt for r in recs], [r.answer for r in recs]
        )
        loss = model(**batch).loss
        if not torch.isfinite(loss):
            raise BackendError(f"LoRA loss became {float(loss)} at step {step + 1}; lower the lr")
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        if on_step is not None:
            on_step(step + 1, losses[-1])
    out = ensure_dir(out_dir)
    with output_errors(out):
        model.save_pretrained(str(out))
        processor.save_pretrained(str(out))
    meta = {"base_model": str(Path(model_path).resolve()), "answers": ANSWERS, "steps": steps}
    write_text(out / ADAPTER_META, json.dumps(meta, indent=2) + "\n")
    return LoraTrainResult(
        status="trained",
        adapter_dir=out,
        base_model=Path(model_path),
        steps=steps,
        losses=tuple(losses),
        trainable_params=sum(p.numel() for p in params),
        seconds=time.perf_counter() - t0,
    )
