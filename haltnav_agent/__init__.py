"""haltnav_agent: robust goal-oriented robot navigation over an osmAG topological prior."""

from __future__ import annotations

from haltnav_agent._version import __version__
from haltnav_agent.errors import HaltnavError, MapError, NoRoute
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage

__all__ = [
    "Area",
    "HaltnavError",
    "MapError",
    "NoRoute",
    "OsmAGMap",
    "Passage",
    "__version__",
]
