"""What ``--record DIR`` and ``--view rerun[:FILE.rrd]`` attach to a navigator.

:class:`Recording` is the observer the commands hand to ``run_episode`` (or call on a chat's
navigator): it checks the options and the optional packages before anything runs, subscribes an
:class:`~haltnav_agent.record.tap.EpisodeTap` with the asked sinks, and after the session says
which files were written and why others were not.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from haltnav_agent.errors import UserError
from haltnav_agent.outputs import WriteOutcome
from haltnav_agent.record.tap import EpisodeTap, SinkFactory, combine_outcomes

if TYPE_CHECKING:
    from haltnav_agent.agent.navigator import Navigator
    from haltnav_agent.record.rerun_view import RerunView

__all__ = ["Recording", "ViewSpec", "parse_view", "record_episode"]


@dataclass(frozen=True)
class ViewSpec:
    """A parsed ``--view``: ``rerun`` (spawn a viewer) or ``rerun:FILE.rrd`` (save a file).

    Attributes:
        kind: The viewer; only ``rerun``.
        file: The ``.rrd`` file to save, or None to stream to a viewer.
    """

    kind: str
    file: Path | None = None


def parse_view(text: str) -> ViewSpec:
    """Read a ``--view`` value.

    Raises:
        UserError: Not ``rerun`` or ``rerun:FILE.rrd``.
    """
    kind, _, rest = text.partition(":")
    if kind != "rerun":
        raise UserError(f"--view {text!r}: give 'rerun' (a viewer) or 'rerun:FILE.rrd' (a file)")
    if not rest:
        return ViewSpec("rerun")
    if not rest.endswith(".rrd"):
        raise UserError(f"--view {text!r}: the file must end in .rrd, e.g. rerun:episode.rrd")
    return ViewSpec("rerun", Path(rest))


class Recording:
    """The recorder and viewer of a command's episodes.

    Args:
        record_dir: Write one ROS 2 ``.mcap`` per episode here (None: no recording).
        view: A ``--view`` value (None: no viewer).
        name: File stem of each episode; ``{n}`` is its number.

    Raises:
        UserError: A bad ``--view``.
        DependencyMissing: The ``record`` or ``view`` extra is not installed.
    """

    def __init__(
        self,
        record_dir: str | Path | None = None,
        view: str | None = None,
        *,
        name: str = "episode-{n:04d}",
    ) -> None:
        self.factories: list[SinkFactory] = []
        self.view: RerunView | None = None
        self.name = name
        self.taps: list[EpisodeTap] = []
        spec = None if view is None else parse_view(view)  # a typo fails before any import
        if record_dir is not None:
            from haltnav_agent.record.mcap_writer import mcap_sinks

            self.factories.append(mcap_sinks(record_dir))
        if spec is not None:
            from haltnav_agent.record.rerun_view import RerunView

            self.view = RerunView(spec.file)
            self.factories.append(self.view.sink)

    @property
    def active(self) -> bool:
        """Whether anything is recorded or viewed."""
        return bool(self.factories)

    def __call__(self, navigator: Navigator) -> EpisodeTap | None:
        """Subscribe to ``navigator``'s episodes (nothing when nothing was asked)."""
        if not self.factories:
            return None
        tap = EpisodeTap(navigator, self.factories, name=self.name)
        self.taps.append(tap)
        return tap

    def close(self) -> WriteOutcome:
        """Close the viewer's stream; the files written and why others were not."""
        outcomes = [t.outcome for t in self.taps]
        if self.view is not None:
            outcomes.append(self.view.close())
        return combine_outcomes(*outcomes)


def record_episode(record_dir: str, navigator: Navigator, key: str) -> EpisodeTap:
    """Record one benchmark episode as ``record_dir/<key>.mcap`` (``/`` in keys become ``_``).

    Module-level, so that ``functools.partial(record_episode, DIR)`` pickles into the
    benchmark's worker processes.
    """
    from haltnav_agent.record.mcap_writer import mcap_sinks

    stem = re.sub(r"[^A-Za-z0-9._=-]+", "_", key).strip("_") or "episode"
    # Braces would be read as a format field of the episode number.
    return EpisodeTap(
        navigator, [mcap_sinks(record_dir)], name=stem.replace("{", "").replace("}", "")
    )
