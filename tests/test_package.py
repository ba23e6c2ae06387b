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
