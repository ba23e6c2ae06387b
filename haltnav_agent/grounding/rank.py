"""An optional likelihood ranking of candidates by a language model.

The grounder stays model-free: a :class:`Ranker` (SmolLM2 in
:mod:`haltnav_agent.agent.llm.lm_ranker`, or any other) is passed in and scores "a place where
you can X: <room name>". Its evidence is added beside the offline evidence, smaller than one
matched word, so it orders what the offline stages leave level and, where they find nothing,
ranks the rooms by itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

__all__ = ["LM_WEIGHT", "Ranker"]

LM_WEIGHT = 1.0
"""The most a ranker adds to a candidate (half a matched word)."""


@runtime_checkable
class Ranker(Protocol):
    """Scores how well each room name answers a request (higher is better, any scale)."""

    def score(self, request: str, names: Sequence[str]) -> Sequence[float]:
        """One log-likelihood-like score per name."""
        ...
