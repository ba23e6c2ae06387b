"""Prompt templates from the top-level ``prompts/`` folder, and the text they render.

Templates use ``$name`` placeholders (``string.Template``), so JSON and braces in them need no
escaping. Missing placeholders are an error, never silently left in a prompt.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from string import Template

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.classify import is_door
from haltnav_agent.osmag.model import OsmAGMap, Passage
from haltnav_agent.osmag.text import area_kind
from haltnav_agent.resources import prompt_path

__all__ = ["PromptSet", "load_template", "phrase_snippet", "snippet_templates"]


@lru_cache(maxsize=32)
def _read(path: str) -> str:
    return Path(path).read_text(encoding="utf-8")


def load_template(name: str, directory: Path | None = None) -> str:
    """The text of a template, from ``directory`` or the bundled prompts."""
    path = directory / name if directory is not None else prompt_path(name)
    if not path.is_file():
        raise UserError(f"no prompt template {name!r} in {path.parent}")
    return _read(str(path))


def render(template: str, name: str = "template", **values: object) -> str:
    """Fill ``$placeholders``; raises UserError naming a missing one."""
    try:
        return Template(template).substitute({k: str(v) for k, v in values.items()})
    except KeyError as exc:
        raise UserError(f"prompt {name} needs a value for ${exc.args[0]}") from None


def snippet_templates(directory: Path | None = None) -> dict[str, str]:
    """The snippet phrasing templates by case (``door``, ``opening``, ...)."""
    out: dict[str, str] = {}
    for line in load_template("snippet.txt", directory).splitlines():
        line = line.strip()
        if not line or line.startswith("#") or "=" not in line:
            continue
        key, _, value = line.partition("=")
        out[key.strip()] = value.strip()
    return out


def _name(m: OsmAGMap, area_id: str) -> str:
    a = m.areas[area_id]
    return (a.name or area_kind(a)).replace("_", " ")


def phrase_snippet(
    m: OsmAGMap,
    from_area: str,
    passage: Passage | None,
    *,
    to_area: str | None = None,
    target: str | None = None,
    directory: Path | None = None,
) -> str:
    """The instruction for one snippet, from the phrasing templates.

    Args:
        m: The map.
        from_area: Where the snippet starts.
        passage: The passage it crosses, or None for the last leg to a goal.
        to_area: The goal area of a last leg.
        target: The object a last leg goes to, if any.
        directory: Another prompts folder (for prompt experiments).
    """
    t = snippet_templates(directory)
    if passage is None:
        dest = to_area or from_area
        case = "to_object" if target else "to_area"
        return render(t[case], case, **{"from": _name(m, from_area), "to": _name(m, dest),
                                         "target": target or ""})  # fmt: skip
    other = passage.other(from_area)
    kind = area_kind(m.areas[other])
    if kind in ("stairs", "elevator"):
        case = kind
    elif not is_door(passage):
        case = "opening"
    else:
        case = "door"
    return render(t[case], case, **{"from": _name(m, from_area), "to": _name(m, other),
                                     "target": target or ""})  # fmt: skip


class PromptSet:
    """The dispatcher's prompts, loaded once from a folder (the bundled one by default)."""

    def __init__(self, directory: Path | None = None) -> None:
        self.directory = directory
        self.system = load_template("system.md", directory)
        self.task = load_template("task.md", directory)

    def task_message(
        self, *, goal: str, robot_area: str, pose: str, subgraph: str, history: str
    ) -> str:
        """The user turn that states the goal, the neighbourhood and the history H_i."""
        return render(
            self.task, "task.md", goal=goal, robot_area=robot_area, pose=pose,
            subgraph=subgraph, history=history,
        )  # fmt: skip
