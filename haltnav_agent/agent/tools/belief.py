"""What the three belief tools share: the result after an update."""

from __future__ import annotations

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.events import MapUpdated
from haltnav_agent.agent.tools.results import BeliefOutput
from haltnav_agent.grounding import ground

__all__ = ["area_of", "belief_output"]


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
    )
