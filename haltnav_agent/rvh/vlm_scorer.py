"""Local vision-language scorer (extra ``[local]``): P(yes) of an image-text transformers model.

The model is shown the RGB frame and the question in ``prompts/vlm_traversability.txt`` and
the score is read from the next-token distribution of the answer's first token:
``score = P(yes) / (P(yes) + P(no))``, where P(yes) sums the probabilities of every single-token
spelling of the yes answer (``" Yes"``, ``"Yes"``, ``"yes"`` ...) and P(no) likewise. No text is
generated, so a call costs one forward pass. No VLM weights ship with this project; the tests
build a tiny random Llava from a config and load it through the same ``from_pretrained`` path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from haltnav_agent.errors import DependencyMissing, UserError
from haltnav_agent.rvh.prompting import DEFAULT_PROMPT, load_prompt, render_question
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

__all__ = ["VLMScorer", "answer_token_ids"]

YES_TOKENS = (" Yes", "Yes", " yes", "yes", " YES", "YES")
NO_TOKENS = (" No", "No", " no", "no", " NO", "NO")


def answer_token_ids(tokenizer: Any, spellings: Sequence[str]) -> tuple[int, ...]:
    """Ids of the spellings that the tokenizer encodes as exactly one known token."""
    unk = getattr(tokenizer, "unk_token_id", None)
    ids: list[int] = []
    for s in spellings:
        enc = tokenizer.encode(s, add_special_tokens=False)
        if len(enc) == 1 and enc[0] != unk and enc[0] not in ids:
            ids.append(int(enc[0]))
    return tuple(ids)


class VLMScorer:
    """Asks a local image-text model whether the way to the passage is traversable.

    Args:
        model_path: A folder saved with ``save_pretrained`` (or a hub id already in the cache).
        processor_path: Where the processor is, if not beside the model.
        prompt_file: A bundled prompt's name or a path (placeholders ``$instruction``,
            ``$passage``, ``$distance``, ``$direction``).
        yes_token: Spellings of the yes answer; those that are one token are summed.
        no_token: Spellings of the no answer.
        device: Torch device.
        dtype: Torch dtype name (``"float32"``, ``"bfloat16"``); default: the checkpoint's.
        name: The scorer's name.

    Raises:
        DependencyMissing: torch or transformers is not installed.
        UserError: The model cannot be loaded, or no yes/no spelling is a single token.
    """

    def __init__(
        self,
        model_path: str | Path,
        *,
        processor_path: str | Path | None = None,
        prompt_file: str | Path = DEFAULT_PROMPT,
        yes_token: str | Sequence[str] = YES_TOKENS,
        no_token: str | Sequence[str] = NO_TOKENS,
        device: str = "cpu",
        dtype: str | None = None,
        name: str = "vlm",
    ) -> None:
        try:
            import torch
            from transformers import AutoModelForImageTextToText, AutoProcessor
        except ImportError as exc:
            pkg = "torch" if "torch" in str(exc) else "transformers"
            raise DependencyMissing(pkg, "local", "VLMScorer") from exc
        self.name = name
        self.model_path = str(model_path)
        self._torch = torch
        self._template = load_prompt(prompt_file)
        kwargs: dict[str, Any] = {}
        if dtype is not None:
            if not isinstance(getattr(torch, dtype, None), torch.dtype):
                raise UserError(f"VLMScorer: unknown dtype {dtype!r}")
            kwargs["dtype"] = getattr(torch, dtype)
        try:
            self.processor = AutoProcessor.from_pretrained(str(processor_path or model_path))
            auto_model: Any = AutoModelForImageTextToText  # its stubs reject a path argument
            self.model = auto_model.from_pretrained(str(model_path), **kwargs)
        except (OSError, ValueError, KeyError) as exc:
            raise UserError(f"VLMScorer: cannot load a model from {model_path}: {exc}") from exc
        self.model.to(device).eval()
        self.device = device
        tok = getattr(self.processor, "tokenizer", self.processor)
        yes = (yes_token,) if isinstance(yes_token, str) else tuple(yes_token)
        no = (no_token,) if isinstance(no_token, str) else tuple(no_token)
        self.yes_ids, self.no_ids = answer_token_ids(tok, yes), answer_token_ids(tok, no)
        if not self.yes_ids or not self.no_ids:
            raise UserError(
                f"VLMScorer: none of {list(yes if not self.yes_ids else no)} is a single token "
                f"of the tokenizer in {processor_path or model_path}; pass yes_token/no_token"
            )
        if set(self.yes_ids) & set(self.no_ids):
            raise UserError("VLMScorer: the yes and no spellings share a token id")
        self._image_token = getattr(self.processor, "image_token", None) or "<image>"
        self._has_chat_template = bool(getattr(self.processor, "chat_template", None))

    def prompt_text(self, snippet: Snippet, pose: Pose) -> str:
        """The full text the model sees (image placeholder included)."""
        question = render_question(self._template, snippet, pose)
        if self._has_chat_template:
            messages = [
                {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": question}]}
            ]
            return str(
                self.processor.apply_chat_template(
                    messages, add_generation_prompt=True, tokenize=False
                )
            )
        # The Llava-1.5 plain format, for processors saved without a chat template.
        return f"USER: {self._image_token}\n{question} ASSISTANT:"

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """One forward pass; the score is P(yes) / (P(yes) + P(no)) of the first answer token."""
        del depth
        from PIL import Image

        torch = self._torch
        image = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8))
        inputs = self.processor(
            images=image, text=self.prompt_text(snippet, pose), return_tensors="pt"
        ).to(self.device)
        with torch.inference_mode():
            logits = self.model(**inputs).logits[0, -1].float()
        probs = torch.softmax(logits, dim=-1)
        p_yes = float(probs[list(self.yes_ids)].sum())
        p_no = float(probs[list(self.no_ids)].sum())
        total = p_yes + p_no
        if not math.isfinite(total) or total <= 0.0:
            return TraversabilityScore(
                score=0.5,
                explanation=(
                    f"model gave no weight to yes or no (P(yes)={p_yes:.3g}, P(no)={p_no:.3g})"
                ),
                scorer=self.name,
                evidence={"p_yes": p_yes, "p_no": p_no},
                status="unavailable",
            )
        score = p_yes / total
        verdict = "traversable" if score >= 0.5 else "not traversable"
        return TraversabilityScore(
            score=score,
            explanation=f"VLM: {verdict}, P(yes)={p_yes:.3f}, P(no)={p_no:.3f} (score {score:.2f})",
            scorer=self.name,
            evidence={
                "p_yes": round(p_yes, 6),
                "p_no": round(p_no, 6),
                "answer_mass": round(total, 6),
                "prompt_tokens": int(inputs["input_ids"].shape[-1]),
                "model": Path(self.model_path).name,
            },
        )
