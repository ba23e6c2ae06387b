"""The built-in policy's recovery: re-scan before pushing, forget what it now sees through."""

from __future__ import annotations

import numpy as np

from haltnav_agent.executor.policies.builtin import BuiltinPolicy
from haltnav_agent.executor.policies.localmap import DepthCamera, LocalMap
from haltnav_agent.executor.policies.recovery import Recovery
from haltnav_agent.testing import GridWorldBackend, box_walls, two_rooms
from haltnav_agent.types import Action, Observation, Pose, Snippet


def _walled_in(policy: BuiltinPolicy) -> tuple[GridWorldBackend, Snippet, Observation]:
    """The robot in the west room with its memory walled round it: no way in what it saw."""
    walls, snippet = two_rooms(0.9)
    sim = GridWorldBackend(walls, width=96, height=72)
    obs = sim.reset(Pose(2.0, 2.0, None, 0.0))
    policy.act(obs, snippet)  # builds the memory
    ring = np.linspace(0.0, 2.0 * np.pi, 90)
    policy._map.mark(2.0 + 0.6 * np.cos(ring), 2.0 + 0.6 * np.sin(ring), sticky=True)
    policy._path = None
    return sim, snippet, obs


def test_no_way_in_memory_starts_a_full_rescan_before_pushing() -> None:
    policy = BuiltinPolicy(rescans=2)
    sim, snippet, obs = _walled_in(policy)
    reasons = []
    for _ in range(60):
        act = policy.act(obs, snippet)[0]
        reasons.append(policy.last_reason)
        obs = sim.step(act)
    circle = policy.recovery.turns_per_circle
    assert reasons[:circle] == ["recovering: re-scanning for a free way"] * circle
    assert policy.recovery.total_rescans == 2 and policy.recovery.total_steps == 2 * circle
    # The allowance spent, it pushes at its goal as before (the monitor's call, not its own).
    assert reasons[2 * circle].startswith("no free way seen")


def test_without_rescans_it_pushes_at_once() -> None:
    policy = BuiltinPolicy(rescans=0)
    sim, snippet, obs = _walled_in(policy)
    policy.act(obs, snippet)
    assert policy.last_reason.startswith("no free way seen")
    assert policy.recovery.total_steps == 0


def _floor_view(x_wall: float) -> Observation:
    sim = GridWorldBackend(box_walls(-1.0, -3.0, x_wall, 3.0), width=96, height=72)
    return sim.reset(Pose(0.0, 0.0, None, 0.0))


def test_the_local_map_forgets_what_it_now_sees_through_but_keeps_sticky_marks() -> None:
    m = LocalMap(0.1)
    m.ensure(-2.0, -3.5, 5.0, 3.5)
    m.mark(np.array([1.55]), np.array([0.05]))  # a phantom
    m.mark(np.array([2.05]), np.array([0.35]), sticky=True)
    obs = _floor_view(4.0)
    cleared = m.clear_seen(obs.depth, obs.pose, DepthCamera(hfov_deg=obs.hfov_deg))
    assert cleared == 1
    assert not m.occupied_at(1.55, 0.05) and m.occupied_at(2.05, 0.35)
    m.integrate(obs.depth, obs.pose, DepthCamera(hfov_deg=obs.hfov_deg))
    assert m.occupied_at(4.0, 0.0) or m.occupied_at(3.95, 0.0)  # the wall it sees stays marked


def test_nothing_is_cleared_beyond_what_the_camera_reaches() -> None:
    m = LocalMap(0.1)
    m.ensure(-2.0, -3.5, 6.0, 3.5)
    m.mark(np.array([3.85]), np.array([0.0]))  # just before the wall: inside the margin
    m.mark(np.array([0.5]), np.array([2.5]))  # outside the field of view
    obs = _floor_view(4.0)
    m.clear_seen(obs.depth, obs.pose, DepthCamera(hfov_deg=obs.hfov_deg))
    assert m.occupied_at(3.85, 0.0) and m.occupied_at(0.5, 2.5)


def test_recovery_counts_its_steps_and_resets_per_snippet() -> None:
    rec = Recovery(max_rescans=1, turns_per_circle=3)
    assert rec.can_rescan() and not rec.active()
    rec.start_rescan()
    acts = [rec.next_action()[0] for _ in range(3)]
    assert acts == [int(Action.TURN_LEFT)] * 3 and not rec.active() and not rec.can_rescan()
    rec.reset()
    assert rec.can_rescan() and rec.steps == 0 and rec.total_steps == 3
    assert rec.total_rescans == 1
