"""The part registry: names, module:attr targets, entry points, lazy imports, clear errors."""

from __future__ import annotations

import subprocess
import sys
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
