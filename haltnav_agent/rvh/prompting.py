"""The traversability question asked of vision-language scorers (local and HTTP)."""

from __future__ import annotations

import math
import string
from pathlib import Path

from haltnav_agent.errors import UserError
from haltnav_agent.resources import prompt_path
from haltnav_agent.rvh.geometry import passage_view
from haltnav_agent.types import Pose, Snippet

__all__ = ["DEFAULT_PROMPT", "load_prompt", "render_question"]

DEFAULT_PROMPT = "vlm_traversability.txt"


def load_prompt(prompt_file: str | Path = DEFAULT_PROMPT) -> string.Template:
    """Read a question template: a bundled prompt's name or a path; ``#`` lines are dropped.

    Raises:
        UserError: The file does not exist or uses an unknown placeholder.
    """
    p = Path(prompt_file)
    path = p if p.is_file() else prompt_path(str(prompt_file))
    text = "\n".join(
        line for line in path.read_text(encoding="utf-8").splitlines() if not line.startswith("#")
    ).strip()
    tpl = string.Template(text)
    unknown = set(tpl.get_identifiers()) - {"instruction", "passage", "distance", "direction"}
    if unknown or not tpl.is_valid():
        raise UserError(
            f"prompt {path}: unknown or malformed placeholders {sorted(unknown)}; use $instruction,"
            " $passage, $distance, $direction"
        )
    return tpl


def _direction(bearing_rad: float) -> str:
    deg = math.degrees(bearing_rad)
    if abs(deg) <= 8:
        return "straight ahead"
    side = "left" if deg > 0 else "right"
    if abs(deg) <= 25:
        return f"slightly to the {side}"
    if abs(deg) <= 90:
        return f"to the {side}"
    return "behind the robot"


def render_question(tpl: string.Template, snippet: Snippet, pose: Pose) -> str:
    """Fill the template for this snippet and pose."""
    view = passage_view(snippet, pose)
    return tpl.substitute(
        instruction=snippet.instruction,
        passage=snippet.target_passage or ("to the goal" if view.kind == "target" else "ahead"),
        distance=f"{view.distance_m:.1f}",
        direction=_direction(view.bearing),
    )
