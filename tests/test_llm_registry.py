"""The LLM backend registry: names to lazily imported "module:attr" entry points."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest

from haltnav_agent.agent.llm import LLM_BACKENDS, make_llm, resolve_entry_point
from haltnav_agent.agent.llm.openai_chat import OpenAIChatLLM
from haltnav_agent.errors import UserError
from haltnav_agent.testing import ScriptedLLM


def test_names_and_entry_points() -> None:
    assert {"route", "openai", "transformers", "smollm2"} <= set(LLM_BACKENDS)
    assert all(":" in ep for ep in LLM_BACKENDS.values())


def test_make_openai_passes_kwargs() -> None:
    llm = make_llm("openai", model="qwen2.5", base_url="http://127.0.0.1:8000/v1", api_key="k")
    assert isinstance(llm, OpenAIChatLLM) and llm.model == "qwen2.5"
    assert llm.url == "http://127.0.0.1:8000/v1/chat/completions"


def test_transformers_entry_points_resolve_without_loading_torch() -> None:
    code = (
        "import sys; from haltnav_agent.agent.llm import LLM_BACKENDS, resolve_entry_point as r; "
        "c = r(LLM_BACKENDS['transformers']); f = r(LLM_BACKENDS['smollm2']); "
        "assert c.__name__ == 'TransformersLLM' and callable(f); "
        "heavy = {'torch', 'transformers'} & set(sys.modules); assert not heavy, heavy"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_route_entry_point_resolves_when_present() -> None:
    module = LLM_BACKENDS["route"].partition(":")[0]
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not written yet")
    assert resolve_entry_point(LLM_BACKENDS["route"]).__name__ == "RouteFollowingLLM"


def test_unknown_name_lists_the_choices() -> None:
    with pytest.raises(UserError, match="unknown LLM backend .gpt5.; choose one of route, openai"):
        make_llm("gpt5")


def test_custom_entry_point_and_its_errors() -> None:
    llm = make_llm("haltnav_agent.testing:ScriptedLLM", model="mine")
    assert isinstance(llm, ScriptedLLM) and llm.model == "mine"
    with pytest.raises(UserError, match="cannot import 'no_such_pkg.x'"):
        make_llm("no_such_pkg.x:Thing")
    with pytest.raises(UserError, match="has no attribute 'Nope'"):
        make_llm("haltnav_agent.testing:Nope")
    with pytest.raises(UserError, match="built dict, which has no complete"):
        make_llm("builtins:dict")
    with pytest.raises(UserError, match="must look like"):
        resolve_entry_point("haltnav_agent.testing:")
