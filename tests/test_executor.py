"""The executor's step loop: every ending, the monitor hook, chunks, cancel and validation."""

from __future__ import annotations

import math
import threading

import pytest

from haltnav_agent.errors import BackendError, ExecutorError
from haltnav_agent.executor.executor import Executor, arrived_at
from haltnav_agent.testing import FunctionMonitor, GridWorldBackend, ScriptedPolicy, box_walls
from haltnav_agent.types import (
    Action,
    Continue,
    Halt,
    Pose,
    Snippet,
    SnippetResult,
    StepEvent,
    Target,
    Wait,
)

F, L, R, S = Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.STOP


def _backend(fail_at_step: int | None = None) -> GridWorldBackend:
    return GridWorldBackend(box_walls(-1.0, -2.0, 6.0, 2.0), fail_at_step=fail_at_step)


def _snippet(x: float = 2.0, *, radius: float = 0.3, max_steps: int = 50) -> Snippet:
    return Snippet("go east", Target(x, 0.0), arrive_radius=radius, max_steps=max_steps)


def _run(policy: ScriptedPolicy, snippet: Snippet | None = None) -> SnippetResult:
    ex = Executor(_backend(), policy)
    ex.reset(Pose(0.0, 0.0))
    return ex.run(snippet or _snippet())


def test_stop_at_target_is_arrived_with_stop_called() -> None:
    ex = Executor(_backend(), ScriptedPolicy([[F], [F], [F], [F]]), stop_on_arrival=False)
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(1.0))
    assert r.status == "arrived" and r.stop_called
    assert r.steps == 4 and r.collisions == 0
    assert r.final_pose.x == pytest.approx(1.0)
    assert len(r.trajectory) == r.steps + 1
    assert r.path_length_m == pytest.approx(1.0)


def test_arrival_without_stop_ends_the_snippet() -> None:
    policy = ScriptedPolicy(then=[F])
    ex = Executor(_backend(), policy)
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(2.0, radius=0.3))
    assert r.status == "arrived" and not r.stop_called
    assert r.steps == 7  # 1.75 m is the first position within 0.3 m of x = 2
    assert policy.instructions == ["go east"]


def test_stop_away_from_target_is_stopped() -> None:
    ex = Executor(_backend(), ScriptedPolicy([[F, F]]))
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(3.0))
    assert r.status == "stopped" and r.stop_called
    assert r.steps == 2
    assert "2.50 m from the target" in r.message


def test_wrong_level_is_not_arrival() -> None:
    p = Pose(0.0, 0.0, level="1")
    snip = Snippet("up", Target(0.0, 0.0, level="2"), arrive_radius=0.5)
    assert not arrived_at(p, snip)
    assert arrived_at(Pose(0.0, 0.0, level="2"), snip)
    assert arrived_at(Pose(0.1, 0.0), snip)  # no level on the pose: single-floor backend


def test_budget_exhausted_counts_steps() -> None:
    ex = Executor(_backend(), ScriptedPolicy(then=[L]))
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(max_steps=50), max_steps=5)
    assert r.status == "budget_exhausted" and r.steps == 5
    r2 = ex.run(_snippet(max_steps=3))
    assert r2.status == "budget_exhausted" and r2.steps == 3
    # The second run starts where the first ended: 8 left turns of 15 degrees.
    assert r2.final_pose.yaw == pytest.approx(math.radians(120.0))


def test_backend_exception_is_failed_with_its_message() -> None:
    ex = Executor(_backend(fail_at_step=3), ScriptedPolicy(then=[F]))
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(4.0))
    assert r.status == "failed"
    assert "injected backend fault at step 3" in r.message
    assert r.steps == 2 and r.final_pose.x == pytest.approx(0.5)


def test_policy_exception_is_failed_but_keyboard_interrupt_propagates() -> None:
    r = _run(ScriptedPolicy(fail_with=RuntimeError("model crashed")))
    assert r.status == "failed" and "RuntimeError: model crashed" in r.message
    with pytest.raises(KeyboardInterrupt):
        _run(ScriptedPolicy(fail_with=KeyboardInterrupt()))


def test_halt_from_monitor_stops_the_chunk_cooperatively() -> None:
    halt = Halt("visual", "the door looks closed", score=0.1, passage="p1")
    mon = FunctionMonitor(lambda obs, snip, n: halt if n == 2 else Continue())
    policy = ScriptedPolicy([[F, F, F, F]], then=[F])
    ex = Executor(_backend(), policy, monitor=mon)
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(4.0))
    assert r.status == "halted" and r.halt is halt
    assert r.steps == 2 and r.message == "the door looks closed"
    assert mon.resets == 1 and mon.checks == [1, 2]  # once per backend step, no more


