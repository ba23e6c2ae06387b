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
    "FindPlacesOutput",
    "FinishOutput",
    "PlaceOption",
    "RouteOutput",
    "SetGoalOutput",
    "SubgraphOutput",
    "UnmetConstraint",
]


class PlaceOption(BaseModel):
    """One place ``find_places`` lists, with why it may be meant.

    Attributes:
        ref: What ``set_goal`` takes to choose it.
        area: The area id.
        name: The area's name.
        level: Its level.
        object: The object it is, for an object candidate.
        score: The grounder's score (higher fits the words better).
        cost_m: Route cost from the robot in metres; ``None`` where unreachable or unknown.
        why: The evidence, one phrase each ("name: kitchen", "object: washbasin").
    """

    ref: str
    area: str
    name: str
    level: str | None = None
    object: str | None = None
    score: float = 0.0
    cost_m: float | None = None
    why: list[str] = Field(default_factory=list)

    def to_text(self) -> str:
        """One line: the reference, the place, its cost and why."""
        what = f"{self.object} in {self.name}" if self.object else self.name
        cost = f"{self.cost_m:.1f} m" if self.cost_m is not None else "no route"
        return (
            f"{self.ref!r}: {what} (area {self.area}, level {self.level}, {cost}, "
            f"score {self.score:g}; {', '.join(self.why) or 'no evidence'})"
        )


class FindPlacesOutput(ToolOutput):
    """Places on the map the words may mean, best first; the dispatcher chooses.

    ``status`` is the grounder's: ``resolved`` (one candidate fits best), ``ambiguous``
    (several fit equally) or ``unknown`` (none fits: ask the user, or try places you know
    fit the request).
    """

    status: Literal["resolved", "ambiguous", "unknown"]
    query: str = ""
    candidates: list[PlaceOption] = Field(default_factory=list)
    message: str = ""
    search_object: str | None = None
    unlisted: int = 0

    def to_text(self) -> str:
        """The ranked candidates, one per line, and what to do next."""
        if self.search_object and self.candidates:
            lines = [
                f"the map does not say where a {self.search_object} is: "
                f"{len(self.candidates)} room(s) to search, likeliest and nearest first:"
            ]
            lines += [f"{i}. {c.to_text()}" for i, c in enumerate(self.candidates, 1)]
            if self.unlisted:
                lines.append(f"({self.unlisted} more room(s) to search after these)")
            lines.append(
                "next: set_goal with candidates=[refs] in the order to search them, then in "
                f"each room dispatch_snippet(goal='goal', mode='search', object="
                f"{self.search_object!r})"
            )
            return "\n".join(lines)
        if not self.candidates:
            return (
                f"NO PLACE matches {self.query!r}: {self.message}. Ask the user what they mean "
                "(finish with success=false and the question), or find_places with other words."
            )
        lines = [f"{self.status}: {len(self.candidates)} place(s) for {self.query!r}:"]
        lines += [f"{i}. {c.to_text()}" for i, c in enumerate(self.candidates, 1)]
        lines.append(
            "next: set_goal with the ref of the place the user means, or candidates=[refs] to "
            "try several in turn"
        )
        return "\n".join(lines)


class SetGoalOutput(ToolOutput):
    """The goal the dispatcher committed."""

    status: Literal["ok"] = "ok"
    goal: str = ""
    area: str = ""
    name: str = ""
    level: str | None = None
    object: str | None = None
    alternatives: list[str] = Field(default_factory=list)
    search_object: str | None = None

    def to_text(self) -> str:
        """One line for the model."""
        what = f"the {self.object} in {self.name}" if self.object else self.name
        if self.search_object:
            what = f"search {self.name} for the {self.search_object}"
        also = f"; after it: {', '.join(self.alternatives)}" if self.alternatives else ""
        return (
            f"goal set: {what} (area {self.area}, level {self.level}){also}; next: get_route "
            "with goal='goal'"
        )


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
    search_object: str | None = None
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
    search: Literal["found", "not_found"] | None = None
    object: str | None = None
    object_position: list[float | str | None] | None = None
    distance_m: float | None = None
    next_candidate: str | None = None
    rooms_left: int = 0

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
        if self.search == "found":
            return (
                f"FOUND the {self.object} at {self.object_position}, {self.distance_m} m away "
                f"after {self.steps} steps; {where}; stopped beside it: finish with success=true"
            )
        if self.search == "not_found":
            then = (
                f"the goal is now the next candidate, {self.next_candidate}: get_route with "
                "goal='goal'"
                if self.next_candidate
                else f"{self.rooms_left} room(s) not searched yet: find_places again to list them"
                if self.rooms_left
                else "no candidate is left: finish with success=false"
            )
            return f"NOT FOUND, saw: {self.reason}; {where}; {then}"
        goal = "; AT GOAL" if self.at_goal else ""
        why = f": {self.reason}" if self.reason else ""
        return f"{self.status.upper()} after {self.steps} steps{why}; {where}{goal}"


class BeliefOutput(ToolOutput):
    """The belief after an update."""

    change: str = ""
    target: str = ""
    closed_passages: list[str] = Field(default_factory=list)
    blocked_areas: list[str] = Field(default_factory=list)
    blocked_pairs: list[str] = Field(default_factory=list)

    def to_text(self) -> str:
        """One line for the model."""
        pairs = f"; blocked pairs: {', '.join(self.blocked_pairs)}" if self.blocked_pairs else ""
        return (
            f"{self.change} {self.target}; closed passages: "
            f"{', '.join(self.closed_passages) or 'none'}"
            f"; blocked areas: {', '.join(self.blocked_areas) or 'none'}{pairs}"
            f"; now call {HALT_RULE.then}"
        )


class FinishOutput(ToolOutput):
    """The episode's end."""

    success: bool = False
    message: str = ""

    def to_text(self) -> str:
        """One line for the model."""
        return f"episode finished: {'success' if self.success else 'failure'}. {self.message}"
