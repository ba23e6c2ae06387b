"""The Reactive Visual Halting monitor: the termination function beta(o_t, m_i).

``beta = [sum of the last k collision flags >= tau_c] OR [scorer score < tau_s]``. The collision
term is bottom-up (the robot keeps bumping: the snippet ends); the visual term is top-down (the
way to the snippet's target passage looks blocked: the agent also invalidates the passage and
replans). The executor calls :meth:`HaltingMonitor.check` after every step and stops on a
:class:`~haltnav_agent.types.Halt`.

The visual term is only evaluated while the target passage is *ahead and in range* (midpoint
within ``max_score_distance_m`` and inside the field of view), so clutter far away or behind the
robot never halts it, and at most once every ``score_every_n`` steps, so slow scorers fit.

Patience (``patience_steps``, on in the ``full`` preset: :data:`PATIENCE`): a blocked verdict
first answers :class:`~haltnav_agent.types.Wait`, so the executor holds the robot still and the
monitor scores every held frame; the first clear verdict ends the wait (a person stepped out of
the doorway, a noisy frame was followed by a clean one) and the snippet goes on. Only a way that
stays blocked for ``patience_steps`` held frames halts, so the dispatcher invalidates a passage
only on a blockage that persisted. ``patience_budget_steps`` bounds the waiting of one snippet
(a way that flickers between blocked and clear halts once it is spent). The held frames are
scored from one viewpoint, so a way that stayed blocked through them is judged once more from
another (``confirm_view_m``, on in the ``full`` preset): the robot drives on (the policy's own
actions) while every step is scored, and the monitor halts at the first blocked verdict from
at least that far from where it held; a clear verdict on the way forgets the blockage (a box
or a door jamb seen at an angle hid an opening that a nearer view shows; the pose estimate
had drifted and put the map's door beside the opening the camera sees). The collision term is
patient once per snippet too (``bump_wait_steps``): the first time the collision window fills,
the robot holds still that long (a person it bumped into steps aside), the window starts
afresh, and only bumping on halts.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Monitor, Scorer
from haltnav_agent.registry import MONITORS
from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer
from haltnav_agent.rvh.geometry import passage_view
from haltnav_agent.types import (
    Continue,
    Decision,
    Halt,
    Observation,
    Pose,
    Snippet,
    TraversabilityScore,
    Wait,
)

__all__ = [
    "MONITOR_KINDS",
    "CollisionOnlyMonitor",
    "HaltingMonitor",
    "PATIENCE",
    "MonitorStats",
    "NullMonitor",
    "Patience",
    "ScorerStats",
    "full_monitor",
    "make_monitor",
]

_log = logging.getLogger(__name__)

# Stateless, so one shared default instance is safe.
_DEFAULT_SCORER = DepthGeometryScorer()


@dataclass(frozen=True)
class Patience:
    """How long the full monitor waits for a blocked-looking way to clear before it halts.

    Attributes:
        confirm_view_m: How far from where it held the robot must see the way still blocked.
        bump_wait_steps: Held frames after the collision window first fills in a snippet.
        steps: Held frames a blockage must persist through (at the realistic profile's 0.4 s
            per step, 15 steps are 6 s: longer than a person stands in a doorway, 3.2 s, plus the
            time to walk out of view; short beside a robot's mission).
        budget_steps: Held frames one snippet may spend waiting in all.
    """

    steps: int = 15
    budget_steps: int = 45
    confirm_view_m: float = 0.5
    bump_wait_steps: int = 8


PATIENCE = Patience()
"""The ``full`` preset's patience (``haltnav run/bench``); ``patience_steps=0`` turns it off."""


@dataclass(frozen=True)
class ScorerStats:
    """Call statistics of one scorer inside a monitor.

    Attributes:
        name: The scorer's name.
        calls: Times it was evaluated.
        failures: Calls that raised or returned ``status == "error"``.
        unavailable: Calls that returned ``status == "unavailable"``.
        total_ms: Wall time spent in the scorer.
    """

    name: str
    calls: int = 0
    failures: int = 0
    unavailable: int = 0
    total_ms: float = 0.0

    @property
    def mean_ms(self) -> float:
        """Mean milliseconds per call (0 before the first call)."""
        return self.total_ms / self.calls if self.calls else 0.0


@dataclass(frozen=True)
class MonitorStats:
    """What a monitor did since it was built (or since :meth:`HaltingMonitor.reset_stats`).

    Attributes:
        checks: Calls to ``check``.
        visual_evaluations: Steps on which the scorers ran.
        visual_out_of_range: Steps on which the visual term was due but the target passage was
            not ahead within range.
        collision_halts: Halts by the collision term.
        visual_halts: Halts by the visual term.
        waits: Held frames the visual term asked for (patience).
        waits_cleared: Waits that ended with the way clear (no halt).
        scorers: Per-scorer statistics.
    """

    checks: int = 0
    visual_evaluations: int = 0
    visual_out_of_range: int = 0
    collision_halts: int = 0
    visual_halts: int = 0
    waits: int = 0
    waits_cleared: int = 0
    scorers: tuple[ScorerStats, ...] = ()


class HaltingMonitor:
    """Collision window plus traversability scorer(s) with a threshold.

    Args:
        scorer: One scorer, several (the lowest valid score decides) or ``None`` for the
            collision term only. Defaults to :class:`DepthGeometryScorer`.
        collision_window_k: Length k of the sliding window of collision flags.
        collision_threshold_tau_c: Halt when at least tau_c of the last k steps collided.
        score_threshold_tau_s: Halt when a score is below tau_s.
        score_every_n: Evaluate the scorers at most once every N steps.
        min_steps_before_visual: Steps of a snippet before the visual term may run.
        max_score_distance_m: Only score while the passage midpoint is at most this far.
        min_score_distance_m: ... and at least this far (inside a doorway the door frame fills
            the view).
        fov_margin_deg: The midpoint must be this far inside the field of view's edge.
        visual_confirmations: Consecutive blocked scores needed for a visual halt.
        score_target_legs: Also score legs that end at a point rather than a passage (such a
            halt has no passage to invalidate).
        patience_steps: Held frames a blocked verdict must persist through before a visual
            halt (0: halt at once); see the module docstring.
        patience_budget_steps: Held frames one snippet may spend waiting (default: three
            waits' worth).
        confirm_view_m: After a wait, the way must also look blocked from a viewpoint this far
            from where the robot held (0: halt right after the wait).
        bump_wait_steps: The first time in a snippet the collision term would halt, hold this
            many frames instead and start the window afresh (0: halt at once).
    """

    def __init__(
        self,
        scorer: Scorer | Sequence[Scorer] | None = _DEFAULT_SCORER,
        *,
        collision_window_k: int = 5,
        collision_threshold_tau_c: int = 3,
        score_threshold_tau_s: float = 0.5,
        score_every_n: int = 1,
        min_steps_before_visual: int = 0,
        max_score_distance_m: float = 4.0,
        min_score_distance_m: float = 0.3,
        fov_margin_deg: float = 5.0,
        visual_confirmations: int = 1,
        score_target_legs: bool = False,
        patience_steps: int = 0,
        patience_budget_steps: int | None = None,
        confirm_view_m: float = 0.0,
        bump_wait_steps: int = 0,
    ) -> None:
        if collision_window_k < 1:
            raise UserError(f"collision_window_k must be >= 1, got {collision_window_k}")
        if not 1 <= collision_threshold_tau_c <= collision_window_k:
            raise UserError(
                f"collision_threshold_tau_c must be in 1..collision_window_k "
                f"({collision_window_k}), got {collision_threshold_tau_c}"
            )
        if not 0.0 <= score_threshold_tau_s <= 1.0:
            raise UserError(f"score_threshold_tau_s must be in [0, 1], got {score_threshold_tau_s}")
        if score_every_n < 1 or visual_confirmations < 1 or min_steps_before_visual < 0:
            raise UserError(
                "score_every_n and visual_confirmations must be >= 1, min_steps_before_visual >= 0"
            )
        if not 0.0 <= min_score_distance_m < max_score_distance_m:
            raise UserError("need 0 <= min_score_distance_m < max_score_distance_m")
        budget = 3 * patience_steps if patience_budget_steps is None else patience_budget_steps
        if confirm_view_m < 0.0 or bump_wait_steps < 0:
            raise UserError(
                f"confirm_view_m and bump_wait_steps must be >= 0, got {confirm_view_m} and "
                f"{bump_wait_steps}"
            )
        if patience_steps < 0 or budget < 0:
            raise UserError(
                f"patience_steps and patience_budget_steps must be >= 0, got {patience_steps} "
                f"and {budget}"
            )
        if scorer is None:
            scorers: tuple[Scorer, ...] = ()
        elif isinstance(scorer, Sequence):
            scorers = tuple(scorer)
        else:
            scorers = (scorer,)
        for s in scorers:
            if not callable(getattr(s, "score", None)) or not isinstance(
                getattr(s, "name", None), str
            ):
                raise UserError(f"{s!r} is not a Scorer (needs .name and .score(...))")
        self.scorers = scorers
        self.collision_window_k = collision_window_k
        self.collision_threshold_tau_c = collision_threshold_tau_c
        self.score_threshold_tau_s = score_threshold_tau_s
        self.score_every_n = score_every_n
        self.min_steps_before_visual = min_steps_before_visual
        self.max_score_distance_m = max_score_distance_m
        self.min_score_distance_m = min_score_distance_m
        self.fov_margin_deg = fov_margin_deg
        self.visual_confirmations = visual_confirmations
        self.score_target_legs = score_target_legs
        self.patience_steps = patience_steps
        self.patience_budget_steps = budget
        self.confirm_view_m = confirm_view_m
        self.bump_wait_steps = bump_wait_steps
        self._bump_hold = 0
        self._bump_waited = False
        self._held_at: Pose | None = None
        self._held_waited = 0
        self._waiting = 0
        self._waited = 0
        self.last_scores: tuple[TraversabilityScore, ...] = ()
        self.last_error: str | None = None
        self._window: deque[bool] = deque(maxlen=collision_window_k)
        self._checks = 0
        self._since_eval = score_every_n
        self._blocked_run = 0
        self.reset_stats()

    # -- Monitor protocol -------------------------------------------------------------------

    def reset(self, snippet: Snippet) -> None:
        """Forget the previous snippet's collisions, cadence and scores (statistics are kept)."""
        del snippet
        self._window.clear()
        self._checks = 0
        self._since_eval = self.score_every_n
        self._blocked_run = 0
        self._waiting = 0
        self._waited = 0
        self._held_at = None
        self._bump_hold = 0
        self._bump_waited = False
        self.last_scores = ()

    def check(self, observation: Observation, snippet: Snippet) -> Decision:
        """Continue, or Halt on repeated collisions or a blocked way to the target passage."""
        self._checks += 1
        self._n_checks += 1
        self._window.append(bool(observation.collided))
        if self._bump_hold:
            return self._hold_after_bumps()
        bumps = sum(self._window)
        if bumps >= self.collision_threshold_tau_c:
            if self.bump_wait_steps and not self._bump_waited:
                self._bump_waited = True
                self._window.clear()
                self._bump_hold = self.bump_wait_steps
                return self._hold_after_bumps()
            self._collision_halts += 1
            return Halt(
                halt_kind="collision",
                reason=f"{bumps} collisions in the last {len(self._window)} steps",
                score=float(bumps),
                passage=snippet.target_passage,
                step=observation.step,
                evidence={
                    "collisions": bumps,
                    "window_k": self.collision_window_k,
                    "tau_c": self.collision_threshold_tau_c,
                    "pose": observation.pose.as_list(),
                },
            )
        if self._waiting or self._held_at is not None:
            return self._recheck(observation, snippet)
        if not self.scorers or self._checks <= self.min_steps_before_visual:
            return Continue()
        self._since_eval += 1
        if self._since_eval < self.score_every_n:
            return Continue()
        if not self._passage_in_range(observation, snippet):
            self._out_of_range += 1
            return Continue()
        self._since_eval = 0
        return self._visual(observation, snippet)

    # -- statistics -------------------------------------------------------------------------

    def stats(self) -> MonitorStats:
        """Counts and per-scorer timings so far."""
        return MonitorStats(
            checks=self._n_checks,
            visual_evaluations=self._evaluations,
            visual_out_of_range=self._out_of_range,
            collision_halts=self._collision_halts,
            visual_halts=self._visual_halts,
            waits=self._waits,
            waits_cleared=self._waits_cleared,
            scorers=tuple(self._scorer_stats.values()),
        )

    def reset_stats(self) -> None:
        """Zero the statistics."""
        self._n_checks = self._evaluations = self._out_of_range = 0
        self._collision_halts = self._visual_halts = 0
        self._waits = self._waits_cleared = 0
        self._scorer_stats: dict[str, ScorerStats] = {
            s.name: ScorerStats(s.name) for s in self.scorers
        }

    # -- internals --------------------------------------------------------------------------

    def look_at(self, obs: Observation, snippet: Snippet) -> TraversabilityScore | None:
        """Score the way to ``snippet``'s passage in ``obs`` without halting anything.

        For re-probing a passage believed closed that is in view: the worst valid score of the
        scorers, or None when there is no scorer, the passage is out of range or out of view,
        or no scorer could judge the frame.
        """
        if not self.scorers or not self._passage_in_range(obs, snippet):
            return None
        valid = [
            r for r in (self._run_scorer(s, obs, snippet) for s in self.scorers) if r.status == "ok"
        ]
        return min(valid, key=lambda r: r.score) if valid else None

    def _passage_in_range(self, obs: Observation, snippet: Snippet) -> bool:
        if snippet.passage_segment is None and not self.score_target_legs:
            return False
        view = passage_view(snippet, obs.pose)
        return (
            self.min_score_distance_m <= view.distance_m <= self.max_score_distance_m
            and view.in_view(obs.hfov_deg, self.fov_margin_deg)
        )

    def _run_scorer(
        self, scorer: Scorer, obs: Observation, snippet: Snippet
    ) -> TraversabilityScore:
        t0 = time.perf_counter()
        try:
            res = scorer.score(obs.rgb, obs.depth, snippet, obs.pose)
            if not (isinstance(res.score, float | int) and math.isfinite(res.score)):
                raise ValueError(f"score {res.score!r} is not a finite number")
        except Exception as exc:  # a broken scorer must never crash the executor loop
            self.last_error = f"{scorer.name}: {type(exc).__name__}: {exc}"
            _log.warning("scorer %s failed: %s", scorer.name, exc)
            res = TraversabilityScore(
                score=0.5,
                explanation=f"scorer failed: {exc}",
                scorer=scorer.name,
                evidence={"error": f"{type(exc).__name__}: {exc}"},
                status="error",
            )
        ms = (time.perf_counter() - t0) * 1e3
        old = self._scorer_stats.get(scorer.name, ScorerStats(scorer.name))
        self._scorer_stats[scorer.name] = ScorerStats(
            name=old.name,
            calls=old.calls + 1,
            failures=old.failures + (res.status == "error"),
            unavailable=old.unavailable + (res.status == "unavailable"),
            total_ms=old.total_ms + ms,
        )
        return res

    def _hold_after_bumps(self) -> Decision:
        self._bump_hold -= 1
        self._waits += 1
        waited = self.bump_wait_steps - self._bump_hold
        return Wait(reason="bumped into something: waiting for it to move", waited=waited)

    def _recheck(self, obs: Observation, snippet: Snippet) -> Decision:
        """A held or confirming frame: score it at once (no cadence); out of range ends a wait."""
        if not self._passage_in_range(obs, snippet):
            self._waiting = 0
            self._out_of_range += 1
            return Continue()
        self._since_eval = 0
        return self._visual(obs, snippet)

    def _visual(self, obs: Observation, snippet: Snippet) -> Decision:
        self._evaluations += 1
        results = tuple(self._run_scorer(s, obs, snippet) for s in self.scorers)
        self.last_scores = results
        valid = [r for r in results if r.status == "ok"]
        if not valid:
            # No verdict on a held frame: hold on (bounded), the next frame may judge.
            return self._wait("no scorer could judge the frame") if self._waiting else (Continue())
        worst = min(valid, key=lambda r: r.score)
        if worst.score >= self.score_threshold_tau_s:
            self._blocked_run = 0
            self._held_at = None
            if self._waiting:
                self._waiting = 0
                self._waits_cleared += 1
            return Continue()
        self._blocked_run += 1
        if self._blocked_run < self.visual_confirmations:
            return Continue()
        patient = self._waiting < self.patience_steps and self._waited < self.patience_budget_steps
        if self._held_at is None and patient:
            return self._wait(f"{worst.scorer}: {worst.explanation}")
        waited, self._waiting = self._waiting, 0
        moved = 0.0
        if self.confirm_view_m > 0.0:
            if self._held_at is None:
                self._held_at = obs.pose  # drive on and judge again from elsewhere
                self._held_waited = waited
                return Continue()
            moved = obs.pose.distance_to(self._held_at.x, self._held_at.y)
            if moved + 1e-6 < self.confirm_view_m:
                return Continue()
            waited, self._held_at = self._held_waited, None
        self._visual_halts += 1
        evidence: dict[str, Any] = dict(worst.evidence)
        evidence.update(
            scorer=worst.scorer,
            scores={r.scorer: round(float(r.score), 4) for r in results},
            tau_s=self.score_threshold_tau_s,
            pose=obs.pose.as_list(),
            waited_steps=waited,
            confirmed_from_m=round(moved, 3),
        )
        held = f" (still blocked after {waited} held frames)" if waited else ""
        if moved:
            held = held[:-1] + f" and {moved:.1f} m on)" if held else f" (and {moved:.1f} m on)"
        return Halt(
            halt_kind="visual",
            reason=f"{worst.scorer}: {worst.explanation}{held}",
            score=float(worst.score),
            passage=snippet.target_passage,
            step=obs.step,
            evidence=evidence,
        )

    def _wait(self, why: str) -> Decision:
        """Hold one more frame, or halt-free Continue when the wait is used up with no verdict."""
        if self._waiting >= self.patience_steps or self._waited >= self.patience_budget_steps:
            self._waiting = 0
            return Continue()
        self._waiting += 1
        self._waited += 1
        self._waits += 1
        return Wait(reason=f"waiting for the way to clear: {why}", waited=self._waiting)


class CollisionOnlyMonitor(HaltingMonitor):
    """The collision term alone (the ablation without visual halting)."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.pop("scorer", None)
        super().__init__(None, **kwargs)


class NullMonitor:
    """Never halts (the ablation without any monitor); counts its checks."""

    def __init__(self, **kwargs: Any) -> None:
        del kwargs  # accepts and ignores monitor options so make_monitor can pass them through
        self._checks = 0

    def reset(self, snippet: Snippet) -> None:
        """Nothing to forget."""
        del snippet

    def check(self, observation: Observation, snippet: Snippet) -> Decision:
        """Always Continue."""
        del observation, snippet
        self._checks += 1
        return Continue()

    def stats(self) -> MonitorStats:
        """Only the number of checks."""
        return MonitorStats(checks=self._checks)


def full_monitor(**kwargs: Any) -> Monitor:
    """The full RVH monitor with :data:`PATIENCE`.

    ``scorer=`` may also be names, comma-separated (``"depth,people"``).
    """
    kwargs.setdefault("patience_steps", PATIENCE.steps)
    kwargs.setdefault("patience_budget_steps", PATIENCE.budget_steps)
    kwargs.setdefault("confirm_view_m", PATIENCE.confirm_view_m)
    kwargs.setdefault("bump_wait_steps", PATIENCE.bump_wait_steps)
    scorer = kwargs.pop("scorer", _DEFAULT_SCORER)
    if isinstance(scorer, str):  # names from the CLI: "depth" or "depth,people"
        from haltnav_agent.rvh.scorers import make_scorers

        scorer = make_scorers(scorer)
    return HaltingMonitor(scorer, **kwargs)


MONITOR_KINDS = MONITORS
"""Monitor presets by name (the registry's ``full``, ``collision``, ``none`` and plugins)."""


def make_monitor(kind: str = "full", **kwargs: Any) -> Monitor:
    """Build a monitor by the CLI's name: ``full``, ``collision``, ``none`` or a plugin's.

    Args:
        kind: Which ablation.
        **kwargs: :class:`HaltingMonitor` options; ``scorer=`` (only for ``full``) may also be
            scorer names, comma-separated (``"depth,people"``; see ``registry.SCORERS``).

    Raises:
        UserError: Unknown kind or bad option.
    """
    factory = MONITORS.load(kind)
    try:
        monitor: Monitor = factory(**kwargs)
    except TypeError as exc:
        raise UserError(f"bad option for monitor {kind!r}: {exc}") from None
    return monitor
