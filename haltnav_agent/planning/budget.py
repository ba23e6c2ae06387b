"""Step budgets for snippets, scaled with the length of the leg they drive.

A fixed budget fails on real buildings: a 40-60 m corridor leg needs more FORWARD steps than a
budget sized for a flat's rooms allows, so the policy runs out a few metres short of the door with
no collision at all. The budget of a leg of planned length ``L`` metres is

    steps = max(min_steps, ceil(factor * L / forward_m) + turn_steps)

``factor`` covers the policy's weaving and slowing near walls, ``turn_steps`` the turns on the
spot (aligning with the door, turning round after a ride), and ``min_steps`` keeps short legs at
the old fixed budget. ``fixed`` replaces the formula with one number for every leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from haltnav_agent.errors import UserError
from haltnav_agent.types import SNIPPET_MAX_STEPS

__all__ = ["StepBudget", "polyline_length"]


@dataclass(frozen=True)
class StepBudget:
    """How many steps a snippet gets.

    Attributes:
        factor: Steps per FORWARD step of planned path (>= 1).
        turn_steps: Steps added for turning on the spot.
        min_steps: The least a leg gets.
        fixed: When set, every leg gets exactly this many steps.
    """

    factor: float = 2.0
    turn_steps: int = 36
    min_steps: int = SNIPPET_MAX_STEPS
    fixed: int | None = None

    def __post_init__(self) -> None:
        if not math.isfinite(self.factor) or self.factor < 1.0:
            raise UserError(f"step budget factor must be a number >= 1, got {self.factor}")
        if self.turn_steps < 0 or self.min_steps < 1:
            raise UserError(
                f"step budget turn_steps must be >= 0 and min_steps >= 1, got "
                f"{self.turn_steps} and {self.min_steps}"
            )
        if self.fixed is not None and self.fixed < 1:
            raise UserError(f"a fixed snippet step budget must be >= 1, got {self.fixed}")

    @classmethod
    def from_options(
        cls, steps: int | None, factor: float | None, *, min_steps: int = SNIPPET_MAX_STEPS
    ) -> StepBudget:
        """The rule the ``--snippet-steps`` / ``--snippet-factor`` options ask for."""
        if steps is not None and factor is not None:
            raise UserError("give --snippet-steps (a fixed budget) or --snippet-factor, not both")
        if factor is not None:
            return cls(factor=factor, min_steps=min_steps)
        return cls(min_steps=min_steps, fixed=steps)

    def steps(self, length_m: float, forward_m: float = 0.25) -> int:
        """The budget of a leg whose planned path is ``length_m`` metres long."""
        if self.fixed is not None:
            return self.fixed
        if forward_m <= 0.0:
            raise UserError(f"forward step must be positive, got {forward_m}")
        length = max(0.0, length_m) if math.isfinite(length_m) else 0.0
        return max(self.min_steps, math.ceil(self.factor * length / forward_m) + self.turn_steps)


def polyline_length(points: tuple[tuple[float, float, str | None], ...]) -> float:
    """Planar length of a route polyline in metres."""
    return sum(
        math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(points, points[1:], strict=False)
    )
