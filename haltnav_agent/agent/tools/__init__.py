"""The navigation tools the dispatcher drives: typed functions over a :class:`NavContext`.

One file per tool (its argument model, the function, its ``prepare`` hook for guided turns);
:data:`NAV_TOOLS` is the registry. Each tool takes a pydantic argument model and returns a typed
:class:`~haltnav_agent.agent.toolkit.ToolOutput` (see :mod:`.results`) with a status and a
compact text. Map ids in arguments are checked against the map; a bad id is an error result
that lists what would be valid, so the model can correct itself. A new tool is one file here
plus one line below.
"""

from __future__ import annotations

from haltnav_agent.agent.context import NavContext
from haltnav_agent.agent.toolkit import Tool, ToolBox
from haltnav_agent.agent.tools import (
    block_area,
    block_passage_pair,
    clear_block,
    dispatch_snippet,
    find_places,
    finish,
    get_route,
    invalidate_passage,
    query_osmag_subgraph,
    reopen_passage,
    replan,
    set_goal,
)
from haltnav_agent.agent.tools.goal import commit_goal
from haltnav_agent.agent.tools.halt_rule import HALT_RULE, HaltRule
from haltnav_agent.agent.tools.results import (
    BeliefOutput,
    DispatchOutput,
    FindPlacesOutput,
    FinishOutput,
    PlaceOption,
    RouteOutput,
    SetGoalOutput,
    SubgraphOutput,
)

__all__ = [
    "HALT_RULE",
    "NAV_TOOLS",
    "BeliefOutput",
    "DispatchOutput",
    "FindPlacesOutput",
    "FinishOutput",
    "HaltRule",
    "PlaceOption",
    "RouteOutput",
    "SetGoalOutput",
    "SubgraphOutput",
    "commit_goal",
    "make_toolbox",
]

NAV_TOOLS: tuple[Tool[NavContext], ...] = (
    find_places.TOOL,
    set_goal.TOOL,
    query_osmag_subgraph.TOOL,
    get_route.TOOL,
    dispatch_snippet.TOOL,
    invalidate_passage.TOOL,
    block_area.TOOL,
    block_passage_pair.TOOL,
    reopen_passage.TOOL,
    clear_block.TOOL,
    replan.TOOL,
    finish.TOOL,
)


def make_toolbox() -> ToolBox[NavContext]:
    """The navigation tools as one ToolBox."""
    return ToolBox(NAV_TOOLS)
