"""One recorded episode for the recording tests: ``haltnav run ... --record --view rerun:``.

The episode is the issue's: office_floor, from office_302 to the coffee machine, with the door
the planner routes through closed in the simulator (so the monitor halts at it and the
dispatcher detours). It runs once per test session (``conftest.py`` loads this module as a
plugin, so the fixture is one for all modules); the MCAP and the ``.rrd`` tests read it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner


@dataclass(frozen=True)
class RecordedRun:
    """The episode's summary, the closed door and the files it wrote."""

    summary: dict[str, Any]
    door: str
    mcap: Path
    rrd: Path
    exit_code: int


@pytest.fixture(scope="session")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> RecordedRun:
    from haltnav_agent.agent.demo import choose_blocked_door
    from haltnav_agent.cli import cli
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.planner import Planner
    from haltnav_agent.resources import bundled_map

    m = load_map(bundled_map("office_floor"))
    door = choose_blocked_door(
        m, Planner(m), m.find_area("office_302").id, m.find_area("kitchenette").id
    )
    out = tmp_path_factory.mktemp("recorded")
    rrd = out / "view" / "episode.rrd"
    result = CliRunner().invoke(
        cli,
        ["run", "office_floor", "--goal", "coffee machine", "--from", "office_302",
         "--obstacle", door, "--record", str(out / "mcap"), "--view", f"rerun:{rrd}",
         "--json"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    return RecordedRun(summary, door, out / "mcap" / "episode-0001.mcap", rrd, result.exit_code)
