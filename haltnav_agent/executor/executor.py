"""The executor: runs one snippet on a backend with a local policy, step by step.

The step loop is the one place where the monitor hook lives: after every backend step the
executor calls ``monitor.check(observation, snippet)`` exactly once, before it looks at anything
else, so a halt always wins over the other endings of that step.

Endings, in the order they are checked after a step: the monitor's :class:`Halt` (``halted``),
arrival within :attr:`Snippet.arrive_radius` of the target on its level (``arrived``, see
``stop_on_arrival``), the step budget (``budget_exhausted``). A monitor's :class:`Wait` (its
patience: the way looks blocked, perhaps only for a moment) holds the robot: instead of the
policy's next action the executor sends one STOP to the backend as a stand-still step (time
passes, the camera looks again; it counts as a step and in :attr:`SnippetResult.waited`) and asks
the monitor again, until it answers otherwise. A backend whose action space has no STOP cannot
stand still on request, so there a Wait counts as Continue. Before each step the cancel event is
checked (``stopped``, message ``cancelled``). A STOP from the policy ends the snippet ``arrived``
when the robot is within the radius, else ``stopped``; STOP is not sent to the backend (the robot
already stands still between discrete actions) and does not count as a step; a policy that
exposes ``last_reason: str`` (the built-in one and the HTTP client do) has it appended to the
message, so the dispatcher learns why (``the target passage is closed``). Any exception from the
backend, the policy, the monitor or the ``on_step`` callback ends the snippet ``failed`` with its
message (a :class:`~haltnav_agent.errors.BackendError` also sets
:attr:`SnippetResult.backend_error` to the backend it names); the executor never raises except
for :class:`KeyboardInterrupt` and other ``BaseException`` signals, which it re-raises.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from haltnav_agent.errors import BackendError, ExecutorError, HaltnavError
from haltnav_agent.protocols import Backend, LocalPolicy, Monitor
from haltnav_agent.types import (
    Action,
    Halt,
    Observation,
    Pose,
    Snippet,
    SnippetResult,
    SnippetStatus,
    StepEvent,
    Wait,
)

__all__ = ["Executor", "arrived_at"]


def arrived_at(pose: Pose, snippet: Snippet) -> bool:
    """True when ``pose`` is within the snippet's arrive radius of its target, on its level.

    A missing level on either side matches any level (single-floor maps carry none).
    """
    t = snippet.target
    if t.level is not None and pose.level is not None and t.level != pose.level:
        return False
    return pose.distance_to(t.x, t.y) <= snippet.arrive_radius


@dataclass
class _Run:
    """Mutable bookkeeping of one snippet run (private to the executor)."""

    snippet: Snippet
    obs: Observation
    trajectory: list[Pose]
    steps: int = 0
    collisions: int = 0
    waited: int = 0


class Executor:
    """Runs snippets on a backend with a local policy and an optional monitor.

    Args:
        backend: The robot or simulator.
        policy: The local policy that chooses actions.
        monitor: Called after every backend step; a :class:`Halt` ends the snippet ``halted``.
        on_step: Receives a :class:`StepEvent` after every backend step.
        cancel: Set it (from any thread) to stop the running snippet at the next step.
        stop_on_arrival: End the snippet ``arrived`` as soon as the robot is within the arrive
            radius, without waiting for the policy's STOP. On by default because snippets chain
            door to door and remote VLN models do not always STOP where the planner wants;
            :attr:`SnippetResult.stop_called` still tells whether the policy stopped itself.
    """

    def __init__(
        self,
        backend: Backend,
        policy: LocalPolicy,
        *,
        monitor: Monitor | None = None,
        on_step: Callable[[StepEvent], None] | None = None,
        cancel: threading.Event | None = None,
        stop_on_arrival: bool = True,
    ) -> None:
        self.backend = backend
        self.policy = policy
        self.monitor = monitor
        self.on_step = on_step
        self.cancel = cancel
        self.stop_on_arrival = stop_on_arrival
        self._last_obs: Observation | None = None

    @property
    def last_observation(self) -> Observation | None:
        """The latest observation (after :meth:`reset` or the last step), if any."""
        return self._last_obs

    def reset(self, pose: Pose) -> Observation:
        """Reset the backend to ``pose``; later :meth:`run` calls start from there.

        Raises:
            BackendError: The backend refused the pose (this is setup, not a snippet, so it raises).
        """
        self._last_obs = self.backend.reset(pose)
        return self._last_obs

    def run(
        self,
        snippet: Snippet,
        *,
        start_observation: Observation | None = None,
        max_steps: int | None = None,
    ) -> SnippetResult:
        """Execute one snippet until it ends; never raises for backend or policy failures.

        Args:
            snippet: The leg to run.
            start_observation: The current observation; defaults to the last one this executor saw.
            max_steps: Step budget overriding :attr:`Snippet.max_steps`.

        Raises:
            ExecutorError: There is no observation to start from (no reset, no previous run).
        """
        obs = start_observation if start_observation is not None else self._last_obs
        if obs is None:
            raise ExecutorError(
                "Executor.run needs a start observation: call Executor.reset(pose) first "
                "or pass start_observation"
            )
        budget = snippet.max_steps if max_steps is None else max_steps
        if budget < 0:
            raise ExecutorError(f"max_steps must be >= 0, got {budget}")
        run = _Run(snippet=snippet, obs=obs, trajectory=[obs.pose])
        try:
            return self._loop(run, budget)
        except BackendError as e:
            return self._end(run, "failed", message=e.message, backend_error=e.backend or "backend")
        except HaltnavError as e:
            return self._end(run, "failed", message=e.message)
        except Exception as e:
            # A policy, backend or callback bug must not take the navigator down with it.
            return self._end(run, "failed", message=f"{type(e).__name__}: {e}")

    # ---- the loop --------------------------------------------------------------------------

    def _loop(self, run: _Run, budget: int) -> SnippetResult:
        snippet = run.snippet
        self.policy.reset(snippet.instruction)
        if self.monitor is not None:
            self.monitor.reset(snippet)
        if self.stop_on_arrival and arrived_at(run.obs.pose, snippet):
            return self._end(run, "arrived", message="already within the arrive radius")
        allowed = set(self.backend.action_space.allowed)
        while True:
            if self._cancelled():
                return self._end(run, "stopped", message="cancelled")
            if run.steps >= budget:
                return self._end(run, "budget_exhausted", message=f"no arrival in {budget} steps")
            try:
                proposed = self.policy.act(run.obs, snippet)
            except BackendError as e:
                name = getattr(self.policy, "name", None) or type(self.policy).__name__
                e.backend = e.backend or f"policy {name}"
                raise
            actions = self._validated(proposed, allowed)
            for action in actions:
                if action == Action.STOP:
                    return self._on_stop(run)
                if self._cancelled():
                    return self._end(run, "stopped", message="cancelled")
                ended = self._step(run, action, budget)
                if ended is not None:
                    return ended

    def _step(self, run: _Run, action: int, budget: int) -> SnippetResult | None:
        """One backend step, the checks after it and the monitor's waits; a result if it ended."""
        can_hold = Action.STOP in self.backend.action_space.allowed
        while True:
            ended, wait = self._one_step(run, action, budget)
            if ended is not None or wait is None or not can_hold:
                return ended
            run.waited += 1
            if self._cancelled():
                return self._end(run, "stopped", message="cancelled")
            action = Action.STOP  # stand still and look again

    def _one_step(
        self, run: _Run, action: int, budget: int
    ) -> tuple[SnippetResult | None, Wait | None]:
        try:
            obs = self.backend.step(action)
        except BackendError as e:
            e.backend = e.backend or type(self.backend).__name__
            raise
        run.obs = obs
        self._last_obs = obs
        run.steps += 1
        run.collisions += int(obs.collided)
        run.trajectory.append(obs.pose)
        if self.on_step is not None:
            self.on_step(
                StepEvent(
                    step=run.steps,
                    action=action,
                    pose=obs.pose,
                    collided=obs.collided,
                    snippet_index=run.snippet.index,
                )
            )
        # The monitor hook: the only call site, once per backend step.
        wait: Wait | None = None
        if self.monitor is not None:
            decision = self.monitor.check(obs, run.snippet)
            if isinstance(decision, Halt):
                return self._end(run, "halted", halt=decision, message=decision.reason), None
            if isinstance(decision, Wait):
                wait = decision
        if self.stop_on_arrival and arrived_at(obs.pose, run.snippet):
            return self._end(run, "arrived", message="reached the target"), None
        if run.steps >= budget:
            msg = f"no arrival in {budget} steps"
            return self._end(run, "budget_exhausted", message=msg), None
        return None, wait

    def _on_stop(self, run: _Run) -> SnippetResult:
        if arrived_at(run.obs.pose, run.snippet):
            return self._end(
                run, "arrived", stop_called=True, message="policy stopped at the target"
            )
        t = run.snippet.target
        d = run.obs.pose.distance_to(t.x, t.y)
        why = getattr(self.policy, "last_reason", "")
        return self._end(
            run,
            "stopped",
            stop_called=True,
            message=f"policy stopped {d:.2f} m from the target "
            f"(arrive radius {run.snippet.arrive_radius:.2f} m)" + (f": {why}" if why else ""),
        )

    def _validated(self, actions: Sequence[int], allowed: set[int]) -> list[int]:
        out: list[int] = []
        for a in actions:
            # bool is an int subclass; a JSON true must not pass as FORWARD.
            if isinstance(a, bool | np.bool_) or not isinstance(a, int | np.integer):
                raise ExecutorError(f"policy returned a non-integer action {a!r}")
            code = int(a)
            if code not in allowed:
                raise ExecutorError(
                    f"policy returned action {code}, which the backend does not accept "
                    f"(allowed: {sorted(allowed)})"
                )
            out.append(code)
        if not out:
            raise ExecutorError("policy returned no action")
        return out

    def _cancelled(self) -> bool:
        return self.cancel is not None and self.cancel.is_set()

    def _end(
        self,
        run: _Run,
        status: SnippetStatus,
        *,
        halt: Halt | None = None,
        message: str = "",
        stop_called: bool = False,
        backend_error: str | None = None,
    ) -> SnippetResult:
        return SnippetResult(
            status=status,
            snippet=run.snippet,
            steps=run.steps,
            collisions=run.collisions,
            trajectory=tuple(run.trajectory),
            final_pose=run.obs.pose,
            halt=halt,
            message=message,
            stop_called=stop_called,
            backend_error=backend_error,
            waited=run.waited,
        )
