"""``haltnav chat`` carries the grounded goal into the episode: the words and the object stay."""

from __future__ import annotations

from haltnav_agent.agent.chat import ChatSession
from haltnav_agent.agent.events import Event, SnippetDispatched
from haltnav_agent.agent.factory import build_sim_session


def test_a_goal_keeps_its_words_and_its_object() -> None:
    session = build_sim_session("home_apartment", monitor="none")
    session.navigator.start_at("study")
    chat = ChatSession(session, echo=lambda line: None)
    seen: list[Event] = []
    session.navigator.subscribe(seen.append)
    turn = chat.handle("go to the fridge in the kitchen")
    assert any(line.startswith("Arrived at kitchen") for line in turn.lines), turn.lines
    last_leg = [e for e in seen if isinstance(e, SnippetDispatched)][-1]
    # The episode goal is the fridge (its last leg says so), not the kitchen's id.
    assert last_leg.target_passage is None and "fridge" in last_leg.instruction


def test_a_picked_candidate_is_driven_to_as_grounded() -> None:
    session = build_sim_session("home_apartment", monitor="none")
    session.navigator.start_at("study")
    chat = ChatSession(session, echo=lambda line: None)
    ask = chat.handle("take me to the bedroom")
    assert ask.lines[0].startswith("Which one do you mean?")
    second = ask.lines[2].split(". ", 1)[1].split(" (")[0]
    turn = chat.handle("2")
    assert any(line.startswith(f"Arrived at {second}") for line in turn.lines), turn.lines
