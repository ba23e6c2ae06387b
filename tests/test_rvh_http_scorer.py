"""OpenAIVisionScorer against the loopback FakeOpenAIServer: request shape, parsing, failures."""

from __future__ import annotations

import base64
import json
import math
import time
from collections.abc import Callable

import cv2
import numpy as np
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.http_scorer import OpenAIVisionScorer, parse_verdict
from haltnav_agent.rvh.monitor import HaltingMonitor
from haltnav_agent.testing import FakeOpenAIServer, check_scorer
from haltnav_agent.types import Continue, Halt, Observation, Pose, Snippet, Target

SNIP = Snippet(
    instruction="go through the door",
    target=Target(3.6, 0.0),
    target_passage="door-7",
    passage_segment=((3.0, -0.45), (3.0, 0.45)),
)
POSE = Pose(0.0, 0.0)
RGB = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)


def scorer_for(srv: FakeOpenAIServer, **kw: object) -> OpenAIVisionScorer:
    return OpenAIVisionScorer("vision-model", base_url=srv.base_url, **kw)  # type: ignore[arg-type]


def test_request_carries_the_question_and_the_frame_as_png_data_url() -> None:
    with FakeOpenAIServer(api_key="sk-test") as srv:
        srv.reply('{"traversable": true, "confidence": 0.9, "reason": "door open"}')
        res = scorer_for(srv, api_key="sk-test").score(RGB, None, SNIP, POSE)
        req = srv.requests[0]
    assert req.headers["authorization"] == "Bearer sk-test"
    body = req.body
    assert body["model"] == "vision-model" and body["temperature"] == 0
    text, image = body["messages"][0]["content"]
    assert text["type"] == "text" and "passage door-7" in text["text"]
    assert '"traversable": true or false' in text["text"]
    url = image["image_url"]["url"]
    assert image["type"] == "image_url" and url.startswith("data:image/png;base64,")
    png = np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8)
    decoded = cv2.cvtColor(cv2.imdecode(png, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    assert np.array_equal(decoded, RGB)  # PNG is lossless: the model sees the exact frame
    assert res.status == "ok" and res.score == pytest.approx(0.9)
    assert res.explanation == "server: traversable (0.90): door open"


def test_blocked_answer_scores_one_minus_confidence() -> None:
    with FakeOpenAIServer() as srv:
        srv.reply(
            '```json\n{"traversable": false, "confidence": 0.8, "reason": "closed door"}\n```'
        )
        res = scorer_for(srv).score(RGB, None, SNIP, POSE)
    assert res.score == pytest.approx(0.2) and res.evidence["reason"] == "closed door"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('{"traversable": true, "confidence": 0.7, "reason": "x"}', (True, 0.7, "x")),
        ('Sure! {"traversable": "false", "confidence": "0.6"} hope that helps', (False, 0.6, "")),
        ('{"traversable": true, "confidence": 7}', (True, 1.0, "")),
        ('{"traversable": false}', (False, 1.0, "")),
        ('{"traversable": true, "confidence": "high"}', (True, 1.0, "")),
        ("traversable: false, because a box", (False, 1.0, "")),
        ("No, a person stands in the doorway.", (False, 1.0, "a person stands in the doorway")),
        ("Yes.", (True, 1.0, "")),
    ],
)
def test_parse_verdict_is_tolerant(text: str, expected: tuple[bool, float, str]) -> None:
    assert parse_verdict(text) == expected


def test_parse_verdict_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="cannot read a verdict"):
        parse_verdict("I am a large language model and cannot see images")


