"""One registry of named parts: LLM backends, scorers, monitors, policies, renderers, ...

Every part is a name bound to a ``"package.module:attr[.attr]"`` target (a class or a factory)
that is imported only when the part is built, so registering or listing parts costs no heavy
import (torch, transformers, pybullet). Three sources, looked up in this order:

1. the built-in parts in the tables below (one line per part);
2. parts registered at run time with :meth:`Registry.register`;
3. Python entry points of installed distributions, one group per kind (``haltnav_agent.llms``,
   ``haltnav_agent.scorers``, ``haltnav_agent.policies`` ...; see :data:`REGISTRIES`). A third
   party adds a scorer without forking by declaring, in its ``pyproject.toml``::

       [project.entry-points."haltnav_agent.scorers"]
       my_scorer = "my_pkg.scorer:MyScorer"

A name that is taken wins over a later source (a plugin cannot shadow a built-in part).
Wherever a name is accepted, a ``module:attr`` target is accepted too.
"""

from __future__ import annotations

import importlib
import inspect
import json
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib.metadata import entry_points
from typing import Any, Literal

from haltnav_agent.errors import UserError

__all__ = [
    "BACKENDS",
    "DETECTORS",
    "INPAINTERS",
    "LLMS",
    "MONITORS",
    "OBJECT_DETECTORS",
    "POLICIES",
    "REGISTRIES",
    "RENDERERS",
    "SCORERS",
    "Part",
    "Registry",
    "is_target",
    "load_target",
    "parse_options",
]

Origin = Literal["builtin", "registered", "entry_point"]


@dataclass(frozen=True)
class Part:
    """One named part.

    Attributes:
        kind: What it is (``llm``, ``scorer`` ...).
        name: Its name.
        target: ``module:attr`` of the class or factory that builds it.
        origin: ``builtin``, ``registered`` (at run time) or ``entry_point``.
        distribution: The distribution that declared an entry point, if any.
    """

    kind: str
    name: str
    target: str
    origin: Origin
    distribution: str | None = None


def is_target(text: str) -> bool:
    """True for ``package.module:attr`` (not a URL, not a plain name)."""
    module, sep, attr = text.partition(":")
    return bool(sep) and bool(module) and bool(attr) and "/" not in text


def load_target(target: str) -> Any:
    """Import ``package.module:attr[.attr]`` and return the attribute.

    Raises:
        UserError: The string is malformed, or the module or attribute does not exist.
    """
    module_name, sep, attr_path = target.partition(":")
    if not sep or not module_name or not attr_path:
        raise UserError(f"entry point {target!r} must look like 'package.module:attr'")
    try:
        obj: Any = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise UserError(f"cannot import {module_name!r} for {target!r}: {exc}") from exc
    for attr in attr_path.split("."):
        if not hasattr(obj, attr):
            raise UserError(f"{target!r}: {module_name} has no attribute {attr_path!r}")
        obj = getattr(obj, attr)
    return obj


def parse_options(pairs: Iterable[str], *, what: str = "option") -> dict[str, Any]:
    """``KEY=VALUE`` strings as keyword arguments for a part's factory.

    Values that read as JSON (numbers, ``true``/``false``/``null``, quoted strings, lists) are
    taken as such; anything else is the string itself (a path, a name).

    Raises:
        UserError: A pair without ``=`` or with an empty key.
    """
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise UserError(f"{what} {pair!r} must look like KEY=VALUE (e.g. weights=head.pt)")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


@lru_cache(maxsize=64)
def _entry_points(group: str, path: tuple[str, ...]) -> tuple[tuple[str, str, str | None], ...]:
    # Keyed on sys.path as well: a folder added to the path (a plugin) shows up at once.
    del path
    found = []
    for ep in entry_points(group=group):
        dist = getattr(ep, "dist", None)
        found.append((ep.name, ep.value, getattr(dist, "name", None)))
    return tuple(found)


