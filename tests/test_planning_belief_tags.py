from __future__ import annotations

import time
from pathlib import Path

import pytest

from haltnav_agent.errors import MapError
from haltnav_agent.osmag.parse import load_map, parse_osm
from haltnav_agent.osmag.text import render_subgraph
from haltnav_agent.planning import Planner
from haltnav_agent.planning.belief_tags import belief_from_map, write_belief_map
from haltnav_agent.resources import bundled_map

HALLWAY, KITCHEN, BATHROOM = "-200002", "-200004", "-200007"


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Planner:
    cache = tmp_path_factory.mktemp("cache")
    return Planner(load_map(bundled_map("home_apartment")), cache_dir=cache)


def test_write_back_restores_every_entry_and_the_text_shows_them(
    home: Planner, tmp_path: Path
) -> None:
    t = time.time()
    home.reset_belief(record=False)
    home.invalidate_passage("-200014", "depth: blocked 2.8 m ahead", at=t - 720, source="halt")
    home.block_pair(HALLWAY, "-200011", "-200013", "boxes", at=t - 300, source="collision")
    home.block_area(KITCHEN, "wet floor", at=t - 60)
    home.belief.see_object("red mug", BATHROOM, 1.25, -0.5, 1, evidence="yolo 0.91", confidence=0.9)
    home.restore_passage("-200016", "passed", at=t - 30, source="halt")
    home.block_pair(HALLWAY, "-200009", "-200010", "cart", at=t - 50)
    home.restore_pair(HALLWAY, "-200010", "-200009", "cart gone", at=t - 40)
    out = tmp_path / "out.osm"
    write_belief_map(home.map, home.belief, out)

    back = load_map(out)
    assert back.content_hash == home.map.content_hash  # the geometry is the same map
    restored = Planner(back, cache_dir=tmp_path).belief
    assert restored.entries() == home.belief.entries()  # kinds, sources, times, confidences
    assert back.passages["-200014"].closed and not back.passages["-200016"].closed
    # Writing the re-loaded map again gives the same file: tags are replaced, not piled up.
    again = tmp_path / "again.osm"
    write_belief_map(back, restored, again)
    assert again.read_bytes() == out.read_bytes()

    text = render_subgraph(back, HALLWAY, 1, belief=restored.entries(), now=t).text
    assert "-200014: hallway<->master_bedroom 0.9m CLOSED (closed 12 min ago, visual halt)" in text
    assert (
        "- kitchen room L1 [fridge, stove, sink, dishwasher] BLOCKED (blocked 1 min ago, operator)"
        in text
    )
    assert "- hallway: -200011~-200013 (blocked 5 min ago, collision)" in text
    assert "-200009~-200010" not in text  # cleared
    assert "- red mug bathroom (1.2, -0.5) (seen just now, object detector)" in text


def test_the_map_prior_gives_way_to_written_evidence(home: Planner, tmp_path: Path) -> None:
    home.reset_belief(record=False)
    home.restore_passage("-200014", "passed", source="halt")
    out = tmp_path / "open.osm"
    write_belief_map(home.map, home.belief, out)
    xml = out.read_text().replace(
        "<tag k='osmAG:type' v='passage' />",
        "<tag k='osmAG:type' v='passage' />\n    <tag k='osmAG:passage_status' v='closed' />",
        1,
    )
    closed_too = parse_osm(xml.encode())
    pl = Planner(closed_too, cache_dir=tmp_path)
    first = next(iter(closed_too.passages))
    # The file says closed; only the written evidence (if any) overrides it, per passage.
    assert ("-200014" in pl.belief.closed) is False
    assert (first in pl.belief.closed) is (first != "-200014")


def test_a_bad_belief_tag_names_its_element(home: Planner, tmp_path: Path) -> None:
    home.reset_belief(record=False)
    home.invalidate_passage("-200014", "x")
    out = tmp_path / "bad.osm"
    write_belief_map(home.map, home.belief, out)
    text = out.read_text()
    start = text.index("haltnav:belief:passage_closed' v='") + len(
        "haltnav:belief:passage_closed' v='"
    )
    broken = text[:start] + "{oops" + text[text.index("'", start) :]
    with pytest.raises(MapError, match="bad belief tag") as info:
        belief_from_map(parse_osm(broken.encode()))
    assert info.value.element_id == "-200014"
