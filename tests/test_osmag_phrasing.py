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
