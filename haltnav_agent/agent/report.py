"""A live, readable account of an episode for terminals: one line per meaningful event."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from haltnav_agent.agent.events import (
    EpisodeFinished,
    Event,
    GoalSet,
    HaltRaised,
    MapUpdated,
    Replanned,
    RoomSearched,
    SnippetDispatched,
    SnippetEnded,
    StepTaken,
)
from haltnav_agent.osmag.model import OsmAGMap

__all__ = ["LiveReporter"]


@dataclass
class LiveReporter:
    """Subscribes to an episode's events and writes status lines through ``echo``.

    Attributes:
        map: For area names.
        echo: Where lines go (``click.echo`` in the CLI).
        progress_every: Print a progress line every this many steps (0 for none).
    """

    map: OsmAGMap
    echo: Callable[[str], None] = print
    progress_every: int = 0
    _steps: int = field(default=0, init=False)

    def _name(self, area_id: str | None) -> str:
        if area_id is None:
            return "?"
        a = self.map.areas.get(area_id)
        return a.label if a else area_id

    def __call__(self, event: Event) -> None:
        """Handle one event."""
        if isinstance(event, StepTaken):
            self._steps += 1
            if self.progress_every and self._steps % self.progress_every == 0:
                x, y, lvl, _ = event.pose
                self.echo(f"    ... step {self._steps} at ({x:.1f}, {y:.1f}) L{lvl}")
        elif isinstance(event, SnippetDispatched):
            via = f" via passage {event.target_passage}" if event.target_passage else ""
            self.echo(
                f"[snippet {event.index}] {self._name(event.from_area)} -> "
                f"{self._name(event.to_area)}{via}: {event.instruction}"
            )
        elif isinstance(event, SnippetEnded):
            self.echo(
                f"  {event.status} after {event.steps} steps, now in {self._name(event.area)}"
            )
        elif isinstance(event, HaltRaised):
            self.echo(f"  HALT ({event.halt_kind}) at passage {event.passage}: {event.reason}")
        elif isinstance(event, MapUpdated):
            self.echo(f"  map updated: {event.change} {event.target} ({event.reason})")
        elif isinstance(event, Replanned):
            if event.status == "ok":
                route = " -> ".join(self._name(a) for a in event.areas)
                self.echo(f"  new route ({event.cost_m:.1f} m): {route}")
            else:
                self.echo("  no route left to the goal")
        elif isinstance(event, RoomSearched):
            self.echo(f"  {event.describe()}")
        elif isinstance(event, GoalSet):
            self.echo(event.describe())
        elif isinstance(event, EpisodeFinished):
            mark = "SUCCESS" if event.success else event.status.upper()
            self.echo(f"[{mark}] {event.message}")
