"""The belief tools: reopen_passage and clear_block, the evidence a halt leaves, and re-probing."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.factory import build_sim_session
from haltnav_agent.agent.tools import make_toolbox
from haltnav_agent.messages import ToolCall, ToolResultMessage
from haltnav_agent.rvh.monitor import HaltingMonitor
from haltnav_agent.testing import ScriptedLLM, ScriptedScorer
from haltnav_agent.types import Halt, Pose, Snippet

BOX = make_toolbox()
HALLWAY, STUDY_DOOR, LIVING_DOOR, KITCHEN_DOOR = "-200002", "-200012", "-200009", "-200010"


@pytest.fixture(scope="module")
def session():  # type: ignore[no-untyped-def]
    return build_sim_session("home_apartment", llm=ScriptedLLM([]), monitor="none")


@pytest.fixture
def ctx(session) -> Iterator[NavContext]:  # type: ignore[no-untyped-def]
    session.planner.reset_belief(record=False)
    monitor = session.navigator.executor.monitor
    yield session.navigator.open_context(start="study")
    session.navigator.executor.monitor = monitor


def call(ctx: NavContext, name: str, **args: object) -> ToolResultMessage:
    return BOX.execute(ctx, ToolCall(id=f"c_{name}", name=name, arguments=args))


def test_reopen_passage_takes_a_reason_and_refuses_an_open_passage(ctx: NavContext) -> None:
    call(ctx, "invalidate_passage", passage_id=LIVING_DOOR, reason="locked")
    res = call(ctx, "reopen_passage", passage_id=LIVING_DOOR, reason="the caretaker unlocked it")
    assert not res.is_error and "reopened passage -200009" in res.content
    b = ctx.planner.belief
    assert LIVING_DOOR not in b.closed
    assert b.seen_open[LIVING_DOOR].reason == "the caretaker unlocked it"
    again = call(ctx, "reopen_passage", passage_id=LIVING_DOOR, reason="x")
    assert again.is_error and "not closed in the belief; closed passages: none" in again.content
    assert call(ctx, "reopen_passage", passage_id=LIVING_DOOR, reason="").is_error  # reason needed


def test_clear_block_lifts_an_area_or_a_pair(ctx: NavContext) -> None:
    call(ctx, "block_area", area_id="kitchen", reason="wet floor")
    call(
        ctx, "block_passage_pair", area_id="hallway", from_passage=LIVING_DOOR,
        to_passage=KITCHEN_DOOR, reason="boxes",
    )  # fmt: skip
    b = ctx.planner.belief
    assert b.blocked_areas and b.blocked_pairs
    half = call(ctx, "clear_block", area_id="hallway", from_passage=LIVING_DOOR, reason="x")
    assert half.is_error and "give both" in half.content
    res = call(
        ctx, "clear_block", area_id="hallway", from_passage=KITCHEN_DOOR, to_passage=LIVING_DOOR,
        reason="boxes moved",
    )  # fmt: skip
    assert not res.is_error and not b.blocked_pairs
    assert "blocked pairs" not in res.content
    res = call(ctx, "clear_block", area_id="kitchen", reason="dry again")
    assert not res.is_error and not b.blocked_areas
    assert "area:-200004" in b.cleared and b.cleared["area:-200004"].reason == "dry again"
    missing = call(ctx, "clear_block", area_id="kitchen", reason="dry again")
    assert missing.is_error and "is not blocked; blocked areas: none" in missing.content


def test_an_invalidation_after_a_halt_records_the_monitor_as_its_source(ctx: NavContext) -> None:
    ctx.halts.append(Halt("visual", "depth: blocked", score=0.2, passage=LIVING_DOOR))
    call(ctx, "invalidate_passage", passage_id=LIVING_DOOR, reason="depth: blocked")
    ev = ctx.planner.belief.closed[LIVING_DOOR]
    assert (ev.source, ev.confidence) == ("halt", pytest.approx(0.8))
    ctx.halts.append(Halt("collision", "bumped 3 of 5", score=3, passage=KITCHEN_DOOR))
    call(ctx, "invalidate_passage", passage_id=KITCHEN_DOOR, reason="bumps")
    assert ctx.planner.belief.closed[KITCHEN_DOOR].source == "collision"
    call(ctx, "invalidate_passage", passage_id=STUDY_DOOR, reason="told so")
    assert ctx.planner.belief.closed[STUDY_DOOR].source == "operator"
    block = call(ctx, "block_passage_pair", area_id="hallway", from_passage=LIVING_DOOR,
                 to_passage=STUDY_DOOR, reason="cart")  # fmt: skip
    assert "blocked pairs: -200002:-200009~-200012" in block.content


def test_an_expired_closure_is_re_probed_and_passing_it_clears_it(ctx: NavContext) -> None:
    pl = ctx.planner
    pl.invalidate_passage(STUDY_DOOR, "door shut", source="halt")
    refused = call(
        ctx, "dispatch_snippet", instruction="Leave the study.", target_passage=STUDY_DOOR
    )
    assert refused.is_error and "invalidated" in refused.content  # trusted: replan first
    pl.expire(0.0)
    assert (
        "CLOSED? (closed just now, visual halt, uncertain)"
        in call(ctx, "query_osmag_subgraph", center="robot", hops=1).content
    )
    res = call(ctx, "dispatch_snippet", instruction="Leave the study.", target_passage=STUDY_DOOR)
    assert not res.is_error and res.output.status == "arrived"  # type: ignore[union-attr]
    assert STUDY_DOOR not in pl.belief.closed
    assert pl.belief.seen_open[STUDY_DOOR].source == "halt"


def _scores_for(open_door: str, score: float):  # type: ignore[no-untyped-def]
    def fn(snippet: Snippet, pose: Pose, n: int) -> float:
        return score if snippet.target_passage == open_door else 1.0

    return fn


@pytest.mark.parametrize(("score", "expired", "closed_after"), [
    (0.9, False, False),  # seen free: reopened, trusted or not
    (0.1, True, True),  # seen blocked while uncertain: refreshed, trusted again
    (0.1, False, True),  # seen blocked while trusted: left as it was
])  # fmt: skip
def test_a_closed_door_that_comes_into_view_is_looked_at(
    ctx: NavContext, score: float, expired: bool, closed_after: bool
) -> None:
    pl = ctx.planner
    pl.invalidate_passage(LIVING_DOOR, "shut", source="halt", at=time.time() - 5)
    if expired:
        pl.expire(0.0)
    before = pl.belief.closed[LIVING_DOOR]
    scorer = ScriptedScorer(_scores_for(LIVING_DOOR, score))
    ctx.executor.monitor = HaltingMonitor(scorer)
    res = call(ctx, "dispatch_snippet", instruction="Leave the study.", target_passage=STUDY_DOOR)
    assert not res.is_error and res.output.status == "arrived"  # type: ignore[union-attr]
    # The door of the hallway the robot now faces was scored on the snippet's last frame.
    assert ctx.robot_area() == HALLWAY and scorer.calls
    assert (LIVING_DOOR in pl.belief.closed) is closed_after
    if closed_after:
        now = pl.belief.closed[LIVING_DOOR]
        assert (now != before) is expired and not now.uncertain(now.at)
    else:
        assert pl.belief.seen_open[LIVING_DOOR].confidence == pytest.approx(score)
