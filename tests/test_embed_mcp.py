"""The MCP server: tools listed from the ToolBox, a navigation run through them, stdio once."""

from __future__ import annotations

import json
import sys
from typing import Any

import pytest

pytest.importorskip("mcp")

from mcp import Client, StdioServerParameters  # noqa: E402

from haltnav_agent.agent.tools import make_toolbox  # noqa: E402
from haltnav_agent.embed import NavSession  # noqa: E402
from haltnav_agent.embed.mcp_server import build_mcp_server  # noqa: E402

BEDROOM_DOOR = "-200014"


@pytest.fixture
def anyio_backend() -> str:
    return "asyncio"


def _session(**kw: Any) -> NavSession:
    return NavSession.simulated("home_apartment", start="living_room", **kw)


async def _drive(c: Client, goal: str, max_turns: int = 30) -> list[str]:
    """A minimal client-side dispatcher: route, next passage, halts -> invalidate, finish."""
    log: list[str] = []
    route = await c.call_tool("get_route", {"goal": goal})
    for _ in range(max_turns):
        r = route.structured_content or {}
        assert not route.is_error and r["status"] == "ok", route.content
        if r["next_passage"]:
            args = {"instruction": "through the door", "target_passage": r["next_passage"]}
        else:
            args = {"instruction": "to the goal", "goal": "goal"}
        out = await c.call_tool("dispatch_snippet", args)
        d = out.structured_content or {}
        log.append(f"{args.get('target_passage') or 'goal'}:{d['status']}")
        if d["status"] == "halted":
            await c.call_tool("invalidate_passage", {"passage_id": d["passage"], "reason": "halt"})
            route = await c.call_tool("replan", {})
            continue
        if d["at_goal"] and "goal" in args:
            return log
        route = await c.call_tool("get_route", {"goal": goal})
    raise AssertionError(f"no arrival: {log}")


@pytest.mark.anyio
async def test_tools_are_listed_with_the_toolbox_schemas() -> None:
    session = _session()
    async with Client(build_mcp_server(session)) as c:
        listed = {t.name: t for t in (await c.list_tools()).tools}
    specs = {s.name: s for s in make_toolbox().specs}
    assert list(listed) == ["start_episode", "navigate", *specs]
    for name, spec in specs.items():
        assert listed[name].input_schema == spec.parameters
        assert listed[name].description == spec.description
        assert listed[name].output_schema is not None
        assert (
            listed[name].output_schema["properties"].keys()
            == spec.result_schema["properties"].keys()
        )  # type: ignore[index]
    assert listed["start_episode"].input_schema["required"] == ["goal"]


@pytest.mark.anyio
async def test_a_navigation_runs_through_the_tools() -> None:
    session = _session(obstacles=(BEDROOM_DOOR,))
    async with Client(build_mcp_server(session), raise_exceptions=True) as c:
        started = await c.call_tool("start_episode", {"goal": "master_bedroom"})
        assert not started.is_error and started.structured_content["status"] == "ok"  # type: ignore[index]
        around = await c.call_tool("query_osmag_subgraph", {"center": "robot", "hops": 1})
        assert "ROBOT" in around.content[0].text  # type: ignore[union-attr]
        log = await _drive(c, "master_bedroom")
        assert f"{BEDROOM_DOOR}:halted" in log and log[-1] == "goal:arrived"
        done = await c.call_tool("finish", {"success": True, "message": "in the bedroom"})
        assert not done.is_error and done.structured_content == {
            "status": "ok", "success": True, "message": "in the bedroom",
        }  # fmt: skip
        assert "episode finished: success" in done.content[0].text  # type: ignore[union-attr]
        belief = json.loads((await c.read_resource("haltnav://belief")).contents[0].text)  # type: ignore[union-attr]
        episode = json.loads((await c.read_resource("haltnav://episode")).contents[0].text)  # type: ignore[union-attr]
    assert BEDROOM_DOOR in belief["closed"]
    assert episode["status"] == "succeeded" and episode["halts"] >= 1
    ep = session.last_episode
    assert ep is not None and ep.success and BEDROOM_DOOR in ep.invalidated


