"""The one exception tree of haltnav_agent.

Failures derive from :class:`HaltnavError`; every class keeps its text in ``.message`` and the
constructors have no side effects. :class:`ToolRetry` is a signal rather than a failure: it is
fed back to the LLM so that it can correct a call. A halted snippet, a spent budget and a
cancelled episode are outcomes, not errors: they come back as the ``status`` of a
``SnippetResult`` or an ``Episode``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "AmbiguousArea",
    "BackendError",
    "BadRequest",
    "BeliefFileError",
    "BeliefStoreError",
    "DependencyMissing",
    "ExecutorError",
    "HaltnavError",
    "LLMError",
    "MapError",
    "NoRoute",
    "OutputError",
    "PlanningError",
    "ToolRetry",
    "UnknownArea",
    "UnknownPassage",
    "UserError",
]


class HaltnavError(Exception):
    """Base of every error raised by haltnav_agent."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class UserError(HaltnavError):
    """A usage mistake: a bad argument, option or file given by the caller."""


class BadRequest(UserError):
    """A request to a server this library runs is invalid (answered 4xx, never 500).

    Attributes:
        field: The request field at fault (``camera.hfov_deg``), or ``""`` for the whole body.
        status: The HTTP status to answer: 400, or 413 for a body or image over a size limit.
    """

    def __init__(self, message: str, *, field: str = "", status: int = 400) -> None:
        super().__init__(message)
        self.field = field
        self.status = status


class BeliefFileError(UserError):
    """A saved belief file cannot be read, is not a belief for this map, or cannot be written.

    Raised by ``NavSession.load_belief`` for every bad file (unreadable, not UTF-8, not strict
    JSON, nested too deep, a NaN or infinite time, from another map, naming an unknown passage)
    and by ``save_belief``; the session's belief is unchanged either way.

    Attributes:
        path: The belief file.
    """

    def __init__(self, message: str, *, path: str) -> None:
        super().__init__(message)
        self.path = path


class BeliefStoreError(UserError):
    """A shared belief store cannot be opened, read or written.

    Attributes:
        store: The store as given (``sqlite:PATH`` or a ``postgresql://`` URL, password hidden).
    """

    def __init__(self, message: str, *, store: str) -> None:
        super().__init__(message)
        self.store = store


class DependencyMissing(HaltnavError):
    """An optional dependency is not installed; the message names the extra to install.

    ``install`` replaces the suggested command for packages no extra provides (model wheels).
    """

    def __init__(self, package: str, extra: str, feature: str, *, install: str = "") -> None:
        command = install or f"pip install 'haltnav-agent[{extra}]'"
        super().__init__(f"{feature} needs the '{package}' package. Install it with: {command}")
        self.package = package
        self.extra = extra


class MapError(HaltnavError):
    """A map cannot be read or does not contain what was asked for.

    Attributes:
        element_id: The OSM element the problem concerns, if any.
        line: The 1-based source line of that element, if known.
        path: The file the map came from, if any.
    """

    def __init__(
        self,
        message: str,
        *,
        element_id: str | None = None,
        line: int | None = None,
        path: str | None = None,
    ) -> None:
        where = []
        if path:
            where.append(str(path))
        if line is not None:
            where.append(f"line {line}")
        if element_id is not None:
            where.append(f"element {element_id}")
        full = f"{': '.join([', '.join(where), message]) if where else message}"
        super().__init__(full)
        self.element_id = element_id
        self.line = line
        self.path = path


class UnknownArea(MapError):
    """No area matches the given id, name or position."""


class AmbiguousArea(MapError):
    """Several areas match a name; the caller must say which (by id or level)."""

    def __init__(self, message: str, *, candidates: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.candidates = candidates


class UnknownPassage(MapError):
    """No passage has the given id."""


class PlanningError(HaltnavError):
    """The planner could not answer a query."""


class NoRoute(PlanningError):
    """No route exists between start and goal over the current belief.

    Attributes:
        start: What the route started from (area id or pose text).
        goal: What the route was asked to reach.
        blocked: Passage ids currently closed in the belief.
        reachable_areas: How many areas can still be reached from the start.
    """

    def __init__(
        self,
        message: str,
        *,
        start: str = "",
        goal: str = "",
        blocked: tuple[str, ...] = (),
        reachable_areas: int = 0,
    ) -> None:
        super().__init__(message)
        self.start = start
        self.goal = goal
        self.blocked = blocked
        self.reachable_areas = reachable_areas


class OutputError(HaltnavError):
    """A result could not be written (a file, a folder, a full disk).

    Attributes:
        path: The file or folder that could not be written.
        reason: Why, in the operating system's words where it gave any.
        errno: The OS error number, if the OS reported one.
    """

    def __init__(
        self, path: str | Path, reason: str, *, errno: int | None = None, hint: str = ""
    ) -> None:
        super().__init__(f"cannot write {path}: {reason}" + (f"; {hint}" if hint else ""))
        self.path = str(path)
        self.reason = reason
        self.errno = errno


class BackendError(HaltnavError):
    """A robot or simulator backend, or a remote policy server, failed.

    Attributes:
        backend: Which backend failed (a server's URL, a robot's name), if the raiser knows.
    """

    def __init__(self, message: str, *, backend: str = "") -> None:
        super().__init__(message)
        self.backend = backend


class ExecutorError(HaltnavError):
    """The executor was used wrongly (for example stepped before a reset)."""


class LLMError(HaltnavError):
    """An LLM backend failed to answer (connection, protocol, model load)."""


class ToolRetry(HaltnavError):
    """Signal: a tool call was malformed; the message goes back to the model for a retry."""
