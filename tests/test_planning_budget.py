from __future__ import annotations

import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.planning.budget import StepBudget, polyline_length


def test_budget_scales_with_the_leg_and_keeps_a_floor() -> None:
    b = StepBudget(factor=2.0, turn_steps=36, min_steps=200)
    assert b.steps(5.0, 0.25) == 200  # short legs keep the old fixed budget
    assert b.steps(50.0, 0.25) == 2 * 200 + 36  # a 50 m corridor gets 436 steps, not 200
    assert b.steps(50.0, 0.5) == 236
    assert b.steps(float("inf"), 0.25) == 200
    assert StepBudget(fixed=75).steps(50.0) == 75


def test_budget_from_cli_options_and_bad_values() -> None:
    assert StepBudget.from_options(None, None) == StepBudget()
    assert StepBudget.from_options(300, None).fixed == 300
    assert StepBudget.from_options(None, 3.0, min_steps=250) == StepBudget(3.0, min_steps=250)
    with pytest.raises(UserError, match="not both"):
        StepBudget.from_options(300, 3.0)
    with pytest.raises(UserError, match="factor"):
        StepBudget(factor=0.5)
    with pytest.raises(UserError, match="fixed"):
        StepBudget(fixed=0)
    with pytest.raises(UserError, match="forward step"):
        StepBudget().steps(3.0, 0.0)


def test_polyline_length() -> None:
    assert polyline_length(((0.0, 0.0, "1"), (3.0, 4.0, "1"), (3.0, 5.0, "2"))) == 6.0
