"""The questions asked of vision-language scorers.

The traversability question of the local and HTTP VLM scorers, and the halting question a
fine-tuned halting model is trained on (``haltnav synth``) and scored with (``lora_vlm``).
"""

from __future__ import annotations

import math
import string
from collections.abc import Sequence
from pathlib import Path

from haltnav_agent.errors import UserError
from haltnav_agent.resources import prompt_path
from haltnav_agent.rvh.geometry import passage_view
from haltnav_agent.types import Pose, Snippet

__all__ = ["ANSWERS", "DEFAULT_PROMPT", "halting_question", "load_prompt", "render_question"]

DEFAULT_PROMPT = "vlm_traversability.txt"

# The assistant's answer for each label of the halting question; it asks for exactly these.
ANSWERS: dict[str, str] = {"halt": "halt", "no_halt": "continue"}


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


def halting_question(
    *,
    route_areas: Sequence[str] = (),
    instruction: str = "",
    target_passage: str | None = None,
    from_area: str | None = None,
    to_area: str | None = None,
    distance_m: float | None = None,
    bearing_rad: float | None = None,
) -> str:
    """The halting model's user turn: plan context, then the question answered halt/continue.

    Training data (``haltnav synth``) and the fine-tuned scorer build it here, so they agree.
    """
    lines = ["You are the visual halting monitor of an indoor robot."]
    if route_areas:
        lines.append("Route: " + " -> ".join(route_areas) + ".")
    if instruction:
        lines.append(f"Current leg: {instruction}")
    pid = target_passage
    if pid is None:
        lines.append("Is the way straight ahead traversable? Answer halt or continue.")
        return "\n".join(lines)
    where = f"Target passage: {pid}"
    if from_area and to_area:
        where += f" (from {from_area} to {to_area})"
    if distance_m is not None and bearing_rad is not None:
        deg = math.degrees(bearing_rad)
        side = (
            "straight ahead"
            if abs(deg) < 5
            else f"{abs(deg):.0f} deg {'left' if deg > 0 else 'right'}"
        )
        where += f", {distance_m:.1f} m away, {side}"
    lines.append(where + ".")
    lines.append(f"Is the way to passage {pid} traversable? Answer halt or continue.")
    return "\n".join(lines)
