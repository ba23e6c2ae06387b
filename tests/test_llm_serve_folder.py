"""The transformers-serve folder: files written, the template's prefill, the response template."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from haltnav_agent.agent.llm.serve_folder import (
    HERMES_RESPONSE_TEMPLATE,
    SERVE_TEMPLATE_KWARGS,
    write_serve_folder,
)
from haltnav_agent.errors import UserError
from haltnav_agent.resources import prompt_path

TEMPLATE = prompt_path("hermes_tools.j2").read_text(encoding="utf-8")


def fn(name: str, props: dict[str, Any], required: list[str]) -> dict[str, Any]:
    params = {"type": "object", "properties": props, "required": required}
    return {
        "type": "function",
        "function": {"name": name, "description": name, "parameters": params},
    }


DISPATCH = fn(
    "dispatch_snippet",
    {"instruction": {"type": "string"}, "target_passage": {"type": "string", "enum": ["-2"]}},
    ["instruction", "target_passage"],
)
FINISH = fn(
    "finish",
    {"success": {"type": "boolean", "enum": [True]}, "message": {"type": "string"}},
    ["success"],
)
ROUTE = fn("get_route", {"goal": {"type": "string", "enum": ["toilet", "bath"]}}, ["goal"])
REPLAN = fn("replan", {}, [])


def choose(ids: list[str]) -> dict[str, Any]:
    """A dispatch with several doors to choose from."""
    return fn(
        "dispatch_snippet",
        {"instruction": {"type": "string"}, "target_passage": {"type": "string", "enum": ids}},
        ["instruction", "target_passage"],
    )


@pytest.fixture
def source(tmp_path: Path) -> Path:
    src = tmp_path / "converted"
    src.mkdir()
    (src / "model.safetensors").write_bytes(b"weights")
    (src / "tokenizer.json").write_text("{}")
    (src / "config.json").write_text(
        json.dumps({"model_type": "llama", "quantization_config": {"quant_method": "gguf"}})
    )
    (src / "tokenizer_config.json").write_text(json.dumps({"eos_token": "<|im_end|>"}))
    (src / "generation_config.json").write_text(json.dumps({"eos_token_id": 2}))
    (src / "chat_template.jinja").write_text("{{ 'the model own template' }}")
    return src


def test_folder_has_what_transformers_serve_needs(source: Path, tmp_path: Path) -> None:
    folder = write_serve_folder(tmp_path / "serve", source=source)
    out = folder.path
    assert folder.status == "written" and folder.model_id == str(out)
    assert (out / "model.safetensors").read_bytes() == b"weights"
    assert (out / "model.safetensors").resolve() == (source / "model.safetensors").resolve()
    assert json.loads((out / "config.json").read_text()) == {"model_type": "llama"}
    tok = json.loads((out / "tokenizer_config.json").read_text())
    assert tok["response_template"] == HERMES_RESPONSE_TEMPLATE and tok["eos_token"] == "<|im_end|>"
    gen = json.loads((out / "generation_config.json").read_text())
    assert gen == {"eos_token_id": 2, "stop_strings": ["</tool_call>"]}
    assert (out / "chat_template.jinja").read_text() == TEMPLATE
    cmd = folder.command(port=8123)
    assert cmd[:3] == ["transformers", "serve", str(out)] and "8123" in cmd
    assert json.loads(cmd[cmd.index("--chat-template-kwargs") + 1]) == SERVE_TEMPLATE_KWARGS
    again = write_serve_folder(out, source=source)  # rewriting over itself is fine
    assert (again.path / "model.safetensors").read_bytes() == b"weights"


def test_not_a_model_folder_is_a_user_error(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="not a Hugging Face model folder"):
        write_serve_folder(tmp_path / "serve", source=tmp_path)


def render(tools: list[dict[str, Any]], **kwargs: Any) -> str:
    chat_utils = pytest.importorskip("transformers.utils.chat_template_utils")
    rendered, _ = chat_utils.render_jinja_template(
        [[{"role": "user", "content": "go"}]],
        tools=tools,
        chat_template=TEMPLATE,
        add_generation_prompt=True,
        **kwargs,
    )
    text: str = rendered[0]
    return text[text.rindex("<|im_start|>assistant\n") :]


@pytest.mark.parametrize(
    "tools, prefill",
    [
        ([DISPATCH, FINISH], "<tool_call>\n"),
        (
            [DISPATCH],
            '<tool_call>\n{"name": "dispatch_snippet", "arguments": {"target_passage": "-2", '
            '"instruction": "',
        ),
        ([FINISH], '<tool_call>\n{"name": "finish", "arguments": {"success": true}}'),
        ([ROUTE], '<tool_call>\n{"name": "get_route", "arguments": {"goal": "'),
        # The id to choose is opened before the free instruction, with what every id starts
        # with: SmolLM2-135M then writes the rest of the id and the instruction.
        (
            [choose(["-200007", "-200006"])],
            '<tool_call>\n{"name": "dispatch_snippet", "arguments": {"target_passage": "-20000',
        ),
        (
            [choose(["a\\1", "a\\2"])],
            '<tool_call>\n{"name": "dispatch_snippet", "arguments": {"target_passage": "a\\\\',
        ),
        (
            [choose(["door", "gate"])],
            '<tool_call>\n{"name": "dispatch_snippet", "arguments": {"target_passage": "',
        ),
        ([REPLAN], '<tool_call>\n{"name": "replan", "arguments": {'),
    ],
)
def test_required_tool_choice_prefills_what_the_schema_fixes(
    tools: list[dict[str, Any]], prefill: str
) -> None:
    assert render(tools, **SERVE_TEMPLATE_KWARGS) == "<|im_start|>assistant\n" + prefill
    # Without the template argument the prompt is the codec's text, with no prefill.
    assert render(tools) == "<|im_start|>assistant\n"


def test_response_template_reads_a_prefilled_call() -> None:
    parsing = pytest.importorskip("transformers.utils.chat_parsing.response_parser")
    prompt = "<|im_start|>user\ngo<|im_end|>\n" + render([FINISH], **SERVE_TEMPLATE_KWARGS)
    parsed = parsing.parse_response("\n</tool_call>", HERMES_RESPONSE_TEMPLATE, prefix=prompt)
    (call,) = parsed["tool_calls"]
    assert call["function"] == {"name": "finish", "arguments": {"success": True}}
    prompt = "<|im_start|>user\ngo<|im_end|>\n" + render([DISPATCH], **SERVE_TEMPLATE_KWARGS)
    parsed = parsing.parse_response('Go."}}\n</tool_call>', HERMES_RESPONSE_TEMPLATE, prefix=prompt)
    (call,) = parsed["tool_calls"]
    assert call["function"]["arguments"] == {"target_passage": "-2", "instruction": "Go."}
