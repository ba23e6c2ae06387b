"""Snippet phrasing: both voices render from prompts/snippet.txt."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.model import Area, Passage
from haltnav_agent.osmag.phrasing import phrase_leg, snippet_templates
from haltnav_agent.resources import prompts_dir


def _area(aid: str, name: str | None, area_type: str = "room", level: str = "1") -> Area:
    return Area(aid, name, level, area_type, ((0, 0), (1, 0), (1, 1)), ())  # type: ignore[arg-type]


KITCHEN = _area("k", "kitchen")
HALL = _area("h", "E1-F1-COR-01")
STAIRS = _area("s", "ST-1", "stairs")
STAIRS_UP = _area("s2", "ST-1", "stairs", level="2")
DOOR = Passage("d", ("k", "h"), ("n0", "n1"), ((0.0, 0.0), (0.9, 0.0)), "1")


@pytest.mark.parametrize(
    ("args", "kwargs", "text"),
    [
        (("passage", KITCHEN, HALL), {"passage": DOOR},
         "Leave the kitchen through the door to corridor E1-F1-COR-01."),
        (("passage", STAIRS, STAIRS_UP), {"level_change": ("1", "2")},
         "Take the stairs to level 2."),
        (("passage", STAIRS, KITCHEN), {"level_change": ("2", "1")},
         "Take the stairs to level 1, then leave staircase ST-1 through the door to the kitchen."),
        (("goal", KITCHEN, KITCHEN), {"goal_object": "fridge"}, "Go to the fridge in the kitchen."),
        (("goal", KITCHEN, KITCHEN), {"goal_point": (1.04, 5.0)},
         "Go to the point (1.0, 5.0) in the kitchen."),
        (("goal", HALL, HALL), {}, "Go to the middle of corridor E1-F1-COR-01 and stop."),
    ],
)  # fmt: skip
def test_planner_wording(args: tuple, kwargs: dict, text: str) -> None:  # type: ignore[type-arg]
    assert phrase_leg(*args, **kwargs) == text


def test_planner_wording_comes_from_the_template_file(tmp_path: Path) -> None:
    folder = tmp_path / "prompts"
    shutil.copytree(prompts_dir(), folder)
    path = folder / "snippet.txt"
    path.write_text(
        path.read_text(encoding="utf-8").replace(
            "route_door = Leave $from", "route_door = Exit $from"
        ),
        encoding="utf-8",
    )
    assert snippet_templates(folder)["route_door"].startswith("Exit $from")
    text = phrase_leg("passage", KITCHEN, HALL, passage=DOOR, directory=folder)
    assert text == "Exit the kitchen through the door to corridor E1-F1-COR-01."


def test_a_template_missing_a_value_names_it(tmp_path: Path) -> None:
    folder = tmp_path / "prompts"
    shutil.copytree(prompts_dir(), folder)
    path = folder / "snippet.txt"
    path.write_text(
        path.read_text(encoding="utf-8").replace("in $to.\n", "in $room.\n", 1), encoding="utf-8"
    )
    with pytest.raises(UserError, match=r"route_to_object needs a value for \$room"):
        phrase_leg("goal", KITCHEN, KITCHEN, goal_object="fridge", directory=folder)


# ---- the dispatcher's voice over a real two-floor map -------------------------------------


@pytest.fixture(scope="module")
def townhouse():  # type: ignore[no-untyped-def]
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    return load_map(bundled_map("home_townhouse"))


def test_a_change_of_floor_says_up_or_down_and_the_level(townhouse) -> None:
    from haltnav_agent.osmag.model import level_sort_key
    from haltnav_agent.osmag.phrasing import phrase_snippet

    m = townhouse
    between = [p for p in m.passages.values() if len({m.areas[a].level for a in p.areas}) == 2]
    assert between
    for p in between:
        low, high = sorted(p.areas, key=lambda a: level_sort_key(m.areas[a].level))
        up = phrase_snippet(m, low, p)
        down = phrase_snippet(m, high, p)
        assert up == f"Take the stairs up to level {m.areas[high].level}."
        assert down == f"Take the stairs down to level {m.areas[low].level}."
        # Never "Go from the ST-1 to the ST-1": the shaft has one name on both floors.
        assert m.areas[low].label not in up + down


def test_an_object_goal_stays_in_every_snippet(townhouse) -> None:
    from haltnav_agent.osmag.phrasing import phrase_snippet

    m = townhouse
    for p in list(m.passages.values())[:6]:
        text = phrase_snippet(m, p.areas[0], p, target="toilet")
        assert text.endswith(", on the way to the toilet.") and ".," not in text
    last = phrase_snippet(m, m.leaf_ids[0], None, to_area=m.leaf_ids[0], target="toilet")
    assert "toilet" in last
