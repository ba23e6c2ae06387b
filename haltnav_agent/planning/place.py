"""Where a route starts or ends: the grounder's :class:`Place`, and text parsed into one."""

from __future__ import annotations

from haltnav_agent.grounding import Place, ground
from haltnav_agent.osmag.model import OsmAGMap

__all__ = ["Place", "parse_place"]


def parse_place(m: OsmAGMap, text: str) -> Place:
    """Ground ``text`` as a route end (see :func:`haltnav_agent.grounding.ground`).

    An object that several areas hold is one place: the route goes to the nearest holder.

    Raises:
        UserError: ``text`` is empty or names a structure.
        UnknownArea: Nothing in the map matches (the message suggests close names).
        AmbiguousArea: A name matches areas on several levels.
    """
    return ground(m, text).require(any_holder=True)
