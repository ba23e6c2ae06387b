"""VLMScorer on a tiny random Llava built from a config and loaded through from_pretrained."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.testing import check_scorer
from haltnav_agent.types import Pose, Snippet, Target

torch = pytest.importorskip("torch")
transformers = pytest.importorskip("transformers")

from haltnav_agent.rvh.vlm_scorer import VLMScorer  # noqa: E402
from haltnav_agent.synth.tiny_vlm import build_tiny_vlm  # noqa: E402

# The tiny tokenizer's vocabulary: the words of the bundled prompt, so that few map to <unk>.
VOCAB_TEXT = (
    "A mobile robot is following this instruction : heading for the passage about m away , "
    "straight ahead to left right Look at camera image . Can drive there and through with no "
    "closed door people boxes signs or other obstacles in way ? Answer Yes No yes no USER "
    "ASSISTANT go"
)
WORDS = tuple(VOCAB_TEXT.split())

CHAT_TEMPLATE = (
    "{% for m in messages %}USER: {% for c in m['content'] %}{% if c['type'] == 'image' %}"
    "<image>\n{% else %}{{ c['text'] }}{% endif %}{% endfor %}{% endfor %}"
    "{% if add_generation_prompt %} ASSISTANT:{% endif %}"
)

SNIP = Snippet(
    instruction="go through the door",
    target=Target(3.6, 0.0),
    target_passage="door-7",
    passage_segment=((3.0, -0.45), (3.0, 0.45)),
)


def build_tiny_llava(
    folder: Path, *, chat_template: str | None = None, zero_head: bool = False
) -> Path:
    """The package's tiny random Llava, over the prompt's words (each one token)."""
    return build_tiny_vlm(folder, words=WORDS, chat_template=chat_template, zero_head=zero_head)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tiny_llava(tmp_path_factory.mktemp("tiny-llava"))


@pytest.fixture(scope="module")
def scorer(tiny: Path) -> VLMScorer:
    return VLMScorer(tiny)


def frame(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (240, 320, 3), dtype=np.uint8)


def test_score_in_range_deterministic_and_explained(scorer: VLMScorer) -> None:
    a = scorer.score(frame(0), None, SNIP, Pose(0.0, 0.0))
    b = scorer.score(frame(0), None, SNIP, Pose(0.0, 0.0))
    assert 0.0 <= a.score <= 1.0 and a.status == "ok" and a.scorer == "vlm"
    assert a.score == b.score
    m = re.search(r"P\(yes\)=([0-9.]+), P\(no\)=([0-9.]+)", a.explanation)
    assert m, a.explanation
    assert float(m.group(1)) == pytest.approx(a.evidence["p_yes"], abs=5e-4)
    assert float(m.group(2)) == pytest.approx(a.evidence["p_no"], abs=5e-4)
    ev = a.evidence
    assert a.score == pytest.approx(ev["p_yes"] / (ev["p_yes"] + ev["p_no"]), rel=1e-4)


def test_score_is_read_from_the_last_token_distribution(scorer: VLMScorer, tiny: Path) -> None:
    from PIL import Image
    from transformers import AutoModelForImageTextToText, AutoProcessor

    proc = AutoProcessor.from_pretrained(tiny)
    model = AutoModelForImageTextToText.from_pretrained(tiny).eval()
    text = scorer.prompt_text(SNIP, Pose(0.0, 0.0))
    inputs = proc(images=Image.fromarray(frame(3)), text=text, return_tensors="pt")
    with torch.no_grad():
        probs = torch.softmax(model(**inputs).logits[0, -1], dim=-1)
    tok = proc.tokenizer
    yes = sum(float(probs[tok.convert_tokens_to_ids(w)]) for w in ("Yes", "yes"))
    no = sum(float(probs[tok.convert_tokens_to_ids(w)]) for w in ("No", "no"))
    res = scorer.score(frame(3), None, SNIP, Pose(0.0, 0.0))
    assert res.score == pytest.approx(yes / (yes + no), rel=1e-5)
    assert len(scorer.yes_ids) == 2 and len(scorer.no_ids) == 2  # "Yes"/"yes", "No"/"no"


def test_the_image_reaches_the_model(scorer: VLMScorer) -> None:
    scores = {scorer.score(frame(s), None, SNIP, Pose(0.0, 0.0)).score for s in range(4)}
    assert len(scores) > 1


def test_uniform_model_scores_one_half(tmp_path: Path) -> None:
    s = VLMScorer(build_tiny_llava(tmp_path, zero_head=True))
    res = s.score(frame(1), None, SNIP, Pose(0.0, 0.0))
    assert res.score == pytest.approx(0.5)
    assert res.evidence["p_yes"] == pytest.approx(
        2 / s.model.config.text_config.vocab_size, rel=1e-3
    )


def test_prompt_carries_the_snippet(scorer: VLMScorer) -> None:
    text = scorer.prompt_text(SNIP, Pose(0.0, 0.0, yaw=math.radians(20)))
    assert text.startswith("USER: <image>\n") and text.endswith(" ASSISTANT:")
    assert '"go through the door"' in text and "passage door-7" in text
    assert "about 3.0 m away, slightly to the right" in text
    assert "#" not in text  # comment lines of the prompt file are dropped


def test_chat_template_is_used_when_the_processor_has_one(tmp_path: Path) -> None:
    s = VLMScorer(build_tiny_llava(tmp_path, chat_template=CHAT_TEMPLATE))
    text = s.prompt_text(SNIP, Pose(0.0, 0.0))
    assert text.startswith("USER: <image>\nA mobile robot") and text.endswith(" ASSISTANT:")
    assert 0.0 <= s.score(frame(2), None, SNIP, Pose(0.0, 0.0)).score <= 1.0


def test_custom_prompt_file(tiny: Path, tmp_path: Path) -> None:
    p = tmp_path / "q.txt"
    p.write_text("# comment\nIs the way to $passage free? Answer Yes or No.\n")
    s = VLMScorer(tiny, prompt_file=p)
    assert s.prompt_text(SNIP, Pose(0.0, 0.0)).endswith(
        "Is the way to door-7 free? Answer Yes or No. ASSISTANT:"
    )
    bad = tmp_path / "bad.txt"
    bad.write_text("Is $door free?")
    with pytest.raises(UserError, match=r"unknown or malformed placeholders \['door'\]"):
        VLMScorer(tiny, prompt_file=bad)


def test_errors_name_the_problem(tiny: Path, tmp_path: Path) -> None:
    with pytest.raises(UserError, match="none of .* is a single token"):
        VLMScorer(tiny, yes_token="Absolutely")
    with pytest.raises(UserError, match="cannot load a model from"):
        VLMScorer(tmp_path / "nothing-here")
    with pytest.raises(UserError, match="no prompt template"):
        VLMScorer(tiny, prompt_file="missing.txt")


def test_conformance(scorer: VLMScorer) -> None:
    check_scorer(scorer)