def test_logprobs_mode_reads_yes_and_no() -> None:
    completion = {
        "id": "x",
        "object": "chat.completion",
        "choices": [
            {
                "index": 0,
                "message": {"role": "assistant", "content": "No"},
                "finish_reason": "length",
                "logprobs": {
                    "content": [
                        {
                            "token": "No",
                            "logprob": math.log(0.6),
                            "top_logprobs": [
                                {"token": "No", "logprob": math.log(0.6)},
                                {"token": " Yes", "logprob": math.log(0.2)},
                                {"token": "no", "logprob": math.log(0.1)},
                                {"token": "Maybe", "logprob": math.log(0.05)},
                            ],
                        }
                    ]
                },
            }
        ],
    }
    with FakeOpenAIServer() as srv:
        srv.garbage(json.dumps(completion))
        srv.reply("Yes")  # a server without logprobs: falls back to the text
        s = scorer_for(srv, answer="logprobs")
        a = s.score(RGB, None, SNIP, POSE)
        b = s.score(RGB, None, SNIP, POSE)
        body = srv.requests[0].body
    assert body["logprobs"] is True and body["top_logprobs"] == 10 and body["max_tokens"] == 1
    assert a.score == pytest.approx(0.2 / 0.9) and "P(yes)=0.200, P(no)=0.700" in a.explanation
    assert b.score == 1.0 and b.status == "ok"


@pytest.mark.parametrize(
    ("script", "cause"),
    [
        (lambda s: s.fail(500, "model overloaded"), "HTTP 500: model overloaded"),
        (lambda s: s.garbage("<html>502 Bad Gateway</html>"), "not a chat completion"),
        (lambda s: s.reply("I cannot tell."), "cannot read a verdict"),
        (lambda s: s.reply('{"traversable": true}', delay_s=1.0), "no answer within 0.3 s"),
    ],
)
def test_failures_are_neutral_counted_and_never_raise(
    script: Callable[[FakeOpenAIServer], object], cause: str
) -> None:
    with FakeOpenAIServer() as srv:
        script(srv)
        s = scorer_for(srv, timeout_s=0.3)
        t0 = time.perf_counter()
        res = s.score(RGB, None, SNIP, POSE)
        elapsed = time.perf_counter() - t0
    assert res.status == "error" and res.score == 0.5
    assert cause in res.evidence["error"] and cause in res.explanation
    assert s.failures == 1 and s.calls == 1 and s.last_error == res.evidence["error"]
    assert elapsed < 5.0


def test_wrong_api_key_and_dead_server_fail_softly() -> None:
    with FakeOpenAIServer(api_key="right") as srv:
        res = scorer_for(srv, api_key="wrong").score(RGB, None, SNIP, POSE)
        url = srv.base_url
    assert res.status == "error" and "HTTP 401: Incorrect API key" in res.evidence["error"]
    dead = OpenAIVisionScorer("m", base_url=url, timeout_s=2).score(RGB, None, SNIP, POSE)
    assert dead.status == "error" and "cannot reach" in dead.evidence["error"]


def test_monitor_halts_on_a_blocked_verdict_and_not_on_failures() -> None:
    obs = Observation(rgb=RGB, depth=np.zeros((240, 320), np.float32), pose=POSE, step=4)
    with FakeOpenAIServer() as srv:
        srv.fail(503, "warming up")
        srv.reply('{"traversable": false, "confidence": 0.95, "reason": "closed door"}')
        m = HaltingMonitor(scorer_for(srv))
        m.reset(SNIP)
        first = m.check(obs, SNIP)
        second = m.check(obs, SNIP)
    assert isinstance(first, Continue)
    assert isinstance(second, Halt) and second.halt_kind == "visual"
    assert second.reason == "openai-vision: server: not traversable (0.95): closed door"
    st = m.stats().scorers[0]
    assert st.calls == 2 and st.failures == 1


def test_bad_arguments() -> None:
    with pytest.raises(UserError, match="base_url"):
        OpenAIVisionScorer("m", base_url="localhost:8000")
    with pytest.raises(UserError, match="answer"):
        OpenAIVisionScorer("m", base_url="http://x", answer="text")  # type: ignore[arg-type]


def test_conformance() -> None:
    with FakeOpenAIServer() as srv:
        for i in range(40):
            srv.reply(f'{{"traversable": {"true" if i % 2 else "false"}, "confidence": 0.8}}')
        check_scorer(scorer_for(srv), deterministic=False)
