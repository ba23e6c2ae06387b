"""The exit-status table of ``haltnav`` (``commands/common.py``), command by command."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from haltnav_agent.cli import cli
from haltnav_agent.commands.common import (
    EXIT_FAILED,
    EXIT_NO_ROUTE,
    EXIT_OK,
    episode_exit_code,
)
from tests.osm_support import area_tags, box, node, osm, passage_tags, way


@pytest.fixture
def two_wings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Rooms A|B and C|D, each pair joined by a door, with no way from one pair to the other."""
    monkeypatch.setenv("HALTNAV_CACHE", str(tmp_path / "cache"))
    parts = [node("-1", 0, 0, "root='true'")]
    for k, (name, x0) in enumerate((("A", 0), ("B", 4), ("C", 20), ("D", 24))):
        nodes, ring = box(f"-{k + 1}0", x0, 0, x0 + 4, 4)
        parts += [*nodes, way(f"-{k + 1}00", ring, area_tags(name, "1"))]
    for k, (a, b, x) in enumerate((("-100", "-200", 4), ("-300", "-400", 24))):
        u, v = f"-{k + 5}1", f"-{k + 5}2"
        parts += [node(u, x, 1.5), node(v, x, 2.5)]
        parts.append(way(f"-{k + 5}00", [u, v], passage_tags(a, b, "1")))
    path = tmp_path / "two_wings.osm"
    path.write_text(osm(*parts))
    return path


@pytest.mark.parametrize(
    "args",
    [
        ["plan", "{map}", "--from", "A", "--to", "C"],
        ["sim", "drive", "{map}", "--from", "A", "--to", "C"],
        ["render", "{map}", "--from", "A", "--to", "C", "-o", "{tmp}/r.png"],
        ["run", "{map}", "--from", "A", "--goal", "C", "--json"],
    ],
    ids=["plan", "sim-drive", "render", "run"],
)
def test_no_route_exits_3_in_every_command(
    two_wings: Path, tmp_path: Path, args: list[str]
) -> None:
    argv = [a.format(map=two_wings, tmp=tmp_path) for a in args]
    res = CliRunner().invoke(cli, argv)
    assert res.exit_code == EXIT_NO_ROUTE == 3, res.output
    assert "no route" in res.output.lower() or '"no_route"' in res.output, res.output
    # The same map and places with a route between them: the commands succeed.
    reachable = [("B" if a == "C" else a) for a in argv]
    assert CliRunner().invoke(cli, reachable).exit_code == EXIT_OK


def test_episode_exit_codes() -> None:
    assert episode_exit_code("succeeded") == EXIT_OK
    assert episode_exit_code("no_route") == EXIT_NO_ROUTE
    for status in ("failed", "step_budget", "unresolved_goal", "cancelled"):
        assert episode_exit_code(status) == EXIT_FAILED


def test_help_ends_with_the_exit_status_table() -> None:
    res = CliRunner().invoke(cli, ["--help"])
    assert res.exit_code == 0
    table = res.output[res.output.index("Exit status") :]
    assert "  3  no route (plan, sim drive" in table
    assert [line.split()[0] for line in table.splitlines()[1:]] == ["0", "1", "2", "3", "4"]