class Registry(Mapping[str, str]):
    """Names of one kind of part, each bound to a lazily imported ``module:attr`` target.

    A mapping of name to target string, over built-in, registered and entry-point parts.

    Args:
        kind: What the parts are, for messages (``scorer``, ``LLM backend`` ...).
        group: The entry-point group third parties declare parts in.
        builtin: Built-in names and targets, in the order they are listed.
        requires: Methods a built part must have (checked after building).
    """

    def __init__(
        self,
        kind: str,
        group: str,
        builtin: Mapping[str, str],
        *,
        requires: tuple[str, ...] = (),
    ) -> None:
        self.kind = kind
        self.group = group
        self.requires = requires
        self._builtin = dict(builtin)
        self._registered: dict[str, str] = {}

    # ---- the mapping -------------------------------------------------------------------------

    def _parts(self) -> dict[str, Part]:
        parts = {n: Part(self.kind, n, t, "builtin") for n, t in self._builtin.items()}
        for n, t in self._registered.items():
            parts.setdefault(n, Part(self.kind, n, t, "registered"))
        for n, t, dist in _entry_points(self.group, tuple(sys.path)):
            parts.setdefault(n, Part(self.kind, n, t, "entry_point", dist))
        return parts

    def __getitem__(self, name: str) -> str:
        return self._parts()[name].target

    def __iter__(self) -> Iterator[str]:
        return iter(self._parts())

    def __len__(self) -> int:
        return len(self._parts())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self._parts()

    def names(self) -> tuple[str, ...]:
        """Every name: built-in ones first (in their order), then registered, then plugins."""
        return tuple(self._parts())

    def part(self, name: str) -> Part:
        """The part called ``name``, or a ``module:attr`` target as an unnamed part.

        Raises:
            UserError: Unknown name (the message lists the known ones).
        """
        parts = self._parts()
        if name in parts:
            return parts[name]
        if is_target(name):
            return Part(self.kind, name, name, "registered")
        raise UserError(
            f"unknown {self.kind} {name!r}; choose one of {', '.join(parts)} "
            f"(or a package.module:attr of your own)"
        )

    # ---- registering -------------------------------------------------------------------------

    def register(self, name: str, target: str, *, replace: bool = False) -> None:
        """Add a part at run time (nothing is imported until it is built).

        Raises:
            UserError: ``target`` is not ``module:attr``, or ``name`` is taken and not
                ``replace``.
        """
        if not is_target(target):
            raise UserError(f"{self.kind} {name!r}: target {target!r} must be 'module:attr'")
        if not replace and name in self._parts():
            raise UserError(f"{self.kind} {name!r} is already registered ({self[name]})")
        if name in self._builtin and replace:
            raise UserError(f"{self.kind} {name!r} is built in and cannot be replaced")
        self._registered[name] = target

    def unregister(self, name: str) -> None:
        """Remove a part registered at run time (built-in and plugin parts stay)."""
        self._registered.pop(name, None)

    # ---- building ----------------------------------------------------------------------------

    def load(self, name: str) -> Any:
        """Import and return the class or factory of ``name`` (a name or a ``module:attr``)."""
        return load_target(self.part(name).target)

    def build(self, name: str, /, *args: Any, optional: Mapping[str, Any] | None = None,
              **kwargs: Any) -> Any:  # fmt: skip
        """Build the part ``name`` with these arguments.

        Args:
            name: A registered name or a ``module:attr`` target.
            *args: Positional arguments of the factory.
            optional: Keyword arguments passed only to a factory that names them as parameters
                (``map`` for an LLM backend, ``seed`` for a policy), so parts that do not
                need them need not accept them.
            **kwargs: Keyword arguments of the factory.

        Raises:
            UserError: Unknown name, bad target, arguments the factory does not take, or a
                result without the methods this kind of part must have.
        """
        part = self.part(name)
        factory = load_target(part.target)
        if not callable(factory):
            raise UserError(f"{self.kind} {name!r}: {part.target} is not callable")
        accepted = _named_parameters(factory)
        call_kwargs = dict(kwargs)
        for key, value in (optional or {}).items():
            if accepted is not None and key in accepted:
                call_kwargs.setdefault(key, value)
        if accepted is not None:
            try:
                inspect.signature(factory).bind(*args, **call_kwargs)
            except TypeError as exc:
                raise UserError(f"bad arguments for {self.kind} {name!r}: {exc}") from None
        built = factory(*args, **call_kwargs)
        missing = [m for m in self.requires if not callable(getattr(built, m, None))]
        if missing:
            raise UserError(
                f"{part.target} built {type(built).__name__}, which has no {missing[0]}()"
            )
        return built


def _named_parameters(factory: Callable[..., Any]) -> frozenset[str] | None:
    """Parameters ``factory`` names (None when its signature cannot be read)."""
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return None
    return frozenset(
        p.name for p in params if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL, p.POSITIONAL_ONLY)
    )


