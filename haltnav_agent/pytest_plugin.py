"""pytest fixtures of the prompt regression kit: ``prompt_snapshot`` and ``prompt_cassette``.

Enable it with ``pytest_plugins = ["haltnav_agent.pytest_plugin"]`` in a ``conftest.py`` (this
repository does so in ``tests/conftest.py``); an installed wheel also registers it through the
``pytest11`` entry point. Snapshots and cassettes live in ``prompt_snapshots/`` beside the test
file (ini option ``prompt_snapshot_dir`` to change). A failing check shows a unified diff with the
changed words; ``pytest --update-prompts`` rewrites the snapshots and re-records the cassettes.

Both compare through the ``prompt_matcher`` fixture, by default ``Matcher()`` (decimal numbers
within 2 % or one unit of the last digit; words and integers exactly). Override it in a
``conftest.py`` to leave volatile fields out, as with ``vcr_config`` in VCR plugins::

    @pytest.fixture
    def prompt_matcher():
        from haltnav_agent.promptkit import Matcher

        return Matcher(ignore=("data.evidence",), replace=((r"run-[0-9a-f]{8}", "run-<id>"),))

Loading this plugin is cheap: the kit is imported only when a fixture is used.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from haltnav_agent.promptkit.cassette import RecordingLLM
    from haltnav_agent.promptkit.matching import Matcher
    from haltnav_agent.protocols import LLMBackend

__all__ = ["PromptCassettes", "PromptSnapshot"]

UPDATE_OPTION = "--update-prompts"


def pytest_addoption(parser: pytest.Parser) -> None:
    """Register ``--update-prompts`` and the ``prompt_snapshot_dir`` ini option."""
    group = parser.getgroup("haltnav", "haltnav prompt regression kit")
    group.addoption(
        UPDATE_OPTION,
        action="store_true",
        default=False,
        help="rewrite prompt snapshots and re-record prompt cassettes instead of checking them",
    )
    parser.addini(
        "prompt_snapshot_dir",
        "folder of prompt snapshots and cassettes, relative to each test file",
        default="prompt_snapshots",
    )


@dataclass
class PromptSnapshot:
    """Compares rendered prompts with a snapshot folder, or rewrites it in update mode.

    Attributes:
        directory: The snapshot root of this test file.
        update: Whether ``--update-prompts`` was given.
        hint: The command that accepts a change, shown in failures.
        matcher: The normalisers texts are compared through (``None``: ``Matcher()``).
    """

    directory: Path
    update: bool
    hint: str
    matcher: Matcher | None = None

    def assert_match(
        self, group: str, rendered: Mapping[str, str], *, matcher: Matcher | None = None
    ) -> None:
        """Check ``rendered`` (``relative path -> text``) against ``<directory>/<group>``.

        ``matcher`` overrides the fixture's normalisers for this check.
        """
        from haltnav_agent.promptkit.snapshots import compare_snapshots, write_snapshots

        target = self.directory / group
        if self.update:
            write_snapshots(rendered, target)
            return
        report = compare_snapshots(rendered, target, matcher=matcher or self.matcher)
        if not report.ok:
            pytest.fail(report.message(self.hint), pytrace=False)


@dataclass
class PromptCassettes:
    """Hands out cassette LLMs: replaying ones normally, recording ones in update mode.

    Attributes:
        directory: Where the cassettes live (``<snapshot root>/cassettes``).
        update: Whether ``--update-prompts`` was given.
        hint: The command that re-records, shown in failures.
        matcher: The normalisers requests are compared through (``None``: ``Matcher()``).
    """

    directory: Path
    update: bool
    hint: str
    matcher: Matcher | None = None
    _recordings: dict[Path, RecordingLLM] = field(default_factory=dict)

    def path(self, name: str) -> Path:
        """The file of cassette ``name``."""
        return self.directory / f"{name}.json"

    def llm(
        self,
        name: str,
        inner: LLMBackend,
        *,
        meta: dict[str, Any] | None = None,
        matcher: Matcher | None = None,
    ) -> LLMBackend:
        """A backend for one episode: replays cassette ``name``, or records ``inner`` into it.

        In replay mode ``inner`` is not called. Call ``assert_complete()`` on the result (a
        :class:`~haltnav_agent.promptkit.cassette.CassetteLLM`) after the episode.
        ``matcher`` overrides the fixture's normalisers for this cassette.
        """
        from haltnav_agent.promptkit.cassette import CassetteLLM, RecordingLLM

        target = self.path(name)
        if self.update:
            rec = RecordingLLM(inner, meta=meta)
            self._recordings[target] = rec
            return rec
        if not target.is_file():
            pytest.fail(f"no cassette {target}; record it with: {self.hint}", pytrace=False)
        return CassetteLLM(target, update_hint=self.hint, matcher=matcher or self.matcher)

    def save(self) -> None:
        """Write every recording made in update mode."""
        for target, rec in self._recordings.items():
            rec.save(target)
        self._recordings.clear()


def _root(request: pytest.FixtureRequest) -> Path:
    return Path(request.path).parent / str(request.config.getini("prompt_snapshot_dir"))


def _hint(request: pytest.FixtureRequest) -> str:
    return f"pytest {request.node.nodeid} {UPDATE_OPTION}"


@pytest.fixture
def prompt_matcher() -> Matcher:
    """The normalisers of ``prompt_snapshot`` and ``prompt_cassette``; override to configure."""
    from haltnav_agent.promptkit.matching import Matcher

    return Matcher()


@pytest.fixture
def prompt_snapshot(request: pytest.FixtureRequest, prompt_matcher: Matcher) -> PromptSnapshot:
    """Checks rendered prompts against snapshots (``--update-prompts`` rewrites them)."""
    return PromptSnapshot(
        _root(request),
        bool(request.config.getoption(UPDATE_OPTION)),
        _hint(request),
        prompt_matcher,
    )


@pytest.fixture
def prompt_cassette(
    request: pytest.FixtureRequest, prompt_matcher: Matcher
) -> Iterator[PromptCassettes]:
    """Replays episode cassettes (``--update-prompts`` re-records them at teardown)."""
    cassettes = PromptCassettes(
        _root(request) / "cassettes",
        bool(request.config.getoption(UPDATE_OPTION)),
        _hint(request),
        prompt_matcher,
    )
    yield cassettes
    cassettes.save()
