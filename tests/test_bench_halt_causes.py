from __future__ import annotations

import numpy as np

from haltnav_agent.bench.halt_causes import CauseTagger, Scene, false_by_cause, halt_cause
from haltnav_agent.testing import FunctionMonitor
from haltnav_agent.types import Continue, Halt, Observation, Pose, Snippet, Target

ROBOT = Pose(0.0, 0.0, None, 0.0)
DOOR = (4.0, 0.0)


def test_the_blocked_passage_wins_over_anything_on_the_way() -> None:
    scene = Scene(ROBOT, walkers=((2.0, 0.1),))
    assert halt_cause(scene, "p1", DOOR, blocked_passage="p1") == "blocked"
    assert halt_cause(scene, "p2", DOOR, blocked_passage="p1") == "walker"


def test_the_nearest_thing_on_the_way_is_the_cause() -> None:
    # A walker beside the way (0.5 m off it) and a box by the jamb (0.3 m from the door).
    scene = Scene(ROBOT, walkers=((2.0, 0.5),), clutter=((4.1, 0.3),))
    assert halt_cause(scene, "p", DOOR, None) == "clutter"
    # Things far from the way and from the door are not the cause: nothing was (noise, drift).
    far = Scene(ROBOT, walkers=((2.0, 3.0),), clutter=((9.0, 0.0),), obstacles=((-3.0, 0.0),))
    assert halt_cause(far, "p", DOOR, None) == "none"
    assert halt_cause(Scene(ROBOT, obstacles=((3.0, -0.2),)), "p", DOOR, None) == "obstacle"


def test_the_tagger_passes_decisions_on_and_counts_false_halts_by_cause() -> None:
    halt = Halt("visual", "blocked", passage="p")
    inner = FunctionMonitor(lambda o, s, n: halt if n == 2 else Continue())
    scenes = iter([Scene(ROBOT, walkers=((4.0, 0.2),))])
    tagger = CauseTagger(inner, lambda: next(scenes), lambda pid: DOOR)
    snip = Snippet("go", Target(5.0, 0.0), target_passage="p")
    o = Observation(np.zeros((2, 2, 3), np.uint8), None, ROBOT)
    tagger.reset(snip)
    assert [tagger.check(o, snip) for _ in range(3)] == [Continue(), halt, Continue()]
    assert tagger.causes == ["walker"] and tagger.passages == ["p"] and inner.resets == 1
    assert false_by_cause(["walker", "blocked", "none", "walker"]) == {
        "walker": 2, "clutter": 0, "obstacle": 0, "none": 1,
    }  # fmt: skip


def test_false_halts_by_cause_add_up_to_the_false_halts() -> None:
    from haltnav_agent.bench.methods import _false_causes, _is_false

    # O setting, door "d" blocked: a halt there is a detection; one on a leg to a point may be
    # the task's obstacle inside an area (not false); one before another door is false.
    causes, passages = ["blocked", "none", "walker"], ["d", None, "e"]
    assert _false_causes(causes, passages, "d") == ["walker"]
    assert sum(_is_false(p, "d") for p in passages) == 1
    # B setting: every halt is false, whatever it was tagged.
    assert _false_causes(causes, passages, None) == causes
