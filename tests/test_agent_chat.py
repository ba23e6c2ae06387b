"""The chat session as a library: every line gets an answer, and goals go as grounded."""

from __future__ import annotations

import io

import pytest

from haltnav_agent.agent.chat import ChatSession, open_chat, tolerant_input
from haltnav_agent.agent.events import Event, GoalSet, SnippetDispatched
from haltnav_agent.agent.factory import build_sim_session
from haltnav_agent.errors import BackendError


@pytest.fixture
def chat() -> ChatSession:
    return open_chat("home_apartment", start="study", echo=lambda line: None)


def test_a_choice_is_ascii_digits_in_range(chat: ChatSession) -> None:
    asked = chat.handle("take me to the bedroom")
    assert asked.lines[0].startswith("Which one do you mean?") and len(asked.lines) == 3
    for line in ("²", "١", "٣"):  # digits to str.isdigit(), not to int()
        assert chat.handle(line).lines
    for line in ("9" * 5000, "0", "000", "3", "-1"):  # past int()'s 4300 digits, or out of range
        turn = chat.handle(line)
        assert turn.lines and not turn.done
    assert chat.handle("9" * 5000).lines == ("Pick a number from 1 to 2, or name the place.",)
    went = chat.handle("0002")
    assert went.lines[0].startswith("Arrived at master_bedroom"), went.lines


def test_long_numbers_without_a_question_get_an_answer(chat: ChatSession) -> None:
    for line in ("9" * 5000, "1," + "9" * 5000, "9" * 5000 + ",1,1", "1e999,1e999", "nan,nan"):
        turn = chat.handle(line)
        # The dispatcher got the words and asked back; the chat shows its question.
        assert turn.lines and turn.lines[0].startswith("I could not find '")


def test_a_failing_robot_is_told_and_the_chat_goes_on(
    chat: ChatSession, monkeypatch: pytest.MonkeyPatch
) -> None:
    def down(*args: object, **kwargs: object) -> None:
        raise BackendError("policy server http://127.0.0.1:9 refused the connection")

    monkeypatch.setattr(chat.session.navigator, "run", down)
    turn = chat.handle("take me to the kitchen")
    assert turn.lines == (
        "Sorry, that did not work: policy server http://127.0.0.1:9 refused the connection",
    )
    assert chat.handle("where am i").lines == ("The robot is in study.",)


def test_tolerant_input_replaces_undecodable_bytes() -> None:
    stream = io.TextIOWrapper(io.BytesIO(b"go \xff\xfe there\n"), encoding="utf-8")
    tolerant_input(stream)
    assert stream.readline() == "go \ufffd\ufffd there\n"


def test_a_goal_keeps_its_words_and_its_object() -> None:
    session = build_sim_session("home_apartment", monitor="none")
    session.navigator.start_at("study")
    chat = ChatSession(session, echo=lambda line: None)
    seen: list[Event] = []
    session.navigator.subscribe(seen.append)
    words = "go to the fridge in the kitchen"
    turn = chat.handle(words)
    assert any(line.startswith("Arrived at the fridge in kitchen") for line in turn.lines), turn
    legs = [e for e in seen if isinstance(e, SnippetDispatched)]
    # The episode goal is the fridge (its last leg says so, and so does every snippet before),
    # not the kitchen's id nor its middle.
    assert legs[-1].target_passage is None and all("fridge" in e.instruction for e in legs)
    # The dispatcher got the person's words and grounded them itself.
    goal_set = [e for e in seen if isinstance(e, GoalSet)]
    assert [e.instruction for e in goal_set] == [words] and goal_set[0].object == "fridge"
    p = session.navigator.observation.pose  # type: ignore[union-attr]
    fridge = session.map.object_index["fridge"][0]
    assert session.map.area_at(p.x, p.y, p.level).id == fridge  # type: ignore[union-attr]


def test_words_no_place_fits_go_to_the_dispatcher_which_asks_back() -> None:
    session = build_sim_session("home_apartment", monitor="none")
    session.navigator.start_at("study")
    chat = ChatSession(session, echo=lambda line: None)
    turn = chat.handle("I'd like a swim")
    assert len(turn.lines) == 1 and turn.lines[0].endswith("?")
    assert "I'd like a swim" in turn.lines[0] and not chat.handle("where am i").done


def test_a_picked_candidate_is_driven_to_as_grounded() -> None:
    session = build_sim_session("home_apartment", monitor="none")
    session.navigator.start_at("study")
    chat = ChatSession(session, echo=lambda line: None)
    ask = chat.handle("take me to the bedroom")
    assert ask.lines[0].startswith("Which one do you mean?")
    second = ask.lines[2].split(". ", 1)[1].split(" (")[0]
    turn = chat.handle("2")
    assert any(line.startswith(f"Arrived at {second}") for line in turn.lines), turn.lines


def test_the_coffee_machine_is_the_goal_not_the_middle_of_the_room() -> None:
    # Issue 14: chat replaced the words with the kitchenette's id and drove to its middle.
    session = build_sim_session("office_floor", monitor="none")
    session.navigator.start_at("office_311")
    chat = ChatSession(session, echo=lambda line: None)
    seen: list[Event] = []
    session.navigator.subscribe(seen.append)
    turn = chat.handle("take me to the coffee machine")
    assert any("the coffee machine in" in line for line in turn.lines), turn.lines
    legs = [e for e in seen if isinstance(e, SnippetDispatched)]
    assert legs and all("coffee machine" in e.instruction for e in legs)
    # The goal the dispatcher set is the object, from the words as typed.
    (goal,) = [e for e in seen if isinstance(e, GoalSet)]
    assert goal.object == "coffee machine" and goal.instruction == "take me to the coffee machine"
