"""Grounding: what a person or a model names (a room, an object, a phrase, a point) as a place.

One grounder serves every entry point; it needs the map only, so it sits just above
:mod:`haltnav_agent.osmag` and below the planner, which routes from and to its :class:`Place`.
"""

from haltnav_agent.grounding.grounder import (
    Candidate,
    Evidence,
    Grounding,
    GroundStatus,
    RouteCost,
    ground,
    ground_area,
    ground_point,
)
from haltnav_agent.grounding.place import Place, PlaceKind
from haltnav_agent.grounding.prior import Prior, default_prior, load_prior
from haltnav_agent.grounding.rank import Ranker

__all__ = [
    "Candidate",
    "Evidence",
    "GroundStatus",
    "Grounding",
    "Place",
    "PlaceKind",
    "Prior",
    "Ranker",
    "RouteCost",
    "ground",
    "ground_area",
    "ground_point",
    "default_prior",
    "load_prior",
]
