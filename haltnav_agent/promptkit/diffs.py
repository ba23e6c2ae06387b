"""Readable differences between two texts: a unified diff plus the words that changed.

Snapshots, the matcher and cassettes all report through :func:`describe_diff`, so a one-word
template edit reads as ``'Leave' -> 'Exit'`` everywhere.
"""

from __future__ import annotations

import difflib
import re

__all__ = ["describe_diff", "word_changes"]

_WORD = re.compile(r"\S+")


def word_changes(old: str, new: str, limit: int = 12) -> list[str]:
    """The changed words between two texts, as ``'old' -> 'new'``, ``+'added'``, ``-'gone'``."""
    a, b = _WORD.findall(old), _WORD.findall(new)
    out: list[str] = []
    for op, i1, i2, j1, j2 in difflib.SequenceMatcher(None, a, b, autojunk=False).get_opcodes():
        if op == "equal":
            continue
        was, now = " ".join(a[i1:i2]), " ".join(b[j1:j2])
        if op == "replace":
            out.append(f"{_short(was)!r} -> {_short(now)!r}")
        elif op == "delete":
            out.append(f"-{_short(was)!r}")
        else:
            out.append(f"+{_short(now)!r}")
        if len(out) >= limit:
            out.append("...")
            break
    return out


def _short(text: str, n: int = 80) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def describe_diff(old: str, new: str, old_name: str, new_name: str, context: int = 2) -> str:
    """A unified diff of two texts followed by the changed words; empty when they are equal."""
    if old == new:
        return ""
    lines = difflib.unified_diff(
        old.splitlines(keepends=True),
        new.splitlines(keepends=True),
        old_name,
        new_name,
        n=context,
    )
    body = "".join(x if x.endswith("\n") else x + "\n" for x in lines)
    words = word_changes(old, new)
    return body + (f"changed words: {', '.join(words)}\n" if words else "")
