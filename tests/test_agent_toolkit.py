from __future__ import annotations

from pydantic import BaseModel, Field

from haltnav_agent.agent.toolkit import Tool, ToolBox, ToolOutput
from haltnav_agent.agent.tools import NAV_TOOLS
from haltnav_agent.errors import ToolRetry, UnknownPassage
from haltnav_agent.messages import ToolCall


class AddArgs(BaseModel):
    a: int = Field(ge=0)
    b: int = 1


class AddOut(ToolOutput):
    total: int = 0

    def to_text(self) -> str:
        return f"total={self.total}"


def add(ctx: list[int], args: AddArgs) -> AddOut:
    """Add two numbers.

    More text that is not part of the description.
    """
    if args.a == 13:
        raise ToolRetry("13 is unlucky; pick another")
    if args.a == 7:
        raise UnknownPassage("no passage with id '7'", element_id="7")
    ctx.append(args.a + args.b)
    return AddOut(status="ok", total=args.a + args.b)


def _box() -> ToolBox[list[int]]:
    return ToolBox([Tool.from_function(add)])


def test_schema_derived_from_signature() -> None:
    spec = _box().specs[0]
    assert spec.name == "add"
    assert spec.description == "Add two numbers."
    assert spec.parameters["properties"]["a"]["minimum"] == 0
    assert spec.parameters["required"] == ["a"]
    assert spec.result_schema is not None and "total" in spec.result_schema["properties"]


def test_call_ok_returns_text_and_data() -> None:
    ctx: list[int] = []
    res = _box().execute(ctx, ToolCall(id="c1", name="add", arguments={"a": 2, "b": 3}))
    assert not res.is_error and res.content == "total=5"
    assert res.data == {"status": "ok", "total": 5}
    assert res.tool_call_id == "c1" and ctx == [5]


def test_unknown_tool_lists_tools() -> None:
    res = _box().execute([], ToolCall(id="c", name="mul", arguments={}))
    assert res.is_error and "unknown tool 'mul'" in res.content and "add" in res.content


def test_malformed_arguments_echo_schema() -> None:
    call = ToolCall(id="c", name="add", arguments=None, raw_arguments="{a:", parse_error="bad JSON")
    res = _box().execute([], call)
    assert res.is_error and "bad JSON" in res.content and '"properties"' in res.content


def test_a_repaired_call_gets_its_note_after_the_answer() -> None:
    note = "read your arguments as {'a': 2}; ignored what followed"
    call = ToolCall(id="c", name="add", arguments={"a": 2}, raw_arguments="{...", repair_note=note)
    ok = _box().execute([], call)
    assert not ok.is_error and ok.content == f"total=3\n(note: {note})" and ok.data["total"] == 3
    bad = _box().execute([], call.model_copy(update={"arguments": {"a": 13}}))
    assert bad.is_error and bad.content.endswith(f"(note: {note})")


def test_validation_error_names_field() -> None:
    res = _box().execute([], ToolCall(id="c", name="add", arguments={"a": -1, "zz": 1}))
    assert res.is_error and "a:" in res.content


def test_retry_and_domain_errors_become_results() -> None:
    box = _box()
    r1 = box.execute([], ToolCall(id="c", name="add", arguments={"a": 13}))
    assert r1.is_error and "unlucky" in r1.content
    r2 = box.execute([], ToolCall(id="d", name="add", arguments={"a": 7}))
    assert r2.is_error and "no passage with id '7'" in r2.content


def test_not_executed_answers_every_call() -> None:
    calls = [ToolCall(id=f"c{i}", name="add", arguments={"a": i}) for i in range(3)]
    out = ToolBox.not_executed(calls, "run halted")
    assert [r.tool_call_id for r in out] == ["c0", "c1", "c2"]
    assert all(r.is_error and "run halted" in r.content for r in out)


def test_nav_tool_set() -> None:
    names = [t.name for t in NAV_TOOLS]
    assert names[:3] == ["query_osmag_subgraph", "get_route", "dispatch_snippet"]
    assert {"invalidate_passage", "block_area", "replan", "finish"} <= set(names)
    for t in NAV_TOOLS:
        assert t.description and t.spec.parameters["type"] == "object"
