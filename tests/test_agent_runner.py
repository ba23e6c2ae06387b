"""``haltnav run`` from names: the dispatcher options, and the goal grounded once per run."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import haltnav_agent.grounding.grounder as grounder
from haltnav_agent.agent.chat import open_chat
from haltnav_agent.agent.llm.openai_chat import OpenAIChatLLM
from haltnav_agent.agent.runner import guided_by_default, make_dispatcher, run_episode
from haltnav_agent.errors import LLMError
from haltnav_agent.testing import FakeOpenAIServer

REMOTE = "https://llm.example.com/v1"


@pytest.mark.parametrize(
    "model, guided",
    [
        ("SmolLM2-135M-Instruct", True),
        ("qwen2.5:0.5b", True),
        ("llama3.1:8b", True),
        ("Llama-3.3-70B-Instruct", False),
        ("Qwen3-30B-A3B", False),  # the largest size in the name counts
        ("gpt-4o-mini", False),
        ("claude-sonnet", False),
        (None, False),
    ],
)
def test_auto_guides_small_models_on_remote_servers(model: str | None, guided: bool) -> None:
    assert guided_by_default("openai", model, REMOTE) is guided


@pytest.mark.parametrize(
    "url", ["http://127.0.0.1:8000/v1", "http://localhost:8000/v1", "http://[::1]:8000/v1"]
)
def test_auto_guides_any_model_on_this_machine(url: str) -> None:
    assert guided_by_default("openai", "Llama-3.3-70B-Instruct", url)


def test_auto_per_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    assert guided_by_default("transformers") and not guided_by_default("route")
    assert not guided_by_default("mypkg.llms:MyLLM")
    monkeypatch.setenv("OPENAI_BASE_URL", "http://127.0.0.1:9/v1")
    assert guided_by_default("openai", "gpt-4o")  # the base URL from the environment counts


def test_route_and_transformers_dispatchers() -> None:
    route = make_dispatcher("route")
    assert (route.llm, route.config, route.guided) == ("route", None, False)
    forced = make_dispatcher("route", guided="on", max_tokens=99)
    assert forced.guided and forced.config is not None
    assert forced.config.loop.guided and forced.config.loop.settings.max_tokens == 99
    local = make_dispatcher("transformers", model="/models/x")
    assert local.guided and local.options == {"model_path_or_id": "/models/x"}
    off = make_dispatcher("transformers", guided="off")
    assert not off.guided and off.config is None


@pytest.fixture
def server() -> Iterator[FakeOpenAIServer]:
    with FakeOpenAIServer(models=("/srv/smol",)) as srv:
        yield srv


def test_openai_dispatcher_resolves_the_model_and_sets_limits(server: FakeOpenAIServer) -> None:
    d = make_dispatcher("openai", base_url=server.base_url, timeout_s=7.5, max_tokens=33)
    assert isinstance(d.llm, OpenAIChatLLM) and d.model == "/srv/smol" and d.llm.model == d.model
    assert d.llm.timeout_s == 7.5 and d.guided and d.llm.narrow_schemas
    assert d.config is not None and d.config.loop.settings.max_tokens == 33


@pytest.mark.parametrize(
    "guided, enums, narrow",
    [("auto", "auto", True), ("off", "auto", False), ("off", "on", True), ("on", "off", False)],
)
def test_enums_follow_guidance_unless_set(
    server: FakeOpenAIServer, guided: str, enums: str, narrow: bool
) -> None:
    d = make_dispatcher("openai", base_url=server.base_url, guided=guided, enums=enums)  # type: ignore[arg-type]
    assert isinstance(d.llm, OpenAIChatLLM) and d.llm.narrow_schemas is narrow


def test_openai_without_a_single_model_fails_before_the_episode() -> None:
    with FakeOpenAIServer(models=("a", "b")) as srv:
        with pytest.raises(LLMError, match="serves 2: a, b; choose one"):
            make_dispatcher("openai", base_url=srv.base_url)
        asked = len(srv.requests)
        given = make_dispatcher("openai", model="b", base_url=srv.base_url)
        assert given.model == "b" and len(srv.requests) == asked  # a given model needs no lookup


def test_chat_takes_the_same_options(server: FakeOpenAIServer) -> None:
    chat = open_chat(
        "home_studio_loft", llm="openai", base_url=server.base_url, max_tokens=5, guided="off"
    )
    nav = chat.session.navigator
    assert isinstance(nav.llm, OpenAIChatLLM) and nav.llm.model == "/srv/smol"
    assert not nav.config.loop.guided and nav.config.loop.settings.max_tokens == 5


def test_the_dispatcher_grounds_the_words_and_nothing_grounds_them_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    phrases: list[str] = []
    phrase = grounder._phrase

    def counted(*args: Any) -> grounder.Grounding:
        phrases.append(args[1])
        return phrase(*args)

    monkeypatch.setattr(grounder, "_phrase", counted)
    lines: list[str] = []
    words = "take me to the restroom"
    ep = run_episode("home_apartment", words, monitor="none", echo=lines.append).episode
    assert ep.success, ep.message
    # The default start grounds the words once, the dispatcher's find_places once; set_goal,
    # get_route and every snippet carry the place it set.
    assert phrases == [words, words]
    # The live account prints the grounding the dispatcher used.
    assert any(line.startswith(f"goal {words!r} -> ") for line in lines), lines


def _through(ep: Any) -> list[str]:
    from haltnav_agent.agent.events import SnippetDispatched

    return [e.target_passage for e in ep.events if isinstance(e, SnippetDispatched)]


def test_a_shared_store_carries_a_halt_and_an_expired_one_is_re_probed(tmp_path: Path) -> None:
    import time

    from haltnav_agent.beliefstore import belief_of, expire_store, open_store
    from haltnav_agent.types import Entry, Evidence

    door, store = "-200014", f"sqlite:{tmp_path / 'fleet.db'}"
    # Robot A halted at the master bedroom's hallway door and its invalidation went to the store.
    a = open_store(store, writer="robot-a")
    a.write([Entry("passage_closed", door, Evidence("depth: blocked", time.time(), "halt"))])
    # Robot B, another run, the door still shut: it plans around it and never halts there.
    b = run_episode("home_apartment", "master_bedroom", start="living_room", obstacles=(door,),
                    belief=store).episode  # fmt: skip
    assert b.status == "succeeded" and not b.halts and door not in b.invalidated
    # Hours later (expired) with the door open again: the route looks, finds it open, uses it.
    # The detour here is short, so the test makes any saving worth a look.
    assert expire_store(open_store(store), 0.0)
    policy = tmp_path / "policy.toml"
    policy.write_text("uncertain_penalty_m = 0.0\n")
    c = run_episode("home_apartment", "master_bedroom", start="living_room", belief=store,
                    belief_policy=str(policy)).episode  # fmt: skip
    assert c.status == "succeeded" and not c.halts
    assert door not in _through(b) and door in _through(c)
    after = belief_of(open_store(store))
    assert door not in after.closed and door in after.seen_open


def test_hide_objects_keeps_them_in_the_simulator_and_found_ones_are_written_back(
    tmp_path,
) -> None:
    from haltnav_agent.agent.compose import build_sim_session
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.belief_tags import belief_from_map, write_belief_map

    s = build_sim_session("home_studio_loft", hide_objects=True)
    assert s.map.objects == () and not s.map.object_index
    assert s.simulator.world.objects  # still there to be found
    kitchen = next(a.id for a in s.map.areas.values() if a.name == "kitchen_area")
    s.planner.belief.see_object("stove", kitchen, 6.0, 3.0, 1, at=1.0)
    write_belief_map(s.map, s.planner.belief, tmp_path / "m.osm")
    back = load_map(tmp_path / "m.osm")
    # One node: a map object for the next dispatcher, and the belief entry it was found by.
    assert [(o.name, o.area) for o in back.objects] == [("stove", kitchen)]
    assert belief_from_map(back).entries() == s.planner.belief.entries()
