"""The halt rule, written once: how a snippet halted before a passage P is answered.

A visual halt means the way is blocked: invalidate P (or block the passage pair inside the area
when the obstacle stands between two doors), then replan. Other halts (collisions) are weak
evidence: retry, and invalidate P once retries are spent. The system prompt states the rule,
the dispatch result hints at it, guided turns offer its answers and the offline dispatcher
follows it; all of them read it from :data:`HALT_RULE`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, Protocol

__all__ = ["HALT_RULE", "HaltAnswer", "HaltReport", "HaltRule"]


class HaltReport(Protocol):
    """What the rule reads of a halted snippet (``DispatchOutput`` has it)."""

    @property
    def halted_at(self) -> str | None:
        """The passage a halt concerns, if the snippet halted before one."""
        ...

    @property
    def halt_kind(self) -> str | None:
        """``visual``, ``collision``... (None when it did not halt)."""
        ...

    @property
    def reason(self) -> str:
        """The monitor's reason."""
        ...

    @property
    def area(self) -> str | None:
        """The area the robot stands in now."""
        ...

    @property
    def evidence(self) -> Mapping[str, float | str | bool | None]:
        """The monitor's scalar evidence (distances in metres)."""
        ...


_TIMES = {1: "once", 2: "twice"}


@dataclass(frozen=True)
class HaltAnswer:
    """One answer to a halt.

    Attributes:
        tool: The tool to call.
        arguments: Its arguments; ``None`` for a retry with the halted snippet's own arguments.
    """

    tool: Literal["invalidate_passage", "block_passage_pair", "dispatch_snippet"]
    arguments: dict[str, Any] | None = None


@dataclass(frozen=True)
class HaltRule:
    """What answers a halt at passage P, and what follows.

    Attributes:
        collision_retries: How often a snippet halted by collisions is retried before the
            passage is invalidated.
        mid_area_m: A visual halt whose obstacle stands this much closer than the target
            passage blocks the stretch inside the area (passage pair) rather than the passage.
        answers: The tools a guided turn offers after a halt at P, preferred first.
        then: The tool that follows a belief update.
    """

    collision_retries: int = 1
    mid_area_m: float = 2.5
    answers: tuple[str, ...] = ("invalidate_passage", "dispatch_snippet")
    then: str = "replan"

    @property
    def hint(self) -> str:
        """The hint a halted dispatch result ends with."""
        return f"consider {self.answers[0]} then {self.then}"

    def prompt_values(self) -> dict[str, str]:
        """The rule as sentences for the system prompt's ``$..._halt_rule`` placeholders."""
        times = _TIMES.get(self.collision_retries, f"{self.collision_retries} times")
        return {
            "visual_halt_rule": (
                "If a snippet is HALTED by a visual check, the way is blocked: invalidate that "
                "passage (or the\n   passage pair inside the area when the obstacle stands "
                f"between two doors), then {self.then}."
            ),
            "collision_halt_rule": (
                f"If a snippet is halted by collisions, retry it {times}; if it halts again, "
                "invalidate the passage."
            ),
        }

    def rank(self, tool: str, out: HaltReport) -> int | None:
        """Where ``tool`` stands among the answers offered after ``out`` (``None``: not one)."""
        if out.halted_at is None or tool not in self.answers:
            return None
        return self.answers.index(tool)

    def answer(
        self,
        out: HaltReport,
        passage: str | None,
        *,
        tries: int,
        entry: str | None,
        pair_blocked: bool,
        can_retry: bool,
    ) -> HaltAnswer | None:
        """The answer to a halted snippet, for a dispatcher that follows the rule as written.

        Args:
            out: The halted dispatch result.
            passage: The passage concerned (the result's, or the one the snippet targeted).
            tries: Snippets toward the same target halted or failed in a row, this one included.
            entry: The passage the robot entered its current area through, if known.
            pair_blocked: Whether a passage pair ending at ``passage`` was blocked already
                (the robot is then past that stretch, so the passage itself is blocked).
            can_retry: Whether the halted snippet's call is known (so it can be sent again).

        Returns:
            The call to make, or ``None`` when the rule has nothing to say (no passage and no
            retry left).
        """
        if out.halt_kind == "visual" and passage:
            reason = str(out.reason or "blocked")[:200]
            obstacle = out.evidence.get("nearest_obstacle_m")
            door = out.evidence.get("passage_distance_m")
            mid_area = (
                isinstance(obstacle, int | float)
                and isinstance(door, int | float)
                and door - obstacle >= self.mid_area_m
            )
            if mid_area and entry and out.area and entry != passage and not pair_blocked:
                return HaltAnswer(
                    "block_passage_pair",
                    {
                        "area_id": out.area,
                        "from_passage": entry,
                        "to_passage": passage,
                        "reason": reason,
                    },
                )
            return HaltAnswer("invalidate_passage", {"passage_id": passage, "reason": reason})
        if not can_retry:
            return None
        if tries <= self.collision_retries:
            return HaltAnswer("dispatch_snippet")
        if passage:
            reason = str(out.reason or "repeated collisions")[:200]
            return HaltAnswer("invalidate_passage", {"passage_id": passage, "reason": reason})
        return None


HALT_RULE = HaltRule()
"""The rule as the project states it (one collision retry, 2.5 m for a mid-area obstacle)."""
