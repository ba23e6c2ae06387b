"""The interfaces of haltnav_agent, and nothing else.

Each protocol has one method where one will do. Implementations live one per file, and
``haltnav_agent.testing`` checks any of them for conformance.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from haltnav_agent.messages import LLMResponse, LLMSettings, Message, ToolSpec
    from haltnav_agent.types import (
        ActionSpace,
        Decision,
        DepthImage,
        DetectionResult,
        Entry,
        Observation,
        PerturbResult,
        Pose,
        RGBImage,
        Snippet,
        StoreBatch,
        TraversabilityScore,
    )

__all__ = [
    "Backend",
    "BeliefStore",
    "Inpainter",
    "LLMBackend",
    "LocalPolicy",
    "Monitor",
    "ObjectDetector",
    "Scorer",
]


@runtime_checkable
class Backend(Protocol):
    """A robot or simulator that takes discrete actions and returns observations."""

    @property
    def action_space(self) -> ActionSpace:
        """The action codes and step sizes this backend accepts."""
        ...

    def reset(self, pose: Pose) -> Observation:
        """Place the robot at ``pose`` (a simulator teleports; a robot checks it is there)."""
        ...

    def step(self, action: int) -> Observation:
        """Execute one action and return the new observation."""
        ...


@runtime_checkable
class LocalPolicy(Protocol):
    """A local navigation policy (a VLN model or a controller) that knows no global map."""

    def reset(self, instruction: str) -> None:
        """Start a new snippet with this instruction."""
        ...

    def act(self, observation: Observation, snippet: Snippet) -> Sequence[int]:
        """The next action(s); chunked policies may return several."""
        ...


@runtime_checkable
class Monitor(Protocol):
    """Called by the executor on every step; may halt the running snippet."""

    def reset(self, snippet: Snippet) -> None:
        """Forget the previous snippet's history."""
        ...

    def check(self, observation: Observation, snippet: Snippet) -> Decision:
        """Continue, Wait (hold still and look again) or Halt."""
        ...


@runtime_checkable
class Scorer(Protocol):
    """Judges whether the way to the snippet's target passage is traversable."""

    name: str

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """A score in [0, 1] (1 = free) with a short explanation."""
        ...


@runtime_checkable
class Inpainter(Protocol):
    """Edits a traversable image (and its depth) into an obstructed one, for training data."""

    name: str

    def inpaint(
        self,
        rgb: RGBImage,
        depth: DepthImage | None,
        mask: npt.NDArray[np.bool_] | None,
    ) -> PerturbResult:
        """Put an obstacle on the floor ahead (inside ``mask`` when given)."""
        ...


@runtime_checkable
class LLMBackend(Protocol):
    """A chat model that can call tools."""

    def complete(
        self, messages: Sequence[Message], tools: Sequence[ToolSpec], settings: LLMSettings
    ) -> LLMResponse:
        """One model turn."""
        ...


@runtime_checkable
class BeliefStore(Protocol):
    """Belief entries shared by several robots: an append-only log with a sequence number.

    Writers append; readers fold what is new into their own belief by the merge rule of
    ``haltnav_agent.planning.belief.supersedes``, so the order entries arrive in does not
    change the result.
    """

    def write(self, entries: Sequence[Entry]) -> int:
        """Append ``entries`` in one transaction; the sequence number of the last one."""
        ...

    def read(self, after: int = 0) -> StoreBatch:
        """Entries appended after sequence number ``after``, oldest first."""
        ...

    def wait(self, after: int, timeout_s: float) -> bool:
        """Block until an entry past ``after`` exists (True) or ``timeout_s`` passes (False)."""
        ...

    def close(self) -> None:
        """Release connections (the data stays)."""
        ...


@runtime_checkable
class ObjectDetector(Protocol):
    """Finds named objects in a frame: a bearing, and with depth a map position."""

    def detect(self, observation: Observation, names: Sequence[str]) -> DetectionResult:
        """The objects among ``names`` that ``observation`` shows.

        Never raises for a failure (a server down): the result then has ``status="error"``.
        """
        ...
