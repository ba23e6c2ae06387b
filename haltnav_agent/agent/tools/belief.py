"""What the belief tools share: the evidence behind an update, and the result after it."""

from __future__ import annotations

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.events import MapUpdated
from haltnav_agent.agent.toolkit import Offer, ToolOutput
from haltnav_agent.agent.tools.results import BeliefOutput
from haltnav_agent.grounding import ground

__all__ = ["area_of", "belief_output", "halt_evidence", "never_offered"]


def never_offered(ctx: NavContext, last: ToolOutput | None) -> Offer | None:
    """A ``prepare`` hook that leaves the tool out of guided turns.

    For the tools that lift a block: nothing the robot sees in a turn reopens a door or clears
    an area (the monitor's own verdicts do that), so a small model is never offered them.
    """
    del ctx, last
    return None


def halt_evidence(ctx: NavContext, passage: str) -> tuple[str, float]:
    """``(source, confidence)`` of an update about ``passage``: the last halt there, if any.

    A dispatcher that invalidates the door the robot just halted at records the monitor's
    evidence (a visual halt is as sure as its score says the way is blocked); anything else is
    the dispatcher's own decision, an operator's.
    """
    h = ctx.halts[-1] if ctx.halts else None
    if h is None or h.passage != passage:
        return "operator", 1.0
    if h.halt_kind == "collision":
        return "collision", 1.0
    return "halt", min(max(1.0 - float(h.score), 0.0), 1.0)


def area_of(ctx: NavContext, ref: str) -> str:
    """The area id an ``area_id`` argument names (an id, a name or a phrase).

    Raises:
        UnknownArea, AmbiguousArea, UserError: It does not ground to one area.
    """
    return ground(ctx.map, ref).require().area_id


def belief_output(ctx: NavContext, change: str, target: str, reason: str) -> BeliefOutput:
    """Emit the update and report the belief after it."""
    ctx.events.emit(MapUpdated(change, target, reason))
    b = ctx.planner.belief
    return BeliefOutput(
        status="ok",
        change=change,
        target=target,
        closed_passages=sorted(b.closed),
        blocked_areas=sorted(b.blocked_areas),
        blocked_pairs=sorted(f"{a}:{p}~{q}" for a, p, q in b.blocked_pairs),
    )
