"""LoRA supervised fine-tuning of a vision-language halting model (extra ``[train]``).

A plain torch loop over the dataset's train split: each example is the chat-templated user turn
(image + plan context + question) followed by the answer, and the loss is the negative
log-likelihood of the answer tokens only (prompt and padding are masked with -100). The
adapter is saved with peft; :func:`load_adapter` loads it back onto the base model and scores a
frame as P(halt) = softmax over the two answers' sequence log-likelihoods.
Models load from local folders only (``local_files_only=True``).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import BackendError, DependencyMissing, UserError
from haltnav_agent.outputs import ensure_dir, output_errors, write_text
from haltnav_agent.synth.dataset import build_prompt
from haltnav_agent.synth.types import ANSWERS, PlanContext, passage_geometry
from haltnav_agent.types import Pose, Snippet, TraversabilityScore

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


def _deps() -> tuple[Any, Any, Any]:
    try:
        import peft
        import torch
        import transformers
    except ImportError as exc:
        pkg = (exc.name or "peft").split(".")[0]
        raise DependencyMissing(pkg, "train", "LoRA fine-tuning") from None
    return torch, transformers, peft


def _load_base(model_path: str | Path) -> tuple[Any, Any]:
    _, transformers, _ = _deps()
    p = Path(model_path)
    if not (p / "config.json").is_file():
        raise UserError(
            f"model path {str(p)!r} is not a local transformers model folder (no config.json); "
            "models are never downloaded"
        )
    try:
        processor = transformers.AutoProcessor.from_pretrained(str(p), local_files_only=True)
        model = transformers.AutoModelForImageTextToText.from_pretrained(
            str(p), local_files_only=True
        )
    except (OSError, ValueError, KeyError) as exc:
        raise BackendError(f"could not load a vision-language model from {p}: {exc}") from exc
    return processor, model


class _Encoder:
    """Turns (image, prompt, answer) into model inputs with prompt-masked labels."""

    def __init__(self, processor: Any) -> None:
        self.processor = processor
        self.tok = getattr(processor, "tokenizer", processor)
        if self.tok.pad_token_id is None:
            self.tok.pad_token = self.tok.eos_token

    def texts(self, prompt: str, answer: str) -> tuple[str, str]:
        user = {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": prompt}]}
        asst = {"role": "assistant", "content": [{"type": "text", "text": answer}]}
        p = self.processor.apply_chat_template([user], add_generation_prompt=True, tokenize=False)
        full = self.processor.apply_chat_template([user, asst], tokenize=False)
        if not full.startswith(p):
            # Templates that rewrite earlier turns: fall back to prompt + answer + eos.
            full = p + answer + (self.tok.eos_token or "")
        return p, full

    def batch(self, images: Sequence[Any], prompts: Sequence[str], answers: Sequence[str]) -> Any:
        torch, _, _ = _deps()
        pairs = [self.texts(p, a) for p, a in zip(prompts, answers, strict=True)]
        self.tok.padding_side = "right"
        enc = self.processor(
            text=[f for _, f in pairs], images=list(images), padding=True, return_tensors="pt"
        )
        labels = enc["input_ids"].clone()
        for i, ((p, _), img) in enumerate(zip(pairs, images, strict=True)):
            pid = self.processor(text=[p], images=[img], return_tensors="pt")["input_ids"][0]
            row = enc["input_ids"][i]
            # The answer starts where prompt-alone and prompt+answer tokenizations part ways
            # (BPE may merge across the boundary).
            n = min(len(pid), len(row))
            cut = (
                int(torch.nonzero(row[:n] != pid[:n]).min())
                if bool((row[:n] != pid[:n]).any())
                else n
            )
            labels[i, :cut] = -100
        labels[enc["attention_mask"] == 0] = -100
        enc["labels"] = labels
        return enc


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
    torch, _, peft = _deps()
    from haltnav_agent.synth.records import load_split

    t0 = time.perf_counter()
    if steps < 1 or batch_size < 1:
        raise UserError(f"steps and batch size must be positive, got {steps} and {batch_size}")
    ensure_dir(out_dir)  # before training, so that a bad --out does not cost the steps
    records = load_split(data_dir, "train")
    if not records:
        raise UserError(f"{data_dir}: the train split is empty")
    torch.manual_seed(seed)
    processor, base = _load_base(model_path)
    targets = target_modules if isinstance(target_modules, str) else list(target_modules)
    cfg = peft.LoraConfig(r=rank, lora_alpha=alpha, lora_dropout=dropout, target_modules=targets)
    try:
        model = peft.get_peft_model(base, cfg)
    except ValueError as exc:
        raise UserError(
            f"LoRA target modules {targets!r} match nothing in the model: {exc}"
        ) from None
    enc = _Encoder(processor)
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
    write_text(out / _META, json.dumps(meta, indent=2) + "\n")
    return LoraTrainResult(
        status="trained",
        adapter_dir=out,
        base_model=Path(model_path),
        steps=steps,
        losses=tuple(losses),
        trainable_params=sum(p.numel() for p in params),
        seconds=time.perf_counter() - t0,
    )


class LoraHaltingModel:
    """A base VLM with a halting adapter: scores frames as P(halt); an RVH ``Scorer`` too."""

    name = "lora_vlm"

    def __init__(self, model: Any, processor: Any) -> None:
        self.model = model
        self._enc = _Encoder(processor)

    def answer_logprobs(self, image: Any, prompt: str) -> dict[str, float]:
        """Summed log-probability of each answer's tokens (end of turn included)."""
        torch, _, _ = _deps()
        labels = list(ANSWERS.values())
        batch = self._enc.batch([image] * len(labels), [prompt] * len(labels), labels)
        tgt = batch.pop("labels")
        with torch.inference_mode():
            logits = self.model(**batch).logits.float()
        lp = torch.log_softmax(logits[:, :-1], dim=-1)
        nxt = tgt[:, 1:]
        mask = nxt != -100
        picked = lp.gather(-1, nxt.clamp(min=0).unsqueeze(-1)).squeeze(-1)
        sums = (picked * mask).sum(-1)
        return {k: float(s) for k, s in zip(ANSWERS, sums, strict=True)}

    def p_halt(self, rgb: npt.NDArray[np.uint8], prompt: str) -> float:
        """P(halt) for an RGB frame and the user-turn text."""
        from PIL import Image

        lp = self.answer_logprobs(Image.fromarray(rgb), prompt)
        m = max(lp.values())
        e = {k: math.exp(v - m) for k, v in lp.items()}
        return e["halt"] / sum(e.values())

    def score(
        self,
        rgb: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32] | None,
        snippet: Snippet,
        pose: Pose,
    ) -> TraversabilityScore:
        """Score 1 - P(halt) with the prompt built from the snippet (depth is not used)."""
        del depth
        ctx = PlanContext(
            instruction=snippet.instruction,
            target_passage=snippet.target_passage,
            from_area=snippet.from_area,
            to_area=snippet.to_area,
            passage_segment=snippet.passage_segment,
        )
        dist, bearing = passage_geometry(pose, snippet.passage_segment)
        p = self.p_halt(rgb, build_prompt(ctx, dist, bearing))
        return TraversabilityScore(
            score=1.0 - p,
            explanation=f"the fine-tuned VLM gives P(halt) {p:.2f}",
            scorer=self.name,
            evidence={"p_halt": round(p, 4)},
        )


def load_adapter(
    adapter_dir: str | Path, *, base_model: str | Path | None = None
) -> LoraHaltingModel:
    """Load a saved adapter onto its base model (from ``haltnav_lora.json`` unless given).

    Raises:
        UserError: The folder is not an adapter saved by :func:`train_lora` and no base is given.
        DependencyMissing: torch, transformers or peft is not installed.
    """
    _, transformers, peft = _deps()
    d = Path(adapter_dir)
    if not (d / "adapter_config.json").is_file():
        raise UserError(f"{d} holds no adapter_config.json; is it a LoRA adapter folder?")
    if base_model is None:
        meta_path = d / _META
        if not meta_path.is_file():
            raise UserError(f"{d} has no {_META}; pass base_model")
        base_model = json.loads(meta_path.read_text())["base_model"]
    _, base = _load_base(base_model)
    try:
        processor = transformers.AutoProcessor.from_pretrained(str(d), local_files_only=True)
    except (OSError, ValueError):
        processor, _ = _load_base(base_model)
    model = peft.PeftModel.from_pretrained(base, str(d), is_trainable=False)
    model.eval()
    return LoraHaltingModel(model, processor)
