"""The part registry: names, module:attr targets, entry points, lazy imports, clear errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.registry import (
    LLMS,
    POLICIES,
    REGISTRIES,
    SCORERS,
    Registry,
    is_target,
    load_target,
)
from haltnav_agent.testing import ScriptedPolicy, ScriptedScorer


def _dist_info(root: Path, group: str, lines: str) -> None:
    info = root / "regtest_plugin-0.1.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: regtest-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n{lines}\n")


def test_every_builtin_target_is_a_target_and_groups_follow_the_keys() -> None:
    for key, reg in REGISTRIES.items():
        assert reg.group == f"haltnav_agent.{key}"
        assert reg.names() and all(is_target(t) for t in reg.values())
    assert SCORERS.names()[:2] == ("depth", "people")
    assert {"halting_head", "lora_vlm"} <= set(SCORERS)
    assert POLICIES["http"].endswith(":HttpPolicy")


def test_is_target() -> None:
    assert is_target("pkg.mod:Attr") and is_target("pkg:a.b")
    assert not is_target("depth") and not is_target("http://127.0.0.1:8000")
    assert not is_target(":x") and not is_target("pkg:")


def test_register_build_and_errors() -> None:
    reg = Registry("thing", "haltnav_agent.regtest_things", {}, requires=("score",))
    reg.register("scripted", "haltnav_agent.testing:ScriptedScorer")
    built = reg.build("scripted", [0.3], name="mine")
    assert isinstance(built, ScriptedScorer) and built.name == "mine"
    assert reg.part("scripted").origin == "registered"
    with pytest.raises(UserError, match="already registered"):
        reg.register("scripted", "haltnav_agent.testing:ScriptedScorer")
    with pytest.raises(UserError, match="must be 'module:attr'"):
        reg.register("x", "ScriptedScorer")
    with pytest.raises(UserError, match=r"unknown thing 'nope'; choose one of scripted \(or"):
        reg.build("nope")
    with pytest.raises(UserError, match="bad arguments for thing 'scripted'"):
        reg.build("scripted", [0.3], colour="red")
    with pytest.raises(UserError, match="built ScriptedPolicy, which has no score"):
        reg.build("haltnav_agent.testing:ScriptedPolicy", [0])
    reg.unregister("scripted")
    assert "scripted" not in reg


def test_optional_arguments_go_only_to_factories_that_name_them() -> None:
    pol = POLICIES.build("haltnav_agent.testing:ScriptedPolicy", [1], optional={"seed": 3})
    assert isinstance(pol, ScriptedPolicy)  # ScriptedPolicy takes no seed: not passed
    builtin = POLICIES.build("builtin", optional={"seed": 5})
    assert builtin.seed == 5
    route = LLMS.build("route", optional={"map": None, "seed": 1})
    assert route.map is None


def test_builtin_names_win_over_plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _dist_info(
        tmp_path,
        "haltnav_agent.scorers",
        "depth = haltnav_agent.testing:ScriptedScorer\nmine = haltnav_agent.testing:ScriptedScorer",
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert SCORERS["depth"].endswith(":DepthGeometryScorer")
    part = SCORERS.part("mine")
    assert part.origin == "entry_point" and part.distribution == "regtest-plugin"
    assert SCORERS.names()[-1] == "mine"


def test_load_target_errors() -> None:
    with pytest.raises(UserError, match="cannot import 'no_such_pkg.x'"):
        load_target("no_such_pkg.x:Thing")
    with pytest.raises(UserError, match="has no attribute 'Nope'"):
        load_target("haltnav_agent.testing:Nope")
    with pytest.raises(UserError, match="must look like"):
        load_target("haltnav_agent.testing:")


def test_listing_every_part_imports_none_of_them(tmp_path: Path) -> None:
    # A plugin module that would record its import: listing and describing it must not.
    (tmp_path / "regtest_heavy.py").write_text(
        "import sys\nsys.modules['regtest_heavy_imported'] = sys.modules[__name__]\n"
        "class Scorer:\n    name = 'heavy'\n"
    )
    _dist_info(tmp_path, "haltnav_agent.scorers", "heavy = regtest_heavy:Scorer")
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); from haltnav_agent.registry import "
        "REGISTRIES, SCORERS; [(r.names(), [r.part(n) for n in r]) for r in REGISTRIES.values()]; "
        "assert 'heavy' in SCORERS; "
        "loaded = {'torch', 'transformers', 'cv2', 'pybullet', 'regtest_heavy_imported'}; "
        "loaded &= set(sys.modules); assert not loaded, loaded; "
        "SCORERS.load('heavy'); assert 'regtest_heavy_imported' in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True, timeout=60)


# ---- a third-party plugin, declared through entry points only --------------------------------

PLUGIN = '''
"""A third party's haltnav parts: one LLM backend, one local policy, one scorer."""
import os

