"""Finds the bundled maps and prompts, inside an installed wheel or a source checkout."""

from __future__ import annotations

import importlib.util
import tomllib
from functools import lru_cache
from importlib import resources as _pkg_files
from pathlib import Path
from string import Template
from typing import Any

from haltnav_agent.errors import UserError

__all__ = [
    "bundled_map",
    "bundled_maps",
    "grounding_maps",
    "load_template",
    "maps_dir",
    "prompt_path",
    "prompts_dir",
    "render_template",
]

_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def _package_dir(package: str, fallback: str) -> Path:
    # In a wheel the folders are data-only packages (no __init__.py); in a source checkout or an
    # editable install they are the top-level folders beside the package.
    try:
        spec = importlib.util.find_spec(package)
    except ModuleNotFoundError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        for loc in spec.submodule_search_locations:
            if Path(loc).is_dir():
                return Path(loc)
    return _SOURCE_ROOT / fallback


def maps_dir() -> Path:
    """The folder of bundled osmAG maps."""
    return _package_dir("haltnav_agent.maps", "maps")


def prompts_dir() -> Path:
    """The folder of prompt templates."""
    return _package_dir("haltnav_agent.prompts", "prompts")


def bundled_maps() -> list[Path]:
    """Every bundled map, sorted by name."""
    return sorted(maps_dir().glob("*.osm"))


GROUNDING_MAPS = "grounding"
"""The maps/ subfolder of descriptive maps (no object tags) for the grounding goal set."""


def grounding_maps() -> list[Path]:
    """The descriptive maps of the grounding goal set, sorted by name."""
    return sorted((maps_dir() / GROUNDING_MAPS).glob("*.osm"))


def bundled_map(name_or_path: str | Path) -> Path:
    """Resolve a map argument: an existing file, or the stem of a bundled map.

    Raises:
        UserError: Neither a file nor a bundled map of that name exists.
    """
    p = Path(name_or_path)
    if p.is_file():
        return p
    file = p.name if p.suffix == ".osm" else f"{p.name}.osm"
    # The descriptive maps of the grounding goal set are found by stem too.
    for cand in (maps_dir() / file, maps_dir() / GROUNDING_MAPS / file):
        if cand.is_file():
            return cand
    names = ", ".join(m.stem for m in bundled_maps()) or "none"
    raise UserError(f"map {str(name_or_path)!r} is neither a file nor a bundled map ({names})")


def prompt_path(name: str) -> Path:
    """The path of a prompt template by file name.

    Raises:
        UserError: There is no such template.
    """
    p = prompts_dir() / name
    if not p.is_file():
        raise UserError(f"no prompt template {name!r} in {prompts_dir()}")
    return p


@lru_cache(maxsize=32)
def _read(path: str) -> str:
    return Path(path).read_text(encoding="utf-8")


def load_template(name: str, directory: Path | None = None) -> str:
    """The text of a prompt template, from ``directory`` or the bundled prompts.

    Templates are cached by path for the life of the process.

    Raises:
        UserError: There is no such template.
    """
    path = directory / name if directory is not None else prompt_path(name)
    if not path.is_file():
        raise UserError(f"no prompt template {name!r} in {path.parent}")
    return _read(str(path))


def render_template(template: str, name: str = "template", **values: object) -> str:
    """Fill ``$placeholders`` (``string.Template``, so JSON and braces need no escaping).

    Raises:
        UserError: A placeholder has no value; the message names it.
    """
    try:
        return Template(template).substitute({k: str(v) for k, v in values.items()})
    except KeyError as exc:
        raise UserError(f"prompt {name} needs a value for ${exc.args[0]}") from None


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """A user's TOML data file, parsed.

    Args:
        path: The file.
        what: What the file holds, for the message ("prior", "kinds").

    Raises:
        UserError: The file cannot be read or is not TOML (the message names it).
    """
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"cannot read {what} file {p}: {exc}") from exc


def packaged_toml(package: str, name: str) -> dict[str, Any]:
    """A TOML data file shipped inside ``package``."""
    return tomllib.loads(_pkg_files.files(package).joinpath(name).read_text("utf-8"))
