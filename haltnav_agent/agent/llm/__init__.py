"""LLM backends, selected by name through :data:`haltnav_agent.registry.LLMS`.

Nothing is imported until :func:`make_llm` asks for it, so naming a backend whose extra is not
installed costs nothing until it is used.
"""

from __future__ import annotations

from typing import Any

from haltnav_agent.protocols import LLMBackend
from haltnav_agent.registry import LLMS, load_target

__all__ = ["LLM_BACKENDS", "make_llm", "resolve_entry_point"]

LLM_BACKENDS = LLMS
"""Backend name to the ``module:attr`` (a class or a factory) that builds it (the registry)."""

resolve_entry_point = load_target


def make_llm(name: str, **kwargs: Any) -> LLMBackend:
    """Build a backend by registry name, or by a ``module:attr`` entry point of your own.

    Args:
        name: A name in :data:`LLM_BACKENDS` (``route``, ``openai``, ``transformers``,
            ``smollm2``, or a plugin's) or an entry point such as ``mypkg.llms:MyLLM``.
        **kwargs: Passed to the backend's constructor or factory.

    Raises:
        UserError: The name is unknown (the message lists the registered names) or the result
            has no ``complete`` method.
    """
    backend: LLMBackend = LLMS.build(name, **kwargs)
    return backend
