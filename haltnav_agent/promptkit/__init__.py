"""The prompt regression kit: rendered-prompt snapshots and episode cassettes.

``render_prompts`` snapshots what the dispatcher sees for a fixed map and state; ``RecordingLLM``
and ``CassetteLLM`` record an episode and replay it, failing with a diff where the prompts or the
tool calls diverge. Both compare through a ``Matcher`` (numbers as numbers within a tolerance,
ignored JSON paths, regex replacements; see :mod:`haltnav_agent.promptkit.matching`). The pytest
fixtures live in :mod:`haltnav_agent.pytest_plugin`.
"""

from haltnav_agent.promptkit.cassette import (
    Cassette,
    CassetteLLM,
    CassetteMismatch,
    Interaction,
    RecordingLLM,
    render_request,
)
from haltnav_agent.promptkit.matching import Matcher
from haltnav_agent.promptkit.render import (
    PROMPT_FILES,
    PromptState,
    default_states,
    render_map_prompts,
    render_prompts,
)
from haltnav_agent.promptkit.snapshots import (
    SnapshotReport,
    compare_snapshots,
    describe_diff,
    word_changes,
    write_snapshots,
)

__all__ = [
    "PROMPT_FILES",
    "Cassette",
    "CassetteLLM",
    "CassetteMismatch",
    "Interaction",
    "Matcher",
    "PromptState",
    "RecordingLLM",
    "SnapshotReport",
    "compare_snapshots",
    "default_states",
    "describe_diff",
    "render_map_prompts",
    "render_prompts",
    "render_request",
    "word_changes",
    "write_snapshots",
]
