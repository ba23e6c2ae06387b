"""``haltnav run`` from names: the goal is grounded once and carried through the episode."""

from __future__ import annotations

from typing import Any

import pytest

import haltnav_agent.grounding.grounder as grounder
from haltnav_agent.agent.runner import run_episode


def test_the_goal_is_grounded_once_per_run(monkeypatch: pytest.MonkeyPatch) -> None:
    phrases: list[str] = []
    phrase = grounder._phrase

    def counted(*args: Any) -> grounder.Grounding:
        phrases.append(args[1])
        return phrase(*args)

    monkeypatch.setattr(grounder, "_phrase", counted)
    ep = run_episode("home_apartment", "take me to the restroom", monitor="none")
    assert ep.success, ep.message
    # The default start, the episode goal and every get_route share the one grounding.
    assert phrases == ["take me to the restroom"]
