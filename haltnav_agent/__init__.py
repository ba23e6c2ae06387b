"""haltnav_agent: robust goal-oriented robot navigation over an osmAG topological prior.

The map model and the errors load with the package. The facade (:class:`Navigator`,
:class:`NavSession`, :func:`build_sim_session`) loads on first use (PEP 562), so that
``import haltnav_agent`` stays light for code that only reads maps.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from haltnav_agent._version import __version__
from haltnav_agent.errors import HaltnavError, MapError, NoRoute
from haltnav_agent.osmag.model import Area, OsmAGMap, Passage

if TYPE_CHECKING:
    from haltnav_agent.agent.compose import build_sim_session
    from haltnav_agent.agent.navigator import Navigator, NavigatorConfig
    from haltnav_agent.embed.session import NavSession

__all__ = [
    "Area",
    "HaltnavError",
    "MapError",
    "NavSession",
    "Navigator",
    "NavigatorConfig",
    "NoRoute",
    "OsmAGMap",
    "Passage",
    "__version__",
    "build_sim_session",
]

# Where each lazily exported name lives.
_LAZY = {
    "Navigator": "haltnav_agent.agent.navigator",
    "NavigatorConfig": "haltnav_agent.agent.navigator",
    "NavSession": "haltnav_agent.embed.session",
    "build_sim_session": "haltnav_agent.agent.compose",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'haltnav_agent' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
