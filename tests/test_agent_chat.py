"""The chat session as a library: every line a person types gets an answer."""

from __future__ import annotations

import io

import pytest

from haltnav_agent.agent.chat import ChatSession, open_chat, tolerant_input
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
        assert turn.lines and turn.lines[0].startswith("I could not find that")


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
