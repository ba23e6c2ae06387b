"""The ground-floor value types and their backward-compatible homes."""

from __future__ import annotations

import importlib

import pytest

import haltnav_agent.messages as messages
import haltnav_agent.types as types

SHIMS = {
    "haltnav_agent.executor.types": types,
    "haltnav_agent.rvh.types": types,
    "haltnav_agent.agent.messages": messages,
}


@pytest.mark.parametrize("shim", sorted(SHIMS))
def test_old_module_re_exports_the_ground_floor_objects(shim: str) -> None:
    old = importlib.import_module(shim)
    home = SHIMS[shim]
    assert old.__all__, shim
    for name in old.__all__:
        assert getattr(old, name) is getattr(home, name), f"{shim}.{name}"


def test_synth_types_still_offers_perturb_result() -> None:
    from haltnav_agent.synth.types import PerturbResult

    assert PerturbResult is types.PerturbResult


def test_snippet_result_annotations_resolve_on_the_ground_floor() -> None:
    import typing

    hints = typing.get_type_hints(types.SnippetResult)
    assert hints["halt"] == types.Halt | None
    assert hints["snippet"] is types.Snippet
