"""The scorer registry: names to scorers, lazily imported, with clear errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.rvh import SCORERS, HaltingMonitor, make_monitor, make_scorer, make_scorers
from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer
from haltnav_agent.rvh.http_scorer import OpenAIVisionScorer
from haltnav_agent.rvh.people_scorer import PeopleClutterScorer


def test_names_build_scorers() -> None:
    assert set(SCORERS) == {"depth", "people", "vlm", "openai", "halting_head", "lora_vlm"}
    assert isinstance(make_scorer("depth", robot_width_m=0.7), DepthGeometryScorer)
    assert isinstance(make_scorer("people", detector=None), PeopleClutterScorer)
    s = make_scorer("openai", model="m", base_url="http://127.0.0.1:1/v1")
    assert isinstance(s, OpenAIVisionScorer)
    assert [x.name for x in make_scorers("depth, people")] == ["depth", "people"]


def test_monitor_takes_scorer_names() -> None:
    m = make_monitor("full", scorer="depth,people")
    assert isinstance(m, HaltingMonitor) and [s.name for s in m.scorers] == ["depth", "people"]


def test_errors() -> None:
    with pytest.raises(UserError, match="unknown scorer 'yolo'; choose one of depth, people"):
        make_scorer("yolo")
    with pytest.raises(UserError, match="bad arguments for scorer 'depth'"):
        make_scorer("depth", width=3)
    with pytest.raises(UserError, match="no scorer named"):
        make_scorers(" , ")


def test_importing_rvh_loads_no_heavy_module() -> None:
    code = (
        "import sys, haltnav_agent.rvh; "
        "print(sorted(m for m in ('cv2', 'torch', 'transformers') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_scorer_keeps_the_protocols_score_signature() -> None:
    # The scorers spell the protocol's signature with the shared image aliases of
    # haltnav_agent.types; a drifted name, order or annotation breaks the monitor's positional call.
    import inspect

    from haltnav_agent.protocols import Scorer
    from haltnav_agent.rvh.head_scorer import HaltingHeadScorer
    from haltnav_agent.rvh.lora_scorer import LoraHaltingModel
    from haltnav_agent.rvh.vlm_scorer import VLMScorer
    from haltnav_agent.testing import ScriptedScorer

    want = inspect.signature(Scorer.score)
    assert str(want) == (
        "(self, rgb: 'RGBImage', depth: 'DepthImage | None', snippet: 'Snippet', pose: 'Pose')"
        " -> 'TraversabilityScore'"
    )
    for cls in (
        DepthGeometryScorer,
        PeopleClutterScorer,
        OpenAIVisionScorer,
        VLMScorer,
        HaltingHeadScorer,
        LoraHaltingModel,
        ScriptedScorer,
    ):
        assert inspect.signature(cls.score) == want, cls.__name__
