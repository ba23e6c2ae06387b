"""Schema-constrained decoding over a hand-made vocabulary and fake language models (no torch)."""

from __future__ import annotations

import json
import string
from collections.abc import Sequence
from typing import Any, Literal

import jsonschema
import numpy as np
import numpy.typing as npt
import pytest
from pydantic import BaseModel, Field

from haltnav_agent.agent.codecs.hermes import parse_tool_calls
from haltnav_agent.agent.llm.constrained import SchemaDecoder
from haltnav_agent.agent.llm.json_numbers import number_feasible
from haltnav_agent.agent.llm.vocab import TokenTrie, VocabIndex
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import ToolSpec

MULTI = [
    '": "', '", "', '{"', '"}', '",', "name", "arguments", "passage_id", "p1", "p12", "10",
    " the", " door", "true", "false", "<tool_call>", "</tool_call>", "\\n", "--", "0.", "<|ctl|>",
]  # fmt: skip
TEXTS = ["<s>", *string.printable, *MULTI]
SPECIAL = {0, TEXTS.index("<|ctl|>")}
BY_TEXT = {t: i for i, t in enumerate(TEXTS) if i not in SPECIAL}


def encode(text: str) -> list[int]:
    ids, i = [], 0
    while i < len(text):
        tok = max((t for t in BY_TEXT if text.startswith(t, i)), key=len)
        ids.append(BY_TEXT[tok])
        i += len(tok)
    return ids


def decode(ids: Sequence[int]) -> str:
    return "".join(TEXTS[i] for i in ids)


VOCAB = VocabIndex(TEXTS, encode, decode, special_ids=SPECIAL, size=len(TEXTS) + 3)
PROMPT = encode("<|im_start|>assistant\n")


