"""The navigation tools as LangChain ``StructuredTool``s bound to a :class:`NavSession`.

Each tool keeps its pydantic argument model as ``args_schema`` and returns
``(text, structured result)`` (``response_format="content_and_artifact"``), so a
``ToolMessage`` carries the compact text for the model and the data in ``artifact``. A failed
call becomes an error ``ToolMessage`` (``status="error"``) the model can read and correct.

Needs the ``langchain`` extra: ``pip install 'haltnav-agent[langchain]'``.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from haltnav_agent.agent.toolkit import Tool
from haltnav_agent.embed.session import NavSession
from haltnav_agent.errors import DependencyMissing
from haltnav_agent.messages import ToolCall

if TYPE_CHECKING:
    from langchain_core.tools import StructuredTool

__all__ = ["langchain_tools"]


def _validation_message(exc: ValidationError) -> str:
    problems = "; ".join(
        f"{'.'.join(str(p) for p in e['loc']) or 'arguments'}: {e['msg']}" for e in exc.errors()
    )
    return f"ERROR: invalid arguments: {problems}"


def _structured(session: NavSession, tool: Tool[Any], ids: itertools.count[int]) -> StructuredTool:
    from langchain_core.tools import StructuredTool, ToolException

    def run(**arguments: Any) -> tuple[str, dict[str, Any] | None]:
        answer = session.execute(
            ToolCall(id=f"lc_{next(ids)}", name=tool.name, arguments=arguments)
        )
        if answer.is_error:
            raise ToolException(answer.content)
        return answer.content, answer.data

    return StructuredTool.from_function(
        func=run,
        name=tool.name,
        description=tool.description,
        args_schema=tool.args_model,
        response_format="content_and_artifact",
        handle_tool_error=True,
        handle_validation_error=_validation_message,
    )


def langchain_tools(session: NavSession, *, session_tools: bool = False) -> list[StructuredTool]:
    """The session's tools as StructuredTools (navigation tools; optionally the session tools).

    Raises:
        DependencyMissing: ``langchain-core`` is not installed.
    """
    try:
        import langchain_core  # noqa: F401
    except ImportError:
        raise DependencyMissing("langchain-core", "langchain", "The LangChain tools") from None
    ids = itertools.count(1)
    return [_structured(session, t, ids) for t in session.tools(session_tools=session_tools)]
