"""The typed results of the navigation tools, shared by the tools that return them.

The guide (:mod:`haltnav_agent.agent.gating`) and the offline dispatcher match on these types;
wires and cassettes see their JSON form.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from haltnav_agent.agent.toolkit import ToolOutput
from haltnav_agent.agent.tools.halt_rule import HALT_RULE

__all__ = [
    "BeliefOutput",
    "DispatchOutput",
    "FinishOutput",
    "RouteOutput",
    "SubgraphOutput",
    "UnmetConstraint",
]


class SubgraphOutput(ToolOutput):
    """The areas and passages around a place."""

    center: str = ""
    text: str = ""
    areas: list[str] = Field(default_factory=list)
    passages: list[str] = Field(default_factory=list)

    def to_text(self) -> str:
        """The rendered neighbourhood."""
        return self.text


class UnmetConstraint(BaseModel):
    """A route constraint no route meets, and why."""

    constraint: str
    reason: str
    relaxable: bool = True


class RouteOutput(ToolOutput):
    """A route from the robot, or why there is none.

    ``unmet``: a route exists, but none that meets the constraints listed in ``unmet``.
    """

    status: Literal["ok", "no_route", "unmet", "error"]
    goal: str = ""
    areas: list[str] = Field(default_factory=list)
    area_names: list[str] = Field(default_factory=list)
    passages: list[str] = Field(default_factory=list)
    cost_m: float | None = None
    next_passage: str | None = None
    next_area: str | None = None
    goal_object: str | None = None
    message: str = ""
    via: list[str] = Field(default_factory=list)
    avoid: list[str] = Field(default_factory=list)
    unmet: list[UnmetConstraint] = Field(default_factory=list)

    def to_text(self) -> str:
        """One line: the areas with the passage ids between them, the cost, the next step."""
        if self.status == "unmet":
            lift = [u.constraint for u in self.unmet if u.relaxable]
            return (
                f"NO ROUTE to {self.goal} meets the constraints: {self.message}; without "
                f"{' and '.join(lift)} there is one (ask the user, or call get_route with "
                "that constraint left out)"
            )
        if self.status != "ok":
            return f"NO ROUTE to {self.goal}: {self.message}"
        parts = [self.area_names[0]] if self.area_names else []
        for pid, name in zip(self.passages, self.area_names[1:], strict=False):
            parts.append(f"-[{pid}]-> {name}")
        nxt = (
            f"next: dispatch through passage {self.next_passage} to {self.next_area}"
            if self.next_passage
            else "next: the goal is in this area; dispatch with goal"
        )
        kept = (f"; passing {', '.join(self.via)}" if self.via else "") + (
            f"; avoiding {', '.join(self.avoid)}" if self.avoid else ""
        )
        return f"route to {self.goal}: {' '.join(parts)}; {self.cost_m:.1f} m{kept}; {nxt}"


class DispatchOutput(ToolOutput):
    """How a snippet ended and where the robot is now."""

    status: Literal["arrived", "halted", "stopped", "budget_exhausted", "failed", "error"]
    steps: int = 0
    area: str | None = None
    area_name: str | None = None
    pose: list[float | str | None] = Field(default_factory=list)
    passage: str | None = None
    halt_kind: str | None = None
    reason: str = ""
    evidence: dict[str, float | str | bool | None] = Field(default_factory=dict)
    at_goal: bool = False

    @property
    def halted_at(self) -> str | None:
        """The passage a halt concerns, if the snippet halted before one."""
        return self.passage if self.status == "halted" and self.passage else None

    def to_text(self) -> str:
        """One line for the model."""
        where = f"now in {self.area_name} ({self.area})"
        if self.status == "halted":
            return (
                f"HALTED ({self.halt_kind}) before passage {self.passage}: {self.reason}; {where}"
                f"; {HALT_RULE.hint}"
            )
        goal = "; AT GOAL" if self.at_goal else ""
        why = f": {self.reason}" if self.reason else ""
        return f"{self.status.upper()} after {self.steps} steps{why}; {where}{goal}"


class BeliefOutput(ToolOutput):
    """The belief after an update."""

    change: str = ""
    target: str = ""
    closed_passages: list[str] = Field(default_factory=list)
    blocked_areas: list[str] = Field(default_factory=list)

    def to_text(self) -> str:
        """One line for the model."""
        return (
            f"{self.change} {self.target}; closed passages: {', '.join(self.closed_passages)}"
            f"; blocked areas: {', '.join(self.blocked_areas) or 'none'}; now call {HALT_RULE.then}"
        )


class FinishOutput(ToolOutput):
    """The episode's end."""

    success: bool = False
    message: str = ""

    def to_text(self) -> str:
        """One line for the model."""
        return f"episode finished: {'success' if self.success else 'failure'}. {self.message}"