class RandomLM:
    """Logits from a seeded generator: a model with no idea what it is doing."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.fed: list[int] = []

    def feed(self, ids: Sequence[int]) -> npt.NDArray[np.float64]:
        self.fed.extend(ids)
        return self.rng.normal(0.0, 3.0, VOCAB.size)


class WantLM:
    """Prefers, at every step, the longest token that continues ``want`` after the prompt."""

    def __init__(self, want: str) -> None:
        self.want = want
        self.fed: list[int] = []
        self.calls = 0

    def feed(self, ids: Sequence[int]) -> npt.NDArray[np.float64]:
        self.fed.extend(ids)
        self.calls += 1
        rest = self.want[len(decode(self.fed[len(PROMPT) :])) :]
        return np.array(
            [len(t) if t and rest.startswith(t) else -5.0 for t in VOCAB.texts], dtype=np.float64
        )


class _Args(BaseModel):
    model_config = {"extra": "forbid"}


class SubgraphArgs(_Args):
    center: str = Field("robot", description='An area or "robot".')
    hops: int = Field(2, ge=0, le=4)


class DispatchArgs(_Args):
    # "exactly one of target_passage or goal", the JSON Schema way.
    model_config = {
        "extra": "forbid",
        "json_schema_extra": {"oneOf": [{"required": ["target_passage"]}, {"required": ["goal"]}]},
    }

    instruction: str = Field(min_length=1, max_length=40)
    target_passage: str | None = None
    goal: str | None = None


class InvalidateArgs(_Args):
    passage_id: str
    reason: str = Field("blocked", max_length=20)


class Pose(BaseModel):
    x: float = Field(ge=-50, le=50)
    y: float = Field(ge=-50, le=50)
    level: int = Field(0, ge=-3, le=12)


class GoToArgs(_Args):
    pose: Pose
    mode: Literal["walk", "drive"]
    waypoints: list[str] = Field(default_factory=list, max_length=3)
    speed: float = Field(0.5, gt=0, lt=2)


class FinishArgs(_Args):
    success: bool
    message: str = Field("", max_length=30)


class NoArgs(_Args):
    pass


def spec(name: str, model: type[BaseModel]) -> ToolSpec:
    params = model.model_json_schema()
    params.pop("title", None)
    return ToolSpec(name=name, description=name, parameters=params)


TOOLS = [
    spec("query_osmag_subgraph", SubgraphArgs),
    spec("dispatch_snippet", DispatchArgs),
    spec("invalidate_passage", InvalidateArgs),
    spec("go_to", GoToArgs),
    spec("finish", FinishArgs),
    spec("replan", NoArgs),
]
BY_NAME = {t.name: t for t in TOOLS}
ALLOWED = {"passage_id": ("p1", "p12", "door-7"), "target_passage": ("p1", "p12")}


def check_valid(call: Any) -> None:
    jsonschema.validate(call.arguments, BY_NAME[call.name].parameters)
    parsed = parse_tool_calls(call.text).tool_calls
    assert len(parsed) == 1 and parsed[0].parse_error is None, call.text
    assert (parsed[0].name, parsed[0].arguments) == (call.name, call.arguments)


@pytest.mark.parametrize("seed", range(40))
def test_random_model_always_yields_schema_valid_calls(seed: int) -> None:
    dec = SchemaDecoder(RandomLM(seed), VOCAB, temperature=1.0 if seed % 2 else 0.0,
                        rng=np.random.default_rng(seed))  # fmt: skip
    call = dec.tool_call(PROMPT, TOOLS, allowed_values=ALLOWED)
    assert call.status == "ok"
    check_valid(call)
    if "passage_id" in call.arguments:
        assert call.arguments["passage_id"] in ALLOWED["passage_id"]
    if call.name == "dispatch_snippet":
        # the oneOf branch: exactly one of the two, and a passage only from the allowed set
        assert ("target_passage" in call.arguments) != ("goal" in call.arguments)
        assert call.arguments.get("target_passage", "p1") in ALLOWED["target_passage"]


@pytest.mark.parametrize("name", [t.name for t in TOOLS])
def test_forced_tool_choice_for_every_schema(name: str) -> None:
    for seed in range(8):
        call = SchemaDecoder(RandomLM(seed), VOCAB).tool_call(
            PROMPT, TOOLS, allowed_values=ALLOWED, tool_choice=name
        )
        assert call.name == name
        check_valid(call)


def test_follows_the_model_when_its_wish_is_valid() -> None:
    want = (
        '<tool_call>\n{"name": "invalidate_passage", "arguments": {"passage_id": "p12", '
        '"reason": "the door"}}\n</tool_call>'
    )
    lm = WantLM(want)
    call = SchemaDecoder(lm, VOCAB).tool_call(PROMPT, TOOLS, allowed_values=ALLOWED)
    assert call.text == want
    assert call.arguments == {"passage_id": "p12", "reason": "the door"}
    # Forced stretches are fed in one go: far fewer forward passes than tokens.
    assert lm.calls == call.choices < call.tokens


def test_optional_keys_are_the_models_choice() -> None:
    seen: set[tuple[str, ...]] = set()
    for seed in range(30):
        call = SchemaDecoder(RandomLM(seed), VOCAB).tool_call(
            PROMPT, TOOLS, allowed_values=ALLOWED, tool_choice="query_osmag_subgraph"
        )
        seen.add(tuple(call.arguments))
    assert () in seen and len(seen) >= 3  # none, one or both, in any order the model picks


def test_one_of_branch_follows_the_model() -> None:
    want = (
        '<tool_call>\n{"name": "dispatch_snippet", "arguments": {"instruction": "go", '
        '"goal": "the kitchen"}}\n</tool_call>'
    )
    call = SchemaDecoder(WantLM(want), VOCAB).tool_call(PROMPT, TOOLS, allowed_values=ALLOWED)
    assert call.arguments == {"instruction": "go", "goal": "the kitchen"}
    check_valid(call)


def test_numbers_bounds_and_prefix_choices() -> None:
    want = (
        '<tool_call>\n{"name": "go_to", "arguments": {"pose": {"x": -12.5, "y": 3, '
        '"level": 10}, "mode": "drive", "speed": 1.25}}\n</tool_call>'
    )
    call = SchemaDecoder(WantLM(want), VOCAB).tool_call(PROMPT, TOOLS)
    assert call.arguments["pose"] == {"x": -12.5, "y": 3, "level": 10}
    assert call.arguments["mode"] == "drive" and call.arguments["speed"] == 1.25
    check_valid(call)


def test_model_wish_outside_the_allowed_set_is_overruled() -> None:
    want = '<tool_call>\n{"name": "invalidate_passage", "arguments": {"passage_id": "kitchen"}}'
    call = SchemaDecoder(WantLM(want), VOCAB).tool_call(
        PROMPT, TOOLS, allowed_values={"passage_id": ("p1", "p12")}
    )
    assert call.arguments["passage_id"] in ("p1", "p12")
    want_hops = '<tool_call>\n{"name": "query_osmag_subgraph", "arguments": {"hops": 9}}'
    call = SchemaDecoder(WantLM(want_hops), VOCAB).tool_call(PROMPT, TOOLS)
    assert 0 <= call.arguments.get("hops", 0) <= 4
    check_valid(call)


def test_free_string_respects_length_and_escaping() -> None:
    want = '<tool_call>\n{"name": "finish", "arguments": {"success": true, "message": "' + (
        'he said \\"hi\\" ' * 10
    )
    call = SchemaDecoder(WantLM(want), VOCAB).tool_call(PROMPT, TOOLS, tool_choice="finish")
    assert call.arguments["success"] is True
    msg = call.arguments.get("message", "")
    assert len(msg) <= 30 and '"' not in msg and "\\" not in msg
    check_valid(call)


def test_errors_are_llm_errors() -> None:
    dec = SchemaDecoder(RandomLM(0), VOCAB)
    with pytest.raises(LLMError, match="at least one tool"):
        dec.tool_call(PROMPT, [])
    with pytest.raises(LLMError, match="'fly' is not one of"):
        dec.tool_call(PROMPT, TOOLS, tool_choice="fly")
    with pytest.raises(LLMError, match="no allowed values for argument 'passage_id'"):
        dec.tool_call(
            PROMPT, TOOLS, tool_choice="invalidate_passage", allowed_values={"passage_id": ()}
        )


def test_number_feasibility() -> None:
    def ok(text: str, lo: float, hi: float, scale: int = 1) -> bool:
        return number_feasible(text, round(lo * scale), round(hi * scale), scale)

    assert not ok("", 0, 4) and ok("3", 0, 4) and not ok("5", 0, 4) and not ok("10", 0, 4)
    assert not ok("01", 0, 100) and ok("1", 10, 19) and not ok("2", 10, 19)
    assert ok("-", -3, 12) and not ok("-", 0, 5)
    assert not ok("-0", -5, 5) and ok("0", -5, 5) and ok("-1", -12, -10)
    assert not ok("1.", 0, 9)  # integers take no decimals
    assert ok("1.", 0, 2, 1000) and ok("1.9", 1.5, 2, 1000) and not ok("1.4", 1.5, 2, 1000)
    assert (
        ok("2.", 0, 2, 1000)
        and not ok("2.1", 0, 2, 1000)
        and ok("0.", 0, 2, 1000)
        and not ok("0.1234", 0, 2, 1000)
    )
    assert ok("-12.5", -50, 50, 1000) and not ok("-51", -50, 50, 1000)


def test_vocab_index_masks_and_trie() -> None:
    assert not VOCAB.string_safe[TEXTS.index('"}')] and VOCAB.quote_start[TEXTS.index('"}')]
    assert not VOCAB.string_safe[0] and not VOCAB.string_safe[TEXTS.index("\n")]
    assert VOCAB.size == len(TEXTS) + 3 and VOCAB.texts[-1] == ""
    trie = TokenTrie.build([("p1", encode("p1")), ("p12", encode("p12"))])
    assert trie.children[BY_TEXT["p1"]].value == "p1"
    with pytest.raises(ValueError, match="encodes to no tokens"):
        TokenTrie.build([("", [])])
    assert json.loads('"' + "x" + '"') == "x"


@pytest.mark.parametrize(
    ("tool", "want_args"),
    [
        ("finish", '{"success": true, "message": "the door."}'),
        ("dispatch_snippet", '{"instruction": "the door.", "target_passage": "p1"}'),
    ],
)
def test_a_string_closes_with_a_token_that_holds_the_quote(tool: str, want_args: str) -> None:
    # BPE vocabularies merge the closing quote with its neighbours ('area."', 'area.",'): a
    # model whose next token is one of those must be able to end the string there, not be
    # forced to write on to the length cap.
    texts = [*TEXTS, '."', '.",']
    by_text = {t: i for i, t in enumerate(texts) if i not in SPECIAL}

    def enc(text: str) -> list[int]:
        ids, i = [], 0
        while i < len(text):
            tok = max((t for t in by_text if text.startswith(t, i)), key=len)
            ids.append(by_text[tok])
            i += len(tok)
        return ids

    def dec(ids: Sequence[int]) -> str:
        return "".join(texts[i] for i in ids)

    vocab = VocabIndex(texts, enc, dec, special_ids=SPECIAL)
    want = f'<tool_call>\n{{"name": "{tool}", "arguments": {want_args}}}\n</tool_call>'
    prompt = enc("<|im_start|>assistant\n")

    class CanonicalLM:
        """Scores only the next token of ``want``'s own tokenization (as a trained model does)."""

        def __init__(self) -> None:
            self.fed: list[int] = []

        def feed(self, ids: Sequence[int]) -> npt.NDArray[np.float64]:
            self.fed.extend(ids)
            nxt = enc(want[len(dec(self.fed[len(prompt) :])) :])[0]
            scores = np.full(len(texts), -5.0)
            scores[nxt] = 10.0
            return scores

    call = SchemaDecoder(CanonicalLM(), vocab).tool_call(
        prompt, TOOLS, allowed_values=ALLOWED, tool_choice=tool
    )
    assert call.arguments == json.loads(want_args)
    assert call.text == want


def test_allowed_boolean_is_forced_as_a_boolean() -> None:
    want = '<tool_call>\n{"name": "finish", "arguments": {"success": false}}\n</tool_call>'
    call = SchemaDecoder(WantLM(want), VOCAB).tool_call(
        PROMPT, TOOLS, tool_choice="finish", allowed_values={"success": ("true",)}
    )
    assert call.arguments["success"] is True
    check_valid(call)
