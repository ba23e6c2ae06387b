"""The dispatcher's prompts from the top-level ``prompts/`` folder, and the text they render.

Templates use ``$name`` placeholders (``string.Template``), so JSON and braces in them need no
escaping. Missing placeholders are an error, never silently left in a prompt. Loading and
rendering live in :mod:`haltnav_agent.resources`, snippet phrasing in
:mod:`haltnav_agent.osmag.phrasing`; both are re-exported here.
"""

from __future__ import annotations

from pathlib import Path

from haltnav_agent.osmag.phrasing import phrase_snippet, snippet_templates
from haltnav_agent.resources import load_template, render_template

__all__ = ["PromptSet", "load_template", "phrase_snippet", "snippet_templates"]


class PromptSet:
    """The dispatcher's prompts, loaded once from a folder (the bundled one by default)."""

    def __init__(self, directory: Path | None = None) -> None:
        from haltnav_agent.agent.tools.halt_rule import HALT_RULE

        self.directory = directory
        # The halt rule is stated once, in code, and written into the prompt from there.
        self.system = render_template(
            load_template("system.md", directory), "system.md", **HALT_RULE.prompt_values()
        )
        self.task = load_template("task.md", directory)

    def task_message(
        self,
        *,
        goal: str,
        robot_area: str,
        pose: str,
        subgraph: str,
        history: str,
        goal_state: str = "",
    ) -> str:
        """The user turn: the user's words, the goal set so far, neighbourhood and history."""
        return render_template(
            self.task, "task.md", goal=goal, goal_state=goal_state, robot_area=robot_area,
            pose=pose, subgraph=subgraph, history=history,
        )  # fmt: skip
