"""Builds a tiny random-weight LLaVA (CLIP vision + Llama text) with its processor, offline.

No vision-language model ships in a wheel, so this is what proves the LoRA path in CI and what
``haltnav train tiny-vlm`` gives people who want to try the pipeline before pointing it at a
real model. It exercises the plumbing, not the behaviour: the weights are random.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from haltnav_agent.errors import DependencyMissing
from haltnav_agent.outputs import ensure_dir, output_errors

__all__ = ["CHAT_TEMPLATE", "build_tiny_vlm"]

# USER/ASSISTANT turns; an image part renders as the processor's <image> token, and the
# assistant turn ends with </s> so the answer's last token is the end of sequence.
CHAT_TEMPLATE = (
    "{% for m in messages %}{{ m['role'] | upper }}: "
    "{% if m['content'] is string %}{{ m['content'] }}{% else %}"
    "{% for c in m['content'] %}{% if c['type'] == 'image' %}<image>{{ '\\n' }}"
    "{% else %}{{ c['text'] }}{% endif %}{% endfor %}{% endif %}"
    "{% if m['role'] == 'assistant' %}</s>{% endif %}{{ '\\n' }}{% endfor %}"
    "{% if add_generation_prompt %}ASSISTANT: {% endif %}"
)

_CORPUS = (
    "You are the visual halting monitor of an indoor robot.",
    "Route: Office 101 -> Corridor A -> Lab 2 -> Stairs.",
    "Current leg: go through the door from corridor to the lab.",
    "Target passage: 123 (from Corridor to Room), 2.5 m away, 10 deg left.",
    "Is the way to passage 123 traversable? Answer halt or continue.",
    "halt",
    "continue",
)


def build_tiny_vlm(
    out_dir: str | Path,
    *,
    seed: int = 0,
    image_size: int = 30,
    corpus: Iterable[str] = _CORPUS,
    words: Iterable[str] | None = None,
    chat_template: str | None = CHAT_TEMPLATE,
    zero_head: bool = False,
) -> Path:
    """Save a tiny LLaVA model and processor to ``out_dir`` and return it.

    The tokenizer is a byte-level BPE trained on ``corpus`` (any text still encodes), or, with
    ``words``, a word-level one over exactly those words (each one token; others are ``<unk>``).
    The vision tower sees ``image_size`` pixels square in 6-pixel patches.

    Args:
        out_dir: Where to save the model and processor.
        seed: Seed of the random weights.
        image_size: Side of the square image the vision tower sees.
        corpus: Text the BPE tokenizer is trained on.
        words: A fixed vocabulary instead of the BPE tokenizer.
        chat_template: The processor's chat template; None for none.
        zero_head: Zero the output layer, so that every next token is equally likely.

    Raises:
        DependencyMissing: torch, transformers or tokenizers is not installed.
    """
    try:
        import torch
        from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
        from transformers import (
            CLIPVisionConfig,
            LlamaConfig,
            LlavaConfig,
            LlavaForConditionalGeneration,
            LlavaProcessor,
            PreTrainedTokenizerFast,
        )
        from transformers.models.clip import CLIPImageProcessorPil
    except ImportError:
        raise DependencyMissing("transformers", "train", "Building a tiny VLM") from None

    out = ensure_dir(out_dir)
    if words is None:
        bpe = Tokenizer(models.BPE())
        bpe.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
        bpe.decoder = decoders.ByteLevel()
        trainer = trainers.BpeTrainer(
            vocab_size=320,
            special_tokens=["<pad>", "<s>", "</s>", "<image>"],
            initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
            show_progress=False,
        )
        bpe.train_from_iterator(list(corpus) * 3, trainer=trainer)
        tok = PreTrainedTokenizerFast(
            tokenizer_object=bpe,
            bos_token="<s>",
            eos_token="</s>",
            pad_token="<pad>",
            extra_special_tokens={"image_token": "<image>"},
        )
    else:
        specials = ["<unk>", "<pad>", "<s>", "</s>", "<image>"]
        vocab = {w: i for i, w in enumerate(dict.fromkeys([*specials, *words]))}
        wl = Tokenizer(models.WordLevel(vocab, unk_token="<unk>"))
        wl.pre_tokenizer = pre_tokenizers.Sequence(
            [pre_tokenizers.WhitespaceSplit(), pre_tokenizers.Punctuation()]
        )
        tok = PreTrainedTokenizerFast(
            tokenizer_object=wl,
            unk_token="<unk>",
            bos_token="<s>",
            eos_token="</s>",
            pad_token="<pad>",
            extra_special_tokens={"image_token": "<image>"},
        )
    patch = 6
    processor = LlavaProcessor(
        image_processor=CLIPImageProcessorPil(
            size={"shortest_edge": image_size},
            crop_size={"height": image_size, "width": image_size},
        ),
        tokenizer=tok,
        patch_size=patch,
        vision_feature_select_strategy="default",
        chat_template=chat_template,
        image_token="<image>",
        num_additional_image_tokens=1,
    )
    vision = CLIPVisionConfig(
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=2,
        num_attention_heads=4,
        image_size=image_size,
        patch_size=patch,
        projection_dim=32,
    )
    text = LlamaConfig(
        vocab_size=len(tok),
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=2,
        num_attention_heads=4,
        num_key_value_heads=2,
        max_position_embeddings=512,
        pad_token_id=tok.pad_token_id,
        bos_token_id=tok.bos_token_id,
        eos_token_id=tok.eos_token_id,
    )
    image_id = tok.convert_tokens_to_ids("<image>")
    assert isinstance(image_id, int)
    cfg = LlavaConfig(
        vision_config=vision,
        text_config=text,
        image_token_index=image_id,
        vision_feature_select_strategy="default",
        vision_feature_layer=-1,
    )
    torch.manual_seed(seed)
    model = LlavaForConditionalGeneration(cfg)
    if zero_head:
        with torch.no_grad():
            model.lm_head.weight.zero_()
    with output_errors(out):
        model.save_pretrained(out)
        processor.save_pretrained(out)
    return out
