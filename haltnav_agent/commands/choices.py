"""Click choices built from the part registry (so plugins show up as choices on their own)."""

from __future__ import annotations

from typing import Any

import click

from haltnav_agent.registry import Registry, is_target

__all__ = ["RegistryChoice"]


class RegistryChoice(click.Choice[str]):
    """The names of one registry, read when the option is used (not when the CLI is imported).

    Besides the names, a ``package.module:attr`` target is accepted, and with ``urls`` an
    ``http://`` / ``https://`` URL (a policy server).

    Args:
        registry: The registry whose names are the choices.
        urls: Also accept URLs.
    """

    def __init__(self, registry: Registry, *, urls: bool = False) -> None:
        self.registry = registry
        self.urls = urls
        self.case_sensitive = True

    @property
    def choices(self) -> tuple[str, ...]:  # type: ignore[override]
        """The registry's names now (entry points included)."""
        return self.registry.names()

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> str:
        """A registered name, a ``module:attr`` target or (with ``urls``) a URL."""
        text = str(value)
        if is_target(text) or (self.urls and text.startswith(("http://", "https://"))):
            return text
        converted: str = super().convert(value, param, ctx)
        return converted
