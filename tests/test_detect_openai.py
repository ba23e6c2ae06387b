"""The OpenAI-compatible vision detector against the loopback fake server."""

from __future__ import annotations

import math

import numpy as np
import pytest

from haltnav_agent.detect.openai import OpenAIObjectDetector, parse_presence
from haltnav_agent.protocols import ObjectDetector
from haltnav_agent.registry import OBJECT_DETECTORS
from haltnav_agent.testing import FakeOpenAIServer
from haltnav_agent.types import Observation, Pose

W, H = 80, 60


def _obs() -> Observation:
    depth = np.full((H, W), 4.0, np.float32)
    depth[20:40, 50:70] = 2.0  # something 2 m ahead, right of centre
    return Observation(
        rgb=np.zeros((H, W, 3), np.uint8), depth=depth, pose=Pose(1.0, 1.0, "1", 0.0)
    )


def test_a_box_from_the_model_gives_a_bearing_and_a_map_position() -> None:
    with FakeOpenAIServer(api_key="k") as srv:
        srv.reply('Sure. {"present": true, "confidence": 0.8, "box": [50, 20, 69, 39]}')
        det = OpenAIObjectDetector("vlm", base_url=srv.base_url, api_key="k")
        res = det.detect(_obs(), ["microwave"])
        body = srv.requests[0].body
    text, image = body["messages"][0]["content"]
    assert "microwave" in text["text"] and "80 x 60" in text["text"]
    assert image["image_url"]["url"].startswith("data:image/png;base64,")
    (d,) = res.detections
    assert res.status == "ok" and d.confidence == pytest.approx(0.8)
    assert d.bearing < 0  # right of the heading
    assert d.distance_m == pytest.approx(2.0)
    assert d.x == pytest.approx(3.0) and d.y is not None and d.y < 1.0
    assert math.isclose(math.atan2(d.y - 1.0, d.x - 1.0), d.bearing, abs_tol=1e-6)


def test_absent_answers_give_nothing_and_a_dead_server_an_error_not_an_exception() -> None:
    with FakeOpenAIServer() as srv:
        srv.reply('```json\n{"present": false, "confidence": 0.9, "box": null}\n```')
        det = OpenAIObjectDetector("vlm", base_url=srv.base_url)
        assert det.detect(_obs(), ["fridge"]).detections == ()
        url = srv.base_url
    gone = OpenAIObjectDetector("vlm", base_url=url, timeout_s=2.0)
    res = gone.detect(_obs(), ["fridge"])
    assert res.status == "error" and "cannot reach" in res.message and gone.failures == 1


def test_parse_presence_reads_centres_strings_and_clips_boxes() -> None:
    assert parse_presence('{"present": "yes", "box": [10, 10]}', 100, 100) == (
        True,
        1.0,
        (5.0, 5.0, 15.0, 15.0),
    )
    assert parse_presence('{"present": true, "box": [-5, 0, 500, 20]}', 100, 50)[2] == (
        0.0,
        0.0,
        99.0,
        20.0,
    )
    with pytest.raises(ValueError):
        parse_presence("I think so", 10, 10)


def test_registered_and_a_protocol_detector() -> None:
    det = OBJECT_DETECTORS.build("openai", model="m", base_url="http://127.0.0.1:9/v1")
    assert isinstance(det, ObjectDetector)
