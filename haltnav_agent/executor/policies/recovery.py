"""Recovery behaviours of the built-in policy, kept apart from its steering.

A real robot's local planner does not give up, nor push blindly, the moment its memory shows no
way: people walk on, a noisy depth pixel or a pose correction leaves a phantom obstacle, a door
leaf seen from the side looks shut. Before it pushes at its goal (which leaves the judgement to
the halting monitor), the policy re-scans: it turns a full circle in place, so that the
obstacle memory clears what the camera now sees through
(:meth:`~haltnav_agent.executor.policies.localmap.LocalMap.clear_seen`), and then plans again.

The policy still is not told about obstacles and does not judge traversability: a way that is
really blocked stays blocked after the re-scans, and the policy then pushes as before.
"""

from __future__ import annotations

from dataclasses import dataclass

from haltnav_agent.types import Action

__all__ = ["Recovery"]


@dataclass
class Recovery:
    """Per-snippet recovery state and its cost.

    Attributes:
        max_rescans: Full-circle re-scans allowed per snippet before pushing.
        turns_per_circle: Turns that make a full circle (from the action space).
        pending: Turns of the running re-scan still to do.
        rescans: Re-scans started in this snippet.
        steps: Actions spent recovering in this snippet (the recovery cost).
        total_steps: Actions spent recovering since the policy was made.
        total_rescans: Re-scans since the policy was made.
    """

    max_rescans: int = 2
    turns_per_circle: int = 24
    pending: int = 0
    rescans: int = 0
    steps: int = 0
    total_steps: int = 0
    total_rescans: int = 0

    def reset(self) -> None:
        """A new snippet: nothing pending, the re-scan allowance back."""
        self.pending = self.rescans = self.steps = 0

    def active(self) -> bool:
        """Whether a recovery is running (its next action comes from :meth:`next_action`)."""
        return self.pending > 0

    def can_rescan(self) -> bool:
        """Whether another re-scan is allowed in this snippet."""
        return self.rescans < self.max_rescans

    def start_rescan(self) -> None:
        """Begin a full circle in place."""
        self.rescans += 1
        self.total_rescans += 1
        self.pending = self.turns_per_circle

    def next_action(self) -> tuple[int, str]:
        """The recovery's next action and its reason (call only while :meth:`active`)."""
        self.steps += 1
        self.total_steps += 1
        self.pending -= 1
        return int(Action.TURN_LEFT), "recovering: re-scanning for a free way"
