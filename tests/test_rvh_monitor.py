"""HaltingMonitor: collision window, visual term cadence and gating, halt fields, presets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Monitor
from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer
from haltnav_agent.rvh.monitor import (
    MONITOR_KINDS,
    PATIENCE,
    CollisionOnlyMonitor,
    HaltingMonitor,
    NullMonitor,
    make_monitor,
)
from haltnav_agent.testing import (
    GridWorldBackend,
    ScriptedScorer,
    Wall,
    box_walls,
    check_monitor,
    check_scorer,
    two_rooms,
)
from haltnav_agent.types import (
    Continue,
    Decision,
    Halt,
    Observation,
    Pose,
    Snippet,
    SnippetResult,
    Target,
    TraversabilityScore,
    Wait,
)

SNIP = Snippet(
    instruction="go through the door",
    target=Target(3.6, 0.0),
    target_passage="door-7",
    passage_segment=((3.0, -0.45), (3.0, 0.45)),
)
RGB = np.zeros((24, 32, 3), np.uint8)
DEPTH = np.zeros((24, 32), np.float32)


def obs(step: int, collided: bool = False, pose: Pose | None = None) -> Observation:
    return Observation(
        rgb=RGB, depth=DEPTH, pose=pose or Pose(0.0, 0.0), collided=collided, step=step
    )


def run(monitor: HaltingMonitor, flags: list[bool], snippet: Snippet = SNIP) -> list[int]:
    """Steps (1-based) at which the monitor halted, resetting after each halt."""
    monitor.reset(snippet)
    halts = []
    for i, f in enumerate(flags, start=1):
        if isinstance(monitor.check(obs(i, f), snippet), Halt):
            halts.append(i)
            monitor.reset(snippet)
    return halts


def test_collision_window_needs_tau_c_of_the_last_k() -> None:
    m = HaltingMonitor(None, collision_window_k=5, collision_threshold_tau_c=3)
    # Two bumps, a gap that pushes the first out of the window, then the third within five steps.
    assert run(m, [True, True, False, False, False, False, True]) == []
    assert run(m, [True, False, True, False, True]) == [5]
    assert run(m, [True, True, True]) == [3]
    assert (
        run(
            HaltingMonitor(None, collision_window_k=3, collision_threshold_tau_c=3),
            [True, True, False, True, True],
        )
        == []
    )


def test_collision_halt_fields() -> None:
    m = HaltingMonitor(None, collision_window_k=4, collision_threshold_tau_c=2)
    m.reset(SNIP)
    assert isinstance(m.check(obs(10, True), SNIP), Continue)
    h = m.check(obs(11, True), SNIP)
    assert isinstance(h, Halt)
    assert h.halt_kind == "collision" and h.kind == "halt"
    assert h.reason == "2 collisions in the last 2 steps"
    assert h.score == 2.0 and h.passage == "door-7" and h.step == 11
    assert h.evidence["window_k"] == 4 and h.evidence["tau_c"] == 2
    assert m.stats().collision_halts == 1


def test_reset_forgets_collisions() -> None:
    m = HaltingMonitor(None, collision_window_k=5, collision_threshold_tau_c=3)
    m.reset(SNIP)
    m.check(obs(1, True), SNIP)
    m.check(obs(2, True), SNIP)
    m.reset(SNIP)
    assert isinstance(m.check(obs(1, True), SNIP), Continue)


def test_visual_halt_fields_and_threshold_is_strict() -> None:
    scorer = ScriptedScorer([0.9, 0.5, 0.49])
    m = HaltingMonitor(scorer, score_threshold_tau_s=0.5)
    m.reset(SNIP)
    assert isinstance(m.check(obs(1), SNIP), Continue)
    assert isinstance(m.check(obs(2), SNIP), Continue)  # 0.5 is not below 0.5
    h = m.check(obs(3), SNIP)
    assert isinstance(h, Halt)
    assert h.halt_kind == "visual" and h.passage == "door-7" and h.step == 3
    assert h.score == pytest.approx(0.49)
    assert h.reason == "scripted: scripted score 0.49 (call 3)"
    assert h.evidence["scorer"] == "scripted" and h.evidence["scores"] == {"scripted": 0.49}
    assert h.evidence["call"] == 3 and h.evidence["tau_s"] == 0.5
    assert m.last_scores[0].score == pytest.approx(0.49)


def test_scorer_runs_every_n_steps() -> None:
    scorer = ScriptedScorer([1.0])
    m = HaltingMonitor(scorer, score_every_n=3)
    run(m, [False] * 10)
    assert len(scorer.calls) == 4  # steps 1, 4, 7, 10
    assert m.stats().visual_evaluations == 4
    scorer2 = ScriptedScorer([1.0])
    run(HaltingMonitor(scorer2, score_every_n=3, min_steps_before_visual=2), [False] * 10)
    assert len(scorer2.calls) == 3  # steps 3, 6, 9


def test_reset_restarts_the_cadence() -> None:
    scorer = ScriptedScorer([1.0])
    m = HaltingMonitor(scorer, score_every_n=5)
    run(m, [False] * 2)
    run(m, [False] * 2)
    assert len(scorer.calls) == 2  # first step of each snippet


def test_visual_term_only_while_the_passage_is_ahead_in_range() -> None:
    scorer = ScriptedScorer([0.0])
    m = HaltingMonitor(scorer, max_score_distance_m=4.0)
    m.reset(SNIP)
    far = Pose(-2.0, 0.0)  # 5 m from the door midpoint
    behind = Pose(0.0, 0.0, yaw=math.pi)
    aside = Pose(0.0, 0.0, yaw=math.radians(60))  # midpoint 60 deg off the heading (HFOV 79)
    near_edge = Pose(0.0, 0.0, yaw=math.radians(37))  # inside HFOV but inside the 5 deg margin
    for p in (far, behind, aside, near_edge):
        assert isinstance(m.check(obs(1, pose=p), SNIP), Continue)
    assert scorer.calls == []
    assert m.stats().visual_out_of_range == 4
    assert isinstance(m.check(obs(2, pose=Pose(0.0, 0.0, yaw=math.radians(20))), SNIP), Halt)


def test_out_of_range_steps_do_not_use_up_the_cadence() -> None:
    scorer = ScriptedScorer([1.0])
    m = HaltingMonitor(scorer, score_every_n=4)
    m.reset(SNIP)
    m.check(obs(1, pose=Pose(0.0, 0.0, yaw=math.pi)), SNIP)
    m.check(obs(2), SNIP)  # the first step with the door in view is scored at once
    assert len(scorer.calls) == 1


def test_legs_without_passage_are_not_scored_by_default() -> None:
    goal = Snippet(instruction="go to the sofa", target=Target(2.0, 0.0))
    scorer = ScriptedScorer([0.0])
    assert run(HaltingMonitor(scorer), [False] * 3, goal) == []
    h = HaltingMonitor(scorer, score_target_legs=True)
    h.reset(goal)
    d = h.check(obs(1), goal)
    assert isinstance(d, Halt) and d.passage is None


def test_visual_confirmations() -> None:
    m = HaltingMonitor(ScriptedScorer([0.1, 0.9, 0.1, 0.1]), visual_confirmations=2)
    assert run(m, [False] * 4) == [4]


def test_lowest_valid_score_of_several_scorers_decides() -> None:
    unavailable = TraversabilityScore(0.0, "cannot see", "blind", status="unavailable")
    m = HaltingMonitor(
        [ScriptedScorer([0.8], name="a"), ScriptedScorer(lambda s, p, n: unavailable, name="blind")]
    )
    assert run(m, [False] * 3) == []  # the unavailable 0.0 never halts
    m2 = HaltingMonitor([ScriptedScorer([0.8], name="a"), ScriptedScorer([0.3], name="b")])
    m2.reset(SNIP)
    h = m2.check(obs(1), SNIP)
    assert isinstance(h, Halt) and h.evidence["scores"] == {"a": 0.8, "b": 0.3}
    assert h.reason.startswith("b: ")


def test_failing_scorer_is_contained_and_counted() -> None:
    def boom(snippet: Snippet, pose: Pose, n: int) -> float:
        raise RuntimeError("camera unplugged")

    m = HaltingMonitor(ScriptedScorer(boom, name="boom"))
    assert run(m, [False] * 3) == []
    st = m.stats().scorers[0]
    assert st.name == "boom" and st.calls == 3 and st.failures == 3
    assert m.last_error == "boom: RuntimeError: camera unplugged"
    nan = HaltingMonitor(ScriptedScorer([float("nan")]))
    assert run(nan, [False]) == [] and nan.stats().scorers[0].failures == 1


def test_timing_stats() -> None:
    m = HaltingMonitor([ScriptedScorer([1.0], name="x"), DepthGeometryScorer()])
    run(m, [False] * 4)
    st = {s.name: s for s in m.stats().scorers}
    assert st["x"].calls == 4 and st["depth"].calls == 4
    assert st["depth"].mean_ms > 0.0 and st["depth"].total_ms == pytest.approx(
        4 * st["depth"].mean_ms
    )
    m.reset_stats()
    assert m.stats().checks == 0 and m.stats().scorers[0].calls == 0


def test_collision_term_is_checked_before_the_scorer() -> None:
    scorer = ScriptedScorer([0.0])
    m = HaltingMonitor(scorer, collision_window_k=1, collision_threshold_tau_c=1)
    m.reset(SNIP)
    h = m.check(obs(1, True), SNIP)
    assert isinstance(h, Halt) and h.halt_kind == "collision" and scorer.calls == []


def test_presets_and_factory() -> None:
    assert set(MONITOR_KINDS) == {"full", "collision", "none"}
    full = make_monitor("full")
    assert isinstance(full, HaltingMonitor) and isinstance(full.scorers[0], DepthGeometryScorer)
    coll = make_monitor("collision", collision_window_k=3, collision_threshold_tau_c=2)
    assert isinstance(coll, CollisionOnlyMonitor) and coll.scorers == ()
    assert coll.collision_window_k == 3
    none = make_monitor("none")
    assert isinstance(none, NullMonitor)
    assert run(none, [True] * 10) == []  # type: ignore[arg-type]
    custom = make_monitor("full", scorer=ScriptedScorer([0.0]), score_every_n=2)
    assert isinstance(custom, HaltingMonitor) and custom.score_every_n == 2
    for m in (full, coll, none, custom):
        assert isinstance(m, Monitor)
    with pytest.raises(
        UserError, match="unknown monitor 'visual'; choose one of full, collision, none"
    ):
        make_monitor("visual")
    with pytest.raises(UserError, match="bad option for monitor 'full'"):
        make_monitor("full", window=3)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"collision_window_k": 0},
        {"collision_threshold_tau_c": 6},
        {"score_threshold_tau_s": 1.5},
        {"score_every_n": 0},
        {"min_score_distance_m": 5.0},
    ],
)
def test_bad_options_are_named(kwargs: dict[str, float]) -> None:
    with pytest.raises(UserError):
        HaltingMonitor(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(UserError, match="is not a Scorer"):
        HaltingMonitor(object())  # type: ignore[arg-type]


def test_conformance_of_monitors_and_scorers() -> None:
    for kind in MONITOR_KINDS:
        check_monitor(make_monitor(kind))
    check_monitor(HaltingMonitor(ScriptedScorer([0.2, 0.8])))
    check_scorer(DepthGeometryScorer())
    check_scorer(ScriptedScorer([0.3]))


def test_check_scorer_catches_out_of_range_scores() -> None:
    with pytest.raises(AssertionError, match="outside"):
        check_scorer(ScriptedScorer([1.5]))


def test_full_monitor_halts_before_a_closed_door_in_the_grid_world() -> None:
    # A room whose east wall has a doorway at x = 3, closed by a door panel; the robot drives east.
    walls = [w for w in box_walls(-1.0, -2.0, 3.0, 2.0) if not (w.x0 == 3.0 and w.x1 == 3.0)]
    walls += [
        Wall(3.0, -2.0, 3.0, -0.45),
        Wall(3.0, 0.45, 3.0, 2.0),
        Wall(3.0, -0.45, 3.0, 0.45, 2.0),
    ]
    be = GridWorldBackend(walls, width=160, height=120)
    m = make_monitor("full")
    m.reset(SNIP)
    o = be.reset(Pose(-0.5, 0.0))
    held = 0
    for _ in range(20 + PATIENCE.steps):
        d = m.check(o, SNIP)
        if isinstance(d, Halt):
            break
        held += isinstance(d, Wait)
        o = be.step(0 if isinstance(d, Wait) else 1)  # the executor holds still on a Wait
    assert isinstance(d, Halt) and d.halt_kind == "visual" and d.passage == "door-7"
    # It sees the door closed as soon as it is within the 4 m scoring range, long before
    # touching it, holds still through its patience, and halts once the door looks closed from
    # a second viewpoint, half a metre on.
    assert held == PATIENCE.steps == d.evidence["waited_steps"]
    assert d.evidence["confirmed_from_m"] == pytest.approx(PATIENCE.confirm_view_m, abs=0.01)
    assert d.evidence["passage_distance_m"] == pytest.approx(3.0, abs=0.01)
    assert d.evidence["free_width_m"] == 0.0


def test_monitors_on_the_simulator_with_the_builtin_policy() -> None:
    # home_apartment: the robot is in the hallway, 3 m east of the study door (in the hallway's
    # south wall), and must go through it; the monitor sees the door from up to 73 degrees off
    # its normal. The open door must not halt the full monitor; a closed door or a box in front
    # of it halts it visually once it stayed blocked through the monitor's patience, while
    # collision-only halting lets the policy wander.
    from haltnav_agent.executor.executor import Executor
    from haltnav_agent.executor.policies.builtin import BuiltinPolicy
    from haltnav_agent.executor.sim.obstacles import BoxSpec
    from haltnav_agent.executor.sim.simulator import Simulator
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    m = load_map(bundled_map("home_apartment"))
    door = next(p for p in m.passages.values() if p.name == "hallway/study")
    mx, my = door.midpoint
    snip = Snippet(
        instruction="Leave the hallway through the door into the study.",
        target=Target(mx, my - 0.6, door.level),
        target_passage=door.id,
        passage_segment=door.segment,
        max_steps=120,
    )
    start = Pose(mx + 3.0, my + 0.9, door.level, math.pi)

    def run_with(kind: str, scene: str) -> SnippetResult:
        sim = Simulator(m)
        if scene == "closed":
            sim.close_passage(door.id)
        elif scene == "box":
            sim.add_obstacle(BoxSpec(mx + 0.2, my + 0.6, door.level, size=(0.5, 0.5, 0.6)))
        ex = Executor(sim, BuiltinPolicy(), monitor=make_monitor(kind))
        ex.reset(start)
        return ex.run(snip)

    assert run_with("full", "open").status == "arrived"
    for scene in ("closed", "box"):
        res = run_with("full", scene)
        assert res.status == "halted" and res.halt is not None, (scene, res)
        assert res.halt.halt_kind == "visual" and res.halt.passage == door.id
        # Seen 73 degrees off its normal, part of the opening is hidden behind its own frame
        # (it might be open there); a few steps on, the robot sees it all, holds still through
        # the monitor's patience, and halts when a second viewpoint sees it blocked too, before
        # it touches anything.
        assert res.steps - res.waited <= 20, (scene, res.steps)
        assert res.waited == PATIENCE.steps and res.collisions == 0
    wander = run_with("collision", "box")
    assert wander.halt is None or wander.halt.halt_kind == "collision"
    assert wander.steps > 20


def _room_beside_the_target_door() -> tuple[list[Wall], Snippet]:
    # A south corridor (y 0-2), a west hall (x 0-4) and a room R (x 4-10, y 2-11) whose door
    # (x 7.8-8.8) opens on the corridor. A small box L (x 4-6, y 7-9) in R's west part opens only
    # west, on the hall; the leg goes through that door into L. From the start the straight line
    # to L's door runs through R's door, so the robot walks into R and sees L's back wall.
    walls = [
        Wall(0.0, 0.0, 14.0, 0.0),
        Wall(14.0, 0.0, 14.0, 2.0),
        Wall(0.0, 0.0, 0.0, 12.0),
        Wall(0.0, 12.0, 4.0, 12.0),
        Wall(4.0, 12.0, 4.0, 8.5),
        Wall(4.0, 7.5, 4.0, 2.0),
        Wall(4.0, 2.0, 7.8, 2.0),
        Wall(8.8, 2.0, 14.0, 2.0),
        Wall(4.0, 11.0, 10.0, 11.0),
        Wall(10.0, 11.0, 10.0, 2.0),
        Wall(4.0, 7.0, 6.0, 7.0),
        Wall(6.0, 7.0, 6.0, 9.0),
        Wall(6.0, 9.0, 4.0, 9.0),
    ]
    snippet = Snippet(
        "go through the door of the small room on the hall",
        Target(4.6, 8.0),
        target_passage="lift-west",
        passage_segment=((4.0, 7.5), (4.0, 8.5)),
        max_steps=500,
    )
    return walls, snippet


def test_open_door_seen_from_behind_through_a_side_room_does_not_halt() -> None:
    # Real-map pattern (a lift's west door whose straight line crosses the door of the room east
    # of the lifts): inside R the depth scorer rightly finds no way to L's door, since L's back
    # wall stands between. Before, that "blocked" verdict halted the leg and invalidated an
    # open door; from behind the door's line the scorer gives no verdict, and the policy finds
    # the way round through the hall.
    from haltnav_agent.executor.executor import Executor
    from haltnav_agent.executor.policies.builtin import BuiltinPolicy

    walls, snip = _room_beside_the_target_door()
    be = GridWorldBackend(walls, width=160, height=120)
    ex = Executor(be, BuiltinPolicy(), monitor=make_monitor("full"))
    ex.reset(Pose(9.0, 1.0, None, math.pi / 2))
    res = ex.run(snip)
    assert res.halt is None, res.halt
    assert res.status == "arrived", res.message
    assert any(p.x > 4.5 and 2.5 < p.y < 7.0 for p in res.trajectory)  # it did walk into R


# ---- patience: a blocked view must persist before a visual halt ---------------------------------


def _decisions(monitor: HaltingMonitor, n: int) -> list[str]:
    """The kinds of ``n`` successive decisions on the same in-range view."""
    monitor.reset(SNIP)
    return [monitor.check(obs(i), SNIP).kind for i in range(1, n + 1)]


def test_a_person_who_steps_aside_causes_a_wait_not_a_halt() -> None:
    # Blocked for 4 frames (someone stands in the doorway), then clear: held, never halted.
    m = HaltingMonitor(ScriptedScorer([0.1, 0.1, 0.1, 0.1, 0.9]), patience_steps=6)
    assert _decisions(m, 7) == ["wait"] * 4 + ["continue"] * 3
    st = m.stats()
    assert st.visual_halts == 0 and st.waits == 4 and st.waits_cleared == 1


def test_a_persistent_blockage_halts_after_the_patience() -> None:
    m = HaltingMonitor(ScriptedScorer([0.1]), patience_steps=3)
    m.reset(SNIP)
    got = [m.check(obs(i), SNIP) for i in range(1, 5)]
    assert [d.kind for d in got] == ["wait", "wait", "wait", "halt"]
    halt = got[-1]
    assert isinstance(halt, Halt) and halt.halt_kind == "visual" and halt.passage == "door-7"
    assert halt.evidence["waited_steps"] == 3 and "after 3 held frames" in halt.reason


def test_a_flickering_view_halts_once_the_snippet_waiting_budget_is_spent() -> None:
    flicker = [0.1, 0.1, 0.9, 0.1, 0.1, 0.1]
    m = HaltingMonitor(ScriptedScorer(flicker), patience_steps=3, patience_budget_steps=4)
    assert _decisions(m, 6) == ["wait", "wait", "continue", "wait", "wait", "halt"]


def test_no_patience_halts_on_the_first_blocked_frame() -> None:
    assert _decisions(HaltingMonitor(ScriptedScorer([0.1]), patience_steps=0), 1) == ["halt"]
    assert make_monitor("full").patience_steps == PATIENCE.steps  # type: ignore[attr-defined]
    with pytest.raises(UserError, match="patience"):
        HaltingMonitor(patience_steps=-1)


def _half_open_door(opened_deg: float) -> tuple[GridWorldBackend, Snippet]:
    """``two_rooms`` with a 1.2 m door whose leaf is swung ``opened_deg`` into the robot's room.

    The leaf is hinged at the north jamb (90: wide open; 60: its tip stands in the approach and
    half the width is free).
    """
    walls, snip = two_rooms(door_width=1.2)
    hinge_y = 2.6
    a = math.radians(opened_deg)
    tip = (4.0 - 1.2 * math.sin(a), hinge_y - 1.2 * math.cos(a))
    return GridWorldBackend([*walls, Wall(4.0, hinge_y, *tip, 2.1)], width=160, height=120), snip


def _drive_east(be: GridWorldBackend, snip: Snippet, y: float, steps: int) -> list[Decision]:
    m = make_monitor("full")
    m.reset(snip)
    o = be.reset(Pose(1.0, y))
    out = []
    for _ in range(steps):
        d = m.check(o, snip)
        out.append(d)
        if isinstance(d, Halt):
            break
        o = be.step(0 if isinstance(d, Wait) else 1)
    return out


def test_a_half_open_door_wide_enough_is_passed_without_waiting() -> None:
    # Half of the 1.2 m opening is free (0.6 m, the robot needs 0.45 m): no wait, no halt all
    # the way from 3 m off to the door, on the free side of the leaf.
    be, snip = _half_open_door(60.0)
    got = _drive_east(be, snip, y=1.65, steps=10)
    assert [d.kind for d in got] == ["continue"] * 10
    assert be.pose.x == pytest.approx(3.5, abs=0.05)
    # A leaf swung only 20 degrees leaves 7 cm: a blockage that persists, so it halts.
    be, snip = _half_open_door(20.0)
    got = _drive_east(be, snip, y=1.65, steps=10 + PATIENCE.steps)
    assert got[-1].kind == "halt" and sum(d.kind == "wait" for d in got) == PATIENCE.steps


def test_a_blockage_that_a_second_viewpoint_sees_clear_is_forgotten() -> None:
    # Blocked through the whole wait; from 0.3 m on still blocked (too near the first view to
    # count), from 0.6 m on clear: the jamb seen at an angle hid the opening. No halt.
    m = HaltingMonitor(ScriptedScorer([0.1] * 4 + [0.9]), patience_steps=2, confirm_view_m=0.5)
    m.reset(SNIP)
    poses = [Pose(0.0, 0.0)] * 3 + [Pose(0.3, 0.0), Pose(0.6, 0.0), Pose(0.9, 0.0)]
    got = [m.check(obs(i, pose=p), SNIP).kind for i, p in enumerate(poses, start=1)]
    assert got == ["wait", "wait", "continue", "continue", "continue", "continue"]
    # The same blockage, still blocked from 0.6 m on, halts there.
    m = HaltingMonitor(ScriptedScorer([0.1]), patience_steps=2, confirm_view_m=0.5)
    m.reset(SNIP)
    got = [m.check(obs(i, pose=p), SNIP).kind for i, p in enumerate(poses[:5], start=1)]
    assert got == ["wait", "wait", "continue", "continue", "halt"]


def test_the_first_bumps_of_a_snippet_make_the_robot_wait_then_bumping_on_halts() -> None:
    m = HaltingMonitor(None, bump_wait_steps=2)
    m.reset(SNIP)
    flags = [True, True, True, False, False, True, True, True]
    got = [m.check(obs(i, f), SNIP).kind for i, f in enumerate(flags, start=1)]
    # Three bumps: hold two frames (the window starts afresh), then three more bumps halt.
    assert got == ["continue"] * 2 + ["wait"] * 2 + ["continue"] * 3 + ["halt"]
    assert m.stats().collision_halts == 1 and m.stats().waits == 2
