"""Traversability scorers by name, through :data:`haltnav_agent.registry.SCORERS`.

The heavy ones (``vlm`` needs torch and transformers) cost nothing until they are asked for.
"""

from __future__ import annotations

from typing import Any

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Scorer
from haltnav_agent.registry import SCORERS

__all__ = ["SCORERS", "make_scorer", "make_scorers"]


def make_scorer(name: str, **kwargs: Any) -> Scorer:
    """Build a scorer by name (``depth``, ``people``, ``vlm``, ``openai``, ``halting_head`` ...).

    Args:
        name: A name in :data:`SCORERS` or a ``module:attr`` of your own.
        **kwargs: The scorer's constructor arguments (``vlm`` needs ``model_path``, ``openai``
            needs ``model`` and ``base_url``, ``halting_head`` needs ``weights``, ``lora_vlm``
            needs ``adapter_dir``).

    Raises:
        UserError: Unknown name or bad arguments.
    """
    scorer: Scorer = SCORERS.build(name, **kwargs)
    return scorer


def make_scorers(names: str) -> tuple[Scorer, ...]:
    """Scorers from a comma-separated list of names with default arguments (``"depth,people"``)."""
    out = tuple(make_scorer(n.strip()) for n in names.split(",") if n.strip())
    if not out:
        raise UserError("no scorer named; give e.g. 'depth' or 'depth,people'")
    return out
