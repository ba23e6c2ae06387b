"""Reading the call inside tool-call arguments that do not parse (agent/llm/call_repair)."""

from __future__ import annotations

import json
from typing import Any

import pytest

from haltnav_agent.agent.llm.call_repair import repair_arguments, repair_call
from haltnav_agent.messages import ToolCall, ToolSpec

DISPATCH: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "instruction": {"type": "string", "description": "What the robot should do."},
        "target_passage": {"type": "string", "enum": ["-200006"]},
        "steps": {"type": "integer"},
    },
    "required": ["instruction", "target_passage"],
}
SPEC = ToolSpec(name="dispatch_snippet", description="Go.", parameters=DISPATCH)

# What SmolLM2-135M wrote through transformers serve: the call, then a copy of the tool schema.
SCHEMA_COPY = (
    '{"target_passage": "-200006", "instruction": "leave the kitchen through the door.", '
    '"description": "What the robot should do.", "parameters": {"additionalProperties": false, '
    '"maxLength": 400, "type": "string", "enum": ["-200006"]}}, "type": "function"}}\n'
)
WANTED = {"target_passage": "-200006", "instruction": "leave the kitchen through the door."}


def test_schema_copy_after_the_call_is_dropped_and_reported() -> None:
    fix = repair_arguments(SCHEMA_COPY, DISPATCH)
    assert fix.status == "repaired" and fix.arguments == WANTED
    rest = SCHEMA_COPY[SCHEMA_COPY.index('"description"') :].strip()
    assert fix.dropped.startswith(f"{len(rest)} characters from ")
    assert '"description": "What the robot' in fix.dropped
    assert json.dumps(WANTED) in fix.note and "ignored what followed" in fix.note


@pytest.mark.parametrize(
    "text",
    [
        # cut off at max_tokens inside the junk
        SCHEMA_COPY[: SCHEMA_COPY.index("maxLength") + 12],
        # a complete object and trailing junk
        json.dumps(WANTED) + '}\n{"name": "finish"',
        # a repeated key: the model started over
        json.dumps(WANTED)[:-1] + ', "instruction": "again',
    ],
)
def test_junk_after_a_complete_call_is_dropped(text: str) -> None:
    fix = repair_arguments(text, DISPATCH)
    assert fix.status == "repaired" and fix.arguments == WANTED and fix.dropped


def test_an_unclosed_object_is_closed() -> None:
    # What a stop sequence at the closing quote of the last argument leaves.
    fix = repair_arguments(json.dumps(WANTED)[:-1], DISPATCH)
    assert fix.status == "repaired" and fix.arguments == WANTED and fix.dropped == ""
    assert "not closed" in fix.note


@pytest.mark.parametrize(
    "text, reason",
    [
        ('{"target_passage": "-200006", "instruction": "leave the kit', "instruction"),
        ('{"description": "x", "target_passage": "-200006", "instruction": "go"}', "required"),
        ('{"target_passage": -200006, "instruction": "go"', "does not have its schema's type"),
        ('{"target_passage": "-200006", "instruction": true,', "does not have its schema's type"),
        ('{"target_passage": "-200006", "steps": true, "instruction": "go"', "schema's type"),
        ('"target_passage": "-200006"', "do not start with '{'"),
        ("", "do not start with '{'"),
        ("{" * 5000, "required"),
    ],
)
def test_what_is_no_call_stays_unrepairable(text: str, reason: str) -> None:
    fix = repair_arguments(text, DISPATCH)
    assert fix.status == "unrepairable" and fix.arguments is None and reason in fix.reason


def test_repair_call_touches_only_calls_that_did_not_parse() -> None:
    good = ToolCall(id="c", name="dispatch_snippet", arguments=WANTED, raw_arguments="{}")
    assert repair_call(good, [SPEC]) is good
    broken = ToolCall(
        id="c", name="dispatch_snippet", raw_arguments=SCHEMA_COPY, parse_error="Extra data"
    )
    fixed = repair_call(broken, [SPEC])
    assert fixed.arguments == WANTED and fixed.parse_error is None
    assert (
        fixed.raw_arguments == SCHEMA_COPY
        and fixed.repair_note == repair_arguments(SCHEMA_COPY, DISPATCH).note
    )
    # A tool that was not offered is not guessed at.
    other = broken.model_copy(update={"name": "finish"})
    assert repair_call(other, [SPEC]) is other