from haltnav_agent.agent.llm.route_following import RouteFollowingLLM
from haltnav_agent.executor.policies.builtin import BuiltinPolicy
from haltnav_agent.types import TraversabilityScore


def _log(what):
    with open(os.environ["REGTEST_PLUGIN_LOG"], "a") as f:
        f.write(what + "\\n")


class LoggingRouteLLM(RouteFollowingLLM):
    """The route-following dispatcher, logging each turn."""

    def complete(self, messages, tools, settings=None):
        _log("llm")
        return super().complete(messages, tools, settings)


class CautiousPolicy:
    """The built-in policy, logging each step."""

    def __init__(self, seed=None):
        self.inner = BuiltinPolicy(seed=seed)
        _log(f"policy seed={seed}")

    def reset(self, instruction):
        self.inner.reset(instruction)

    def act(self, observation, snippet):
        _log("act")
        return self.inner.act(observation, snippet)


class ClearScorer:
    """Sees every way as clear (a never-halting baseline)."""

    name = "clear"

    def __init__(self, confidence=1.0):
        self.confidence = confidence

    def score(self, rgb, depth, snippet, pose):
        _log(f"score {self.confidence}")
        return TraversabilityScore(self.confidence, "looks clear", self.name)
'''

ENTRY_POINTS = """
[haltnav_agent.llms]
logroute = regtest_parts:LoggingRouteLLM

[haltnav_agent.policies]
cautious = regtest_parts:CautiousPolicy

[haltnav_agent.scorers]
clear = regtest_parts:ClearScorer
"""


@pytest.fixture
def plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A plugin folder (module + dist-info) on sys.path; returns its log file."""
    root = tmp_path / "site"
    root.mkdir()
    (root / "regtest_parts.py").write_text(PLUGIN)
    info = root / "regtest_parts-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: regtest-parts\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    log = tmp_path / "plugin.log"
    monkeypatch.syspath_prepend(str(root))
    monkeypatch.setenv("REGTEST_PLUGIN_LOG", str(log))
    yield log
    sys.modules.pop("regtest_parts", None)


def test_plugin_parts_run_an_episode_through_the_public_api(plugin: Path) -> None:
    from haltnav_agent.agent.compose import build_sim_session
    from haltnav_agent.rvh.monitor import HaltingMonitor

    assert {"logroute"} <= set(LLMS) and "cautious" in POLICIES and "clear" in SCORERS
    s = build_sim_session(
        "home_apartment", llm="logroute", policy="cautious", seed=4, scorer="clear",
        scorer_options={"confidence": 0.9},
    )  # fmt: skip
    assert isinstance(s.navigator.monitor, HaltingMonitor)
    assert [sc.name for sc in s.navigator.monitor.scorers] == ["clear"]
    ep = s.navigator.run("fridge", start="study")
    assert ep.success
    lines = plugin.read_text().splitlines()
    assert lines[0] == "policy seed=4" and "llm" in lines and "act" in lines
    assert "score 0.9" in lines


def test_plugin_parts_are_choices_of_the_cli(plugin: Path) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    run = [sys.executable, "-m", "haltnav_agent"]
    helped = subprocess.run([*run, "run", "--help"], env=env, capture_output=True, text=True)
    assert "logroute" in helped.stdout and "clear" in helped.stdout
    out = subprocess.run(
        [*run, "run", "home_apartment", "--goal", "fridge", "--from", "study", "--llm",
         "logroute", "--policy", "cautious", "--scorer", "clear", "--scorer-arg",
         "confidence=0.8", "--json"],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["success"]
    lines = plugin.read_text().splitlines()
    assert lines[0] == "policy seed=0" and {"llm", "act", "score 0.8"} <= set(lines)
    bad = subprocess.run(
        [*run, "run", "home_apartment", "--goal", "fridge", "--scorer", "clearer"],
        env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2 and "'clear'" in bad.stderr