def test_a_wait_holds_the_robot_still_until_the_monitor_lets_it_go() -> None:
    # The monitor waits on the 2nd and 3rd checks (a person in the doorway), then lets go.
    mon = FunctionMonitor(
        lambda obs, snip, n: Wait("someone in the door") if n in (2, 3) else (Continue())
    )
    be = _backend()
    policy = ScriptedPolicy([[F, F, F, F]], then=[F])
    ex = Executor(be, policy, monitor=mon)
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(4.0, radius=0.3))
    # Two STOPs were sent as stand-still steps after the second FORWARD, and the policy's
    # chunk went on after them: the robot was held, not turned round or stopped.
    assert be.actions[:5] == [F, F, S, S, F]
    assert r.waited == 2 and r.status == "arrived" and r.steps == len(be.actions)
    assert r.final_pose.x == pytest.approx(4.0, abs=0.3)


def test_a_wait_never_outlasts_the_step_budget() -> None:
    mon = FunctionMonitor(lambda obs, snip, n: Wait("blocked?"))
    ex = Executor(_backend(), ScriptedPolicy([], then=[F]), monitor=mon)
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(4.0, max_steps=6))
    assert r.status == "budget_exhausted" and r.steps == 6 and r.waited == 5


def test_monitor_is_checked_after_every_step_of_a_chunk() -> None:
    mon = FunctionMonitor()
    ex = Executor(_backend(), ScriptedPolicy([[L, L, R], [F, F]]), monitor=mon)
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(4.0))
    assert r.status == "stopped" and r.steps == 5
    assert mon.checks == [1, 2, 3, 4, 5]


def test_cancel_event_stops_with_cancelled() -> None:
    cancel = threading.Event()
    events: list[StepEvent] = []

    def on_step(ev: StepEvent) -> None:
        events.append(ev)
        if ev.step == 2:
            cancel.set()

    ex = Executor(_backend(), ScriptedPolicy([[F, F, F, F]]), on_step=on_step, cancel=cancel)
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(4.0))
    assert r.status == "stopped" and r.message == "cancelled" and r.steps == 2
    assert [e.step for e in events] == [1, 2]
    assert events[0].action == F and events[0].pose.x == pytest.approx(0.25)
    assert not events[0].collided and events[0].kind == "step"


def test_collisions_are_counted() -> None:
    ex = Executor(_backend(), ScriptedPolicy([[L] * 12, [F] * 12]))
    ex.reset(Pose(0.0, 0.0))
    r = ex.run(_snippet(4.0, max_steps=24))
    # Facing west, the wall at x = -1 stops the robot 0.2 m short of it after 3 steps.
    assert r.collisions >= 8
    assert r.final_pose.x == pytest.approx(-0.8, abs=0.06)


@pytest.mark.parametrize(
    ("chunk", "needle"),
    [([7], "action 7"), ([True], "non-integer"), (["1"], "non-integer"), ([], "no action")],
)
def test_invalid_actions_fail(chunk: list[int], needle: str) -> None:
    r = _run(ScriptedPolicy([chunk]))
    assert r.status == "failed" and needle in r.message


def test_run_without_observation_is_a_usage_error() -> None:
    ex = Executor(_backend(), ScriptedPolicy())
    with pytest.raises(ExecutorError, match="reset"):
        ex.run(_snippet())


def test_already_at_target_arrives_without_steps() -> None:
    r = _run(ScriptedPolicy(then=[F]), _snippet(0.1))
    assert r.status == "arrived" and r.steps == 0


def test_a_backend_error_names_the_backend_or_policy() -> None:
    ex = Executor(_backend(fail_at_step=1), ScriptedPolicy(then=[F]))
    ex.reset(Pose(0.0, 0.0))
    assert ex.run(_snippet(4.0)).backend_error == "GridWorldBackend"
    r = _run(ScriptedPolicy(fail_with=BackendError("model server gone")))
    assert r.status == "failed" and r.backend_error == "policy ScriptedPolicy"
    named = _run(ScriptedPolicy(fail_with=BackendError("gone", backend="http://h:1/eval_vln")))
    assert named.backend_error == "http://h:1/eval_vln"
    # Other failures are not a backend's.
    assert _run(ScriptedPolicy(fail_with=RuntimeError("bug"))).backend_error is None
