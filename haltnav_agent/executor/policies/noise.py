"""The noise model that turns the built-in policy into a weaker executor."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from haltnav_agent.errors import UserError
from haltnav_agent.types import Action

__all__ = ["NoiseModel", "perturb"]


@dataclass(frozen=True)
class NoiseModel:
    """How a weaker executor deviates from the built-in policy.

    Attributes:
        wrong_turn_p: Per step, the probability of a turn the wrong way instead of the chosen
            action.
        drift_deg: Per snippet, the believed passage and target are rotated about the start
            position by an angle drawn uniformly from ``[-drift_deg, drift_deg]``.
        early_stop_p: Per step, the probability of a STOP before the target.
        seed: Seeds the draws (overridden by :class:`BuiltinPolicy`'s own ``seed``).
    """

    wrong_turn_p: float = 0.0
    drift_deg: float = 0.0
    early_stop_p: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        for name in ("wrong_turn_p", "early_stop_p"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise UserError(f"NoiseModel.{name} must be in [0, 1], got {v}")
        if not 0.0 <= self.drift_deg <= 180.0:
            raise UserError(f"NoiseModel.drift_deg must be in [0, 180], got {self.drift_deg}")


def perturb(
    action: int, reason: str, noise: NoiseModel, rng: np.random.Generator
) -> tuple[int, str]:
    """Apply the per-step deviations (early stop, wrong turn) to a chosen action."""
    if action == Action.STOP:
        return action, reason
    if noise.early_stop_p > 0.0 and rng.random() < noise.early_stop_p:
        return int(Action.STOP), "noise: early stop"
    if noise.wrong_turn_p > 0.0 and rng.random() < noise.wrong_turn_p:
        if action == Action.TURN_LEFT:
            return int(Action.TURN_RIGHT), "noise: wrong turn"
        if action == Action.TURN_RIGHT:
            return int(Action.TURN_LEFT), "noise: wrong turn"
        left = rng.random() < 0.5
        return int(Action.TURN_LEFT if left else Action.TURN_RIGHT), "noise: wrong turn"
    return action, reason
