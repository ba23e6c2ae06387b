"""LoRA SFT smoke run on a tiny locally built LLaVA: trains, saves, loads back, scores a frame."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from synth_support import toy_frames

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Scorer
from haltnav_agent.synth.dataset import DatasetWriter
from haltnav_agent.synth.records import load_split

pytest.importorskip("peft")
pytest.importorskip("transformers")


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from haltnav_agent.synth.tiny_vlm import build_tiny_vlm

    root = tmp_path_factory.mktemp("lora")
    with DatasetWriter(root / "data") as w:
        for f in toy_frames(n_scenes=4, per_scene=2):
            w.add(f)
    return root / "data", build_tiny_vlm(root / "tiny")


def test_answer_tokens_only_are_supervised(setup: tuple[Path, Path]) -> None:
    from haltnav_agent.rvh.lora_scorer import AnswerEncoder, load_base_model
    from haltnav_agent.synth.lora import _pil

    data, model = setup
    processor, _ = load_base_model(model)
    enc = AnswerEncoder(processor)
    recs = load_split(data, "train")[:2]
    batch = enc.batch(
        [_pil(r.image) for r in recs], [r.prompt for r in recs], [r.answer for r in recs]
    )
    tok = processor.tokenizer
    for i, r in enumerate(recs):
        kept = batch["labels"][i][batch["labels"][i] != -100].tolist()
        text = tok.decode(kept)
        # The supervised tokens are the answer and the end of the turn, never the prompt.
        assert text.strip().startswith(r.answer) and "traversable" not in text and len(kept) <= 6


def test_train_save_load_score(setup: tuple[Path, Path], tmp_path: Path) -> None:
    from haltnav_agent.rvh.lora_scorer import load_adapter
    from haltnav_agent.synth.lora import train_lora

    data, model = setup
    steps: list[int] = []
    res = train_lora(
        data,
        model,
        tmp_path / "adapter",
        steps=6,
        batch_size=2,
        lr=5e-3,
        on_step=lambda s, loss: steps.append(s),
    )
    assert res.status == "trained" and steps == list(range(1, 7))
    assert res.trainable_params > 0 and len(res.losses) == 6
    assert res.losses[-1] < res.losses[0]
    out = tmp_path / "adapter"
    assert (out / "adapter_config.json").is_file()
    assert (out / "adapter_model.safetensors").is_file()
    assert json.loads((out / "haltnav_lora.json").read_text())["steps"] == 6

    halting = load_adapter(out)
    assert isinstance(halting, Scorer)
    rec = load_split(data, "test")[0]
    p = halting.p_halt(rec.rgb(), rec.prompt)
    assert 0.0 < p < 1.0
    pose = rec.pose()
    assert pose is not None
    s = halting.score(rec.rgb(), rec.depth_m(), rec.snippet(), pose)
    assert s.score == pytest.approx(1.0 - p, abs=1e-4)
    # The scorer lives in rvh and is built by name like every other (old import kept).
    from haltnav_agent.rvh.lora_scorer import LoraHaltingModel
    from haltnav_agent.rvh.scorers import make_scorer
    from haltnav_agent.synth.lora import LoraHaltingModel as OldHome

    by_name = make_scorer("lora_vlm", adapter_dir=str(out))
    assert OldHome is LoraHaltingModel and isinstance(by_name, LoraHaltingModel)
    again = by_name.score(rec.rgb(), rec.depth_m(), rec.snippet(), pose)
    assert again.score == pytest.approx(s.score, abs=1e-4)


def test_bad_paths_and_targets(setup: tuple[Path, Path], tmp_path: Path) -> None:
    from haltnav_agent.rvh.lora_scorer import load_adapter
    from haltnav_agent.synth.lora import train_lora

    data, model = setup
    with pytest.raises(UserError, match="no config.json"):
        train_lora(data, tmp_path, tmp_path / "a", steps=1)
    with pytest.raises(UserError, match="match nothing"):
        train_lora(data, model, tmp_path / "a", steps=1, target_modules=["no_such_proj"])
    with pytest.raises(UserError, match="adapter_config.json"):
        load_adapter(tmp_path)