# One line per built-in part. Targets are strings: nothing here imports the parts.

LLMS = Registry(
    "LLM backend",
    "haltnav_agent.llms",
    {
        "route": "haltnav_agent.agent.llm.route_following:RouteFollowingLLM",
        "openai": "haltnav_agent.agent.llm.openai_chat:OpenAIChatLLM",
        "transformers": "haltnav_agent.agent.llm.transformers_llm:TransformersLLM",
        "smollm2": "haltnav_agent.agent.llm.transformers_llm:TransformersLLM.from_smollm2",
    },
    requires=("complete",),
)
"""Dispatcher LLM backends (``--llm``)."""

SCORERS = Registry(
    "scorer",
    "haltnav_agent.scorers",
    {
        "depth": "haltnav_agent.rvh.depth_scorer:DepthGeometryScorer",
        "people": "haltnav_agent.rvh.people_scorer:PeopleClutterScorer",
        "vlm": "haltnav_agent.rvh.vlm_scorer:VLMScorer",
        "openai": "haltnav_agent.rvh.http_scorer:OpenAIVisionScorer",
        "halting_head": "haltnav_agent.rvh.head_scorer:HaltingHeadScorer",
        "lora_vlm": "haltnav_agent.rvh.lora_scorer:load_adapter",
    },
    requires=("score",),
)
"""RVH traversability scorers (``--scorer``)."""

MONITORS = Registry(
    "monitor",
    "haltnav_agent.monitors",
    {
        "full": "haltnav_agent.rvh.monitor:full_monitor",
        "collision": "haltnav_agent.rvh.monitor:CollisionOnlyMonitor",
        "none": "haltnav_agent.rvh.monitor:NullMonitor",
    },
    requires=("reset", "check"),
)
"""Executor monitors (``--monitor``): the RVH presets."""

POLICIES = Registry(
    "policy",
    "haltnav_agent.policies",
    {
        "builtin": "haltnav_agent.executor.policies.builtin:BuiltinPolicy",
        "http": "haltnav_agent.executor.policies.http_client:HttpPolicy",
    },
    requires=("reset", "act"),
)
"""Local policies (``--policy``); an ``http://`` URL builds ``http`` with that URL."""

RENDERERS = Registry(
    "renderer",
    "haltnav_agent.renderers",
    {
        "numpy": "haltnav_agent.executor.sim.raycast:Raycaster",
        "pybullet": "haltnav_agent.executor.sim.pybullet_backend:PybulletRenderer",
    },
    requires=("render",),
)
"""The simulator's renderers, built as ``factory(world, camera)``."""

BACKENDS = Registry(
    "backend",
    "haltnav_agent.backends",
    {"sim": "haltnav_agent.executor.sim.simulator:Simulator"},
    requires=("reset", "step"),
)
"""Robots and simulators, built as ``factory(map, **options)``."""

INPAINTERS = Registry(
    "inpainter",
    "haltnav_agent.inpainters",
    {
        "opencv": "haltnav_agent.synth.perturb:CvCompositor",
        "diffusion": "haltnav_agent.synth.diffusion:DiffusionInpainter",
    },
    requires=("inpaint",),
)
"""Image editors of ``haltnav synth perturb`` (``--backend``)."""

DETECTORS = Registry(
    "detector",
    "haltnav_agent.detectors",
    {"hog": "haltnav_agent.rvh.people_scorer:hog_people_detector"},
    requires=("__call__",),
)
"""Object detectors: ``factory(**options)`` returns ``detect(rgb) -> detections``."""

OBJECT_DETECTORS = Registry(
    "object detector",
    "haltnav_agent.object_detectors",
    {
        "sim": "haltnav_agent.detect.sim:SimObjectDetector",
        "openai": "haltnav_agent.detect.openai:OpenAIObjectDetector",
    },
    requires=("detect",),
)
"""Object detectors for search (``--detector``): ``detect(observation, names)``."""

REGISTRIES: Mapping[str, Registry] = {
    "llms": LLMS,
    "scorers": SCORERS,
    "monitors": MONITORS,
    "policies": POLICIES,
    "renderers": RENDERERS,
    "backends": BACKENDS,
    "inpainters": INPAINTERS,
    "detectors": DETECTORS,
    "object_detectors": OBJECT_DETECTORS,
}
"""Every registry by its entry-point group suffix (group ``haltnav_agent.<key>``)."""
