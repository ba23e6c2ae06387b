"""Snapshot folders of rendered prompts: compare, diff readably, update.

A snapshot folder holds one text file per rendered prompt (``<state>/<file>``). Comparing gives a
typed report whose text is a unified diff per changed file plus the words that changed, so a
one-word template edit reads as ``'Leave' -> 'Exit'``. Texts are compared through a
:class:`~haltnav_agent.promptkit.matching.Matcher` (decimal numbers within tolerance by default).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from haltnav_agent.promptkit.diffs import describe_diff, word_changes
from haltnav_agent.promptkit.matching import Matcher

__all__ = [
    "SnapshotReport",
    "compare_snapshots",
    "describe_diff",
    "word_changes",
    "write_snapshots",
]


@dataclass(frozen=True)
class SnapshotReport:
    """How rendered prompts compare with a snapshot folder.

    Attributes:
        status: ``match``, ``changed`` (some file differs, is missing or is stale) or
            ``updated`` (the folder was rewritten to the rendered prompts).
        directory: The snapshot folder.
        changed: Files whose text differs.
        missing: Rendered files the folder lacks.
        stale: Files in the folder that nothing renders any more.
        diff: The readable diff of every change.
    """

    status: Literal["match", "changed", "updated"]
    directory: Path
    changed: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    stale: tuple[str, ...] = ()
    diff: str = ""

    @property
    def ok(self) -> bool:
        """True unless the snapshots differ from the rendered prompts."""
        return self.status != "changed"

    def message(self, update_hint: str = "pytest --update-prompts") -> str:
        """A failure message: what changed, the diff, and how to accept the change."""
        parts = [f"rendered prompts differ from the snapshots in {self.directory}"]
        if self.changed:
            parts.append(f"changed: {', '.join(self.changed)}")
        if self.missing:
            parts.append(f"no snapshot yet: {', '.join(self.missing)}")
        if self.stale:
            parts.append(f"no longer rendered: {', '.join(self.stale)}")
        parts.append(f"if the change is intended, accept it with: {update_hint}")
        return "\n".join(parts) + "\n\n" + self.diff


def _existing(directory: Path) -> dict[str, Path]:
    if not directory.is_dir():
        return {}
    return {
        p.relative_to(directory).as_posix(): p
        for p in sorted(directory.rglob("*"))
        if p.is_file() and not p.name.startswith(".")
    }


def compare_snapshots(
    rendered: Mapping[str, str], directory: str | Path, *, matcher: Matcher | None = None
) -> SnapshotReport:
    """Compare rendered prompts (``relative path -> text``) with a snapshot folder.

    ``matcher`` gives the normalisers (default ``Matcher()``: decimal numbers within tolerance).
    """
    match = matcher if matcher is not None else Matcher()
    root = Path(directory)
    have = _existing(root)
    changed, missing, diffs = [], [], []
    for name, text in rendered.items():
        path = have.get(name)
        if path is None:
            missing.append(name)
            diffs.append(describe_diff("", text, f"{name} (no snapshot)", f"{name} (rendered)"))
            continue
        diff = match.diff(
            path.read_text(encoding="utf-8"), text, f"{name} (snapshot)", f"{name} (rendered)"
        )
        if diff:
            changed.append(name)
            diffs.append(diff)
    stale = [n for n in have if n not in rendered]
    status: Literal["match", "changed"] = "changed" if changed or missing or stale else "match"
    return SnapshotReport(
        status, root, tuple(changed), tuple(missing), tuple(stale), "\n".join(diffs)
    )


def write_snapshots(rendered: Mapping[str, str], directory: str | Path) -> SnapshotReport:
    """Rewrite the snapshot folder to the rendered prompts (stale files are removed)."""
    before = compare_snapshots(rendered, directory, matcher=Matcher.exact())
    root = Path(directory)
    for name, text in rendered.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
    for name in before.stale:
        (root / name).unlink()
    return SnapshotReport(
        "updated", root, before.changed, before.missing, before.stale, before.diff
    )
