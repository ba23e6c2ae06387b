"""The episode tap: a navigator's events as a simulated-time timeline, for every sink."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from sim_support import two_rooms

from haltnav_agent.agent.events import (
    EpisodeFinished,
    Event,
    GoalSet,
    HaltRaised,
    LLMCalled,
    MapUpdated,
    RoutePlanned,
    StepTaken,
    ToolExecuted,
)
from haltnav_agent.errors import OutputError
from haltnav_agent.planning.belief import BeliefState
from haltnav_agent.record.tap import EpisodeTap, MapState, Scene
from haltnav_agent.types import Observation, Pose


class FakeNavigator:
    """What the tap reads of a navigator: map, observations, belief, and the event stream."""

    def __init__(self) -> None:
        self.map = two_rooms()
        self.observation: Observation | None = None
        self.executor = SimpleNamespace(last_observation=None)
        self.planner = SimpleNamespace(belief=BeliefState())
        self.subscribers: list[Callable[[Event], None]] = []

    def subscribe(self, fn: Callable[[Event], None]) -> None:
        self.subscribers.append(fn)

    def emit(self, event: Event) -> None:
        for fn in self.subscribers:
            fn(event)

    def step(self, x: float) -> Observation:
        obs = _obs(Pose(x, 2.0, None, 0.0))
        self.executor.last_observation = obs
        self.emit(StepTaken(1, 1, (x, 2.0, None, 0.0), False))
        return obs


def _obs(pose: Pose) -> Observation:
    return Observation(np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32), pose)


class ListSink:
    """Keeps every call, in order."""

    def __init__(self, scene: Scene, fail_on: str = "") -> None:
        self.scene = scene
        self.calls: list[tuple[str, int, Any]] = []
        self.fail_on = fail_on

    def _keep(self, name: str, t_ns: int, value: Any) -> None:
        if name == self.fail_on:
            raise RuntimeError(f"{name} broke")
        self.calls.append((name, t_ns, value))

    def begin(self, scene: Scene) -> None:
        self._keep("begin", scene.t_ns, scene.name)

    def frame(self, t_ns: int, step: int, obs: Observation) -> None:
        self._keep("frame", t_ns, (step, obs.pose.x))

    def path(self, t_ns: int, kind: str, poses: Sequence[Pose]) -> None:
        self._keep("path", t_ns, (kind, [(p.x, p.y) for p in poses]))

    def map_state(self, t_ns: int, state: MapState) -> None:
        self._keep("map_state", t_ns, state)

    def note(self, t_ns: int, channel: str, payload: Any) -> None:
        self._keep("note", t_ns, (channel, dict(payload)))

    def end(self, t_ns: int) -> list[Path]:
        self._keep("end", t_ns, None)
        return [Path(f"{self.scene.name}.list")]


def _episode(nav: FakeNavigator) -> None:
    nav.observation = _obs(Pose(1.0, 2.0))
    nav.emit(LLMCalled(0, 10, 5, ("set_goal",)))
    nav.emit(GoalSet("the corridor", "X-COR-1", "B", "X-COR-1", None))
    nav.emit(RoutePlanned("ok", ("P",), ((1.0, 2.0, None), (4.0, 2.0, None), (6.0, 2.0, None))))
    nav.step(1.25)
    nav.step(1.5)
    nav.emit(HaltRaised("visual", "door closed", "P", 0.1))
    nav.planner.belief.close_passage("P", "halted")
    nav.emit(MapUpdated("close_passage", "P", "halted"))
    nav.emit(ToolExecuted("invalidate_passage", {"passage_id": "P"}, False, "ok"))
    nav.emit(EpisodeFinished("failed", False, "no route"))


def test_timeline_is_in_simulated_time_and_goes_on_across_episodes() -> None:
    nav = FakeNavigator()
    sinks: list[ListSink] = []
    tap = EpisodeTap(nav, [lambda s: sinks.append(ListSink(s)) or sinks[-1]], step_s=0.5)
    _episode(nav)
    _episode(nav)
    assert [s.scene.name for s in sinks] == ["episode-0001", "episode-0002"]
    first, second = sinks[0].calls, sinks[1].calls
    frames = [(t, v) for name, t, v in first if name == "frame"]
    assert frames == [(0, (0, 1.0)), (500_000_000, (1, 1.25)), (1_000_000_000, (2, 1.5))]
    notes = {v[0]: v[1] for name, _, v in first if name == "note"}
    assert notes["halts"]["step"] == 2 and notes["halts"]["pose"] == [1.5, 2.0, None, 0.0]
    assert notes["belief"]["target"] == "P" and notes["tool_calls"]["name"] == "invalidate_passage"
    planned = next(v for name, _, v in first if name == "path" and v[0] == "planned")
    assert planned[1] == [(1.0, 2.0), (4.0, 2.0), (6.0, 2.0)]
    states = [v for name, _, v in first if name == "map_state"]
    assert states[-1].closed == {"P": "halted"} and states[-1].goal == (6.0, 2.0, None)
    driven = [v for name, _, v in first if name == "path" and v[0] == "driven"]
    assert driven[-1][1] == [(1.0, 2.0), (1.25, 2.0), (1.5, 2.0)]
    assert first[-1] == ("end", 1_000_000_000, None)
    # The second episode starts a step after the first ended: no shared stamp.
    assert second[0] == ("begin", 1_500_000_000, "episode-0002")
    assert tap.outcome.written == (Path("episode-0001.list"), Path("episode-0002.list"))


def test_a_failing_sink_is_reported_and_the_others_go_on() -> None:
    nav = FakeNavigator()
    good: list[ListSink] = []

    def broken(scene: Scene) -> ListSink:
        return ListSink(scene, fail_on="frame")

    def refused(scene: Scene) -> ListSink:
        raise OutputError("/read-only/x.mcap", "read-only file system")

    tap = EpisodeTap(nav, [broken, refused, lambda s: good.append(ListSink(s)) or good[-1]])
    _episode(nav)
    assert sum(name == "frame" for name, _, _ in good[0].calls) == 3
    assert tap.outcome.status == "partial"
    assert tap.outcome.written == (Path("episode-0001.list"),)
    messages = [e.message for e in tap.outcome.errors]
    assert any("frame broke" in m for m in messages) and any("read-only" in m for m in messages)


def test_step_s_must_be_positive() -> None:
    from haltnav_agent.errors import HaltnavError

    with pytest.raises(HaltnavError, match="step_s"):
        EpisodeTap(FakeNavigator(), [], step_s=0.0)


def test_the_cli_imports_no_recording_package() -> None:
    code = (
        "import sys, haltnav_agent.cli\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in "
        "('mcap', 'mcap_ros2', 'rosbags', 'rerun') or m.startswith('haltnav_agent.record')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
