"""The package facade: light to import, the main entry points on first use."""

from __future__ import annotations

import subprocess
import sys

import pytest

import haltnav_agent


def test_importing_the_package_loads_no_facade_module() -> None:
    code = (
        "import sys, haltnav_agent; "
        "print(sorted(m for m in sys.modules if m.startswith(('haltnav_agent.agent', "
        "'haltnav_agent.embed', 'haltnav_agent.planning', 'pydantic', 'shapely', 'cv2'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_facade_names_resolve_to_their_homes() -> None:
    from haltnav_agent.agent.compose import build_sim_session
    from haltnav_agent.agent.navigator import Navigator, NavigatorConfig
    from haltnav_agent.embed.session import NavSession

    assert haltnav_agent.Navigator is Navigator
    assert haltnav_agent.NavigatorConfig is NavigatorConfig
    assert haltnav_agent.NavSession is NavSession
    assert haltnav_agent.build_sim_session is build_sim_session
    assert set(haltnav_agent.__all__) <= set(dir(haltnav_agent))


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="has no attribute 'Navigatr'"):
        haltnav_agent.Navigatr  # noqa: B018


def test_every_data_file_ships_in_the_wheel() -> None:
    # A file the code loads by package path but pyproject does not declare is missing from an
    # installed wheel (maps/grounding/goals.jsonl was, so `ground --eval default` failed there).
    import fnmatch
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    data = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    declared = data["package-data"]
    homes = {"haltnav_agent.prompts": root / "prompts", "haltnav_agent.maps": root / "maps"}
    missing = []
    for pkg, home in homes.items():
        for f in home.rglob("*"):
            rel = f.relative_to(home).as_posix()
            data_file = f.is_file() and "__pycache__" not in rel and not rel.endswith(".py")
            if data_file and not any(fnmatch.fnmatch(rel, p) for p in declared.get(pkg, [])):
                missing.append(f"{pkg}: {rel}")
    for f in (root / "haltnav_agent").rglob("*"):
        if not f.is_file() or f.suffix in (".py", ".pyc", ".typed") or "__pycache__" in f.parts:
            continue
        pkg_dir = f.parent
        while not (pkg_dir / "__init__.py").exists():
            pkg_dir = pkg_dir.parent
        pkg = ".".join(pkg_dir.relative_to(root).parts)
        rel = f.relative_to(pkg_dir).as_posix()
        if not any(fnmatch.fnmatch(rel, pat) for pat in declared.get(pkg, [])):
            missing.append(f"{pkg}: {rel}")
    assert not missing, missing