@pytest.mark.anyio
async def test_bad_calls_are_error_results() -> None:
    async with Client(build_mcp_server(_session())) as c:
        unknown = await c.call_tool(
            "dispatch_snippet", {"instruction": "go", "target_passage": "no-such-door"}
        )
        assert unknown.is_error and "no-such-door" in unknown.content[0].text  # type: ignore[union-attr]
        assert unknown.structured_content == {
            "status": "error", "error": unknown.content[0].text.removeprefix("ERROR: "),  # type: ignore[union-attr]
        }  # fmt: skip
        invalid = await c.call_tool("query_osmag_subgraph", {"hops": 9})
        assert invalid.is_error and "hops" in invalid.content[0].text  # type: ignore[union-attr]
        early = await c.call_tool("finish", {"success": True})
        assert early.is_error and "not at the goal" in early.content[0].text  # type: ignore[union-attr]
        goal = await c.call_tool("start_episode", {"goal": "the moon"})
        assert not goal.is_error and (goal.structured_content or {})["status"] == "no_goal"
        empty = await c.call_tool("start_episode", {"goal": ""})
        assert not empty.is_error and (empty.structured_content or {})["status"] == "no_goal"


@pytest.mark.anyio
async def test_navigate_runs_a_whole_episode_in_one_call() -> None:
    async with Client(build_mcp_server(_session())) as c:
        out = await c.call_tool("navigate", {"goal": "study"})
    assert not out.is_error
    sc = out.structured_content or {}
    assert sc["status"] == "succeeded" and sc["summary"]["snippets"] >= 2


@pytest.mark.anyio
async def test_over_a_real_stdio_subprocess() -> None:
    code = "from haltnav_agent.cli import main; main()"
    params = StdioServerParameters(
        command=sys.executable,
        args=["-c", code, "mcp", "home_apartment", "--sim", "--from", "kitchen"],
    )
    async with Client(params) as c:
        names = [t.name for t in (await c.list_tools()).tools]
        assert "dispatch_snippet" in names and "start_episode" in names
        log = await _drive(c, "study")
        done = await c.call_tool("finish", {"success": True})
        episode = json.loads((await c.read_resource("haltnav://episode")).contents[0].text)  # type: ignore[union-attr]
    assert log[-1] == "goal:arrived" and not done.is_error
    assert episode["status"] == "succeeded"


@pytest.mark.anyio
async def test_cancelling_a_call_stops_the_robot() -> None:
    import time

    import anyio

    from haltnav_agent.agent.events import StepTaken

    session = _session()
    steps: list[int] = []

    def slow(ev: object) -> None:
        if isinstance(ev, StepTaken):
            steps.append(ev.step)
            time.sleep(0.05)  # a slow robot, so the call is still running when it is cancelled

    session.subscribe(slow)
    async with Client(build_mcp_server(session)) as c:
        await c.call_tool("start_episode", {"goal": "master_bedroom"})
        route = await c.call_tool("get_route", {"goal": "master_bedroom"})
        first = (route.structured_content or {})["next_passage"]
        with anyio.move_on_after(0.3) as scope:
            await c.call_tool("dispatch_snippet", {"instruction": "go", "target_passage": first})
        assert scope.cancelled_caught
        after = await c.call_tool("get_route", {"goal": "master_bedroom"})
    assert after.is_error and "cancelled" in after.content[0].text  # type: ignore[union-attr]
    ep = session.last_episode
    assert ep is not None and ep.status == "cancelled"
    assert len(steps) < 40


