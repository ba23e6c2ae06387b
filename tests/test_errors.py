"""The exception tree: every class is raised somewhere (or is a base of ones that are)."""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

import haltnav_agent.errors as errors

PACKAGE = Path(__file__).resolve().parents[1] / "haltnav_agent"


@cache
def _raised_and_bases() -> frozenset[str]:
    names: set[str] = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name | ast.Attribute):
                    names.add(exc.id if isinstance(exc, ast.Name) else exc.attr)
            elif isinstance(node, ast.ClassDef) and path.name == "errors.py":
                names.update(b.id for b in node.bases if isinstance(b, ast.Name))
    return frozenset(names)


@pytest.mark.parametrize("name", errors.__all__)
def test_every_error_class_is_raised_or_a_base(name: str) -> None:
    assert name in _raised_and_bases(), f"{name} is never raised: use it or delete it"
