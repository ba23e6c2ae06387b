"""A base VLM with a LoRA halting adapter as an RVH scorer (``lora_vlm``; extra ``[train]``).

The adapter comes from ``haltnav train lora`` (:mod:`haltnav_agent.synth.lora`). A frame is
scored as P(halt) = softmax over the two answers' sequence log-likelihoods, with the user turn
built by :func:`~haltnav_agent.rvh.prompting.halting_question` as in the training data. Models
load from local folders only (``local_files_only=True``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import BackendError, DependencyMissing, UserError
from haltnav_agent.rvh.geometry import passage_geometry
from haltnav_agent.rvh.prompting import ANSWERS, halting_question
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

__all__ = [
    "ADAPTER_META",
    "AnswerEncoder",
    "LoraHaltingModel",
    "load_adapter",
    "load_base_model",
    "lora_deps",
]

ADAPTER_META = "haltnav_lora.json"
"""The file beside an adapter that names its base model."""


def lora_deps() -> tuple[Any, Any, Any]:
    """torch, transformers and peft, or DependencyMissing naming the extra."""
    try:
        import peft
        import torch
        import transformers
    except ImportError as exc:
        pkg = (exc.name or "peft").split(".")[0]
        raise DependencyMissing(pkg, "train", "LoRA fine-tuning") from None
    return torch, transformers, peft


def load_base_model(model_path: str | Path) -> tuple[Any, Any]:
    """The processor and the vision-language model in a local folder (never downloaded)."""
    _, transformers, _ = lora_deps()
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


class AnswerEncoder:
    """Turns (image, prompt, answer) into model inputs with prompt-masked labels."""

    def __init__(self, processor: Any) -> None:
        self.processor = processor
        self.tok = getattr(processor, "tokenizer", processor)
        if self.tok.pad_token_id is None:
            self.tok.pad_token = self.tok.eos_token

    def texts(self, prompt: str, answer: str) -> tuple[str, str]:
        """The chat-templated prompt alone, and prompt plus answer."""
        user = {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": prompt}]}
        asst = {"role": "assistant", "content": [{"type": "text", "text": answer}]}
        p = self.processor.apply_chat_template([user], add_generation_prompt=True, tokenize=False)
        full = self.processor.apply_chat_template([user, asst], tokenize=False)
        if not full.startswith(p):
            # Templates that rewrite earlier turns: fall back to prompt + answer + eos.
            full = p + answer + (self.tok.eos_token or "")
        return p, full

    def batch(self, images: Sequence[Any], prompts: Sequence[str], answers: Sequence[str]) -> Any:
        """Model inputs for these examples, labels masked to the answer tokens."""
        torch, _, _ = lora_deps()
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


class LoraHaltingModel:
    """A base VLM with a halting adapter: scores frames as P(halt); an RVH ``Scorer`` too."""

    name = "lora_vlm"

    def __init__(self, model: Any, processor: Any) -> None:
        self.model = model
        self._enc = AnswerEncoder(processor)

    def answer_logprobs(self, image: Any, prompt: str) -> dict[str, float]:
        """Summed log-probability of each answer's tokens (end of turn included)."""
        torch, _, _ = lora_deps()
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
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """Score 1 - P(halt) with the prompt built from the snippet (depth is not used)."""
        del depth
        dist, bearing = passage_geometry(pose, snippet.passage_segment)
        prompt = halting_question(
            instruction=snippet.instruction,
            target_passage=snippet.target_passage,
            from_area=snippet.from_area,
            to_area=snippet.to_area,
            distance_m=dist,
            bearing_rad=bearing,
        )
        p = self.p_halt(rgb, prompt)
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
        UserError: The folder is not an adapter saved by ``haltnav train lora`` and no base is
            given.
        DependencyMissing: torch, transformers or peft is not installed.
    """
    _, transformers, peft = lora_deps()
    d = Path(adapter_dir)
    if not (d / "adapter_config.json").is_file():
        raise UserError(f"{d} holds no adapter_config.json; is it a LoRA adapter folder?")
    if base_model is None:
        meta_path = d / ADAPTER_META
        if not meta_path.is_file():
            raise UserError(f"{d} has no {ADAPTER_META}; pass base_model")
        base_model = json.loads(meta_path.read_text())["base_model"]
    _, base = load_base_model(base_model)
    try:
        processor = transformers.AutoProcessor.from_pretrained(str(d), local_files_only=True)
    except (OSError, ValueError):
        processor, _ = load_base_model(base_model)
    model = peft.PeftModel.from_pretrained(base, str(d), is_trainable=False)
    model.eval()
    return LoraHaltingModel(model, processor)