class _Gate:
    """Holds the robot at its first step until released, and records each call's cancel event."""

    def __init__(self, session: NavSession) -> None:
        import threading

        self.moving = threading.Event()
        self.release = threading.Event()
        self.events: dict[str, Any] = {}
        self._execute = session.execute
        session.execute = self.execute  # type: ignore[method-assign]
        session.subscribe(self.on_event)

    def on_event(self, ev: object) -> None:
        from haltnav_agent.agent.events import StepTaken

        if isinstance(ev, StepTaken) and not self.moving.is_set():
            self.moving.set()
            assert self.release.wait(60), "the test never released the robot"

    def execute(self, call: Any, **kw: Any) -> Any:
        self.events[call.name] = kw.get("cancel")
        return self._execute(call, **kw)

    async def until(self, done: Any) -> None:
        import anyio

        with anyio.fail_after(60):
            while not done():
                await anyio.sleep(0.01)


@pytest.mark.anyio
async def test_cancelling_another_clients_queued_call_leaves_a_navigation_running() -> None:
    import anyio

    session = _session()
    gate = _Gate(session)
    server = build_mcp_server(session)
    out: dict[str, Any] = {}
    async with Client(server) as a, Client(server) as b, anyio.create_task_group() as tg:

        async def navigate() -> None:
            out["navigate"] = await a.call_tool("navigate", {"goal": "study"})

        async def route() -> None:
            with anyio.CancelScope() as scope:
                out["route_scope"] = scope
                await b.call_tool("get_route", {"goal": "kitchen"})  # queued behind navigate

        tg.start_soon(navigate)
        await gate.until(gate.moving.is_set)
        tg.start_soon(route)
        await gate.until(lambda: "get_route" in gate.events)
        out["route_scope"].cancel()
        await gate.until(lambda: gate.events["get_route"].is_set())
        assert session.running  # the navigation was still under way when B gave up
        gate.release.set()
    result = out["navigate"]
    assert not result.is_error, result.content
    assert (result.structured_content or {})["status"] == "succeeded"
    assert not gate.events["navigate"].is_set()
    assert not session.episode_open  # the cancelled get_route never ran


@pytest.mark.anyio
async def test_cancelling_a_navigate_stops_it_and_nothing_else() -> None:
    import anyio

    session = _session()
    gate = _Gate(session)
    server = build_mcp_server(session)
    out: dict[str, Any] = {}
    async with Client(server) as a, Client(server) as b, anyio.create_task_group() as tg:

        async def navigate() -> None:
            with anyio.CancelScope() as scope:
                out["navigate_scope"] = scope
                await a.call_tool("navigate", {"goal": "master_bedroom"})

        async def route() -> None:
            out["route"] = await b.call_tool("get_route", {"goal": "kitchen"})

        tg.start_soon(navigate)
        await gate.until(gate.moving.is_set)
        tg.start_soon(route)
        await gate.until(lambda: "get_route" in gate.events)
        out["navigate_scope"].cancel()
        await gate.until(lambda: gate.events["navigate"].is_set())
        gate.release.set()
    ep = session.last_episode
    assert ep is not None and ep.goal == "master_bedroom"
    assert ep.status == "cancelled" and ep.steps < 5  # stopped at the step it was cancelled in
    route = out["route"]  # B's call, queued behind the cancelled navigate, ran normally
    assert not route.is_error, route.content
    assert (route.structured_content or {})["status"] == "ok"
    assert not gate.events["get_route"].is_set()


@pytest.mark.anyio
async def test_the_local_policy_can_come_from_an_http_policy_server() -> None:
    # What `haltnav mcp MAP --backend URL` builds: the simulator as robot, the policy remote.
    from haltnav_agent.executor.policies.http_server import PolicyServer

    with PolicyServer() as policy:
        session = NavSession.simulated("home_apartment", start="kitchen", policy=policy.url)
        async with Client(build_mcp_server(session)) as c:
            out = await c.call_tool("navigate", {"goal": "study"})
    assert not out.is_error and (out.structured_content or {})["status"] == "succeeded"


def test_without_the_mcp_package_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    from haltnav_agent.errors import DependencyMissing

    monkeypatch.setitem(sys.modules, "mcp", None)
    with pytest.raises(DependencyMissing, match=r"haltnav-agent\[mcp\]"):
        build_mcp_server(NavSession.simulated("home_apartment"))
