"""The benchmark's task format: one physical task per JSON line, expanded into episodes.

A task fixes a map, a start pose, a goal (area, object and point), three instructions (L0 step by
step, L1 landmarks, L2 goal only) and the obstacle of its O setting. An *episode* is a task run
at one instruction level in one setting (B: the world as the map says; O: with the obstacle).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, ValidationError

from haltnav_agent.errors import UserError
from haltnav_agent.outputs import write_text

__all__ = [
    "LEVELS",
    "SETTINGS",
    "BenchTask",
    "EpisodeSpec",
    "ObstacleSpec",
    "expand_episodes",
    "load_tasks",
    "save_tasks",
]

Level = Literal["L0", "L1", "L2"]
Setting = Literal["B", "O"]
LEVELS: tuple[Level, ...] = ("L0", "L1", "L2")
SETTINGS: tuple[Setting, ...] = ("B", "O")


class ObstacleSpec(BaseModel):
    """What blocks the way in the O setting.

    Attributes:
        kind: ``door`` (a closed door in the passage), ``box``, ``people`` or ``wet_floor_sign``
            (placed in the passage's doorway, blocking it).
        passage: The passage blocked.
        area: The area the obstacle stands in (for kinds other than ``door``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Literal["door", "box", "people", "wet_floor_sign"] = "door"
    passage: str
    area: str | None = None


class BenchTask(BaseModel):
    """One physical task.

    Attributes:
        task_id: Unique in the suite.
        map: A bundled map name or a path.
        difficulty: ``easy`` (the adjacent room), ``medium`` (several rooms away).
        start: ``[x, y, level, yaw]``.
        start_area: The start area id.
        goal_area: The goal area id.
        goal_object: The goal object, if the goal is an object.
        goal_point: ``[x, y, level]`` the metrics measure distance to.
        instructions: ``L0``, ``L1`` and ``L2`` texts.
        obstacle: The O setting's obstacle (a door on the shortest route whose closing leaves a
            detour); ``None`` when the task has no O variant.
        route_areas: The shortest route's areas at generation time (for reports).
        route_cost_m: The planner's route cost in the B setting at generation.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    task_id: str
    map: str
    difficulty: Literal["easy", "medium"]
    start: tuple[float, float, str | None, float]
    start_area: str
    goal_area: str
    goal_object: str | None = None
    goal_point: tuple[float, float, str | None]
    instructions: dict[str, str]
    obstacle: ObstacleSpec | None = None
    route_areas: tuple[str, ...] = ()
    route_cost_m: float | None = None


class EpisodeSpec(BaseModel):
    """One episode: a task at a level in a setting, run by a method."""

    model_config = ConfigDict(frozen=True)

    task: BenchTask
    level: Level
    setting: Setting
    method: str
    seed: int = 0

    @property
    def key(self) -> str:
        """A stable id: method/task/level/setting."""
        return f"{self.method}/{self.task.task_id}/{self.level}/{self.setting}"

    @property
    def instruction(self) -> str:
        """The instruction for this level."""
        return self.task.instructions[self.level]


def load_tasks(path: str | Path) -> list[BenchTask]:
    """Read a JSON Lines task file.

    Raises:
        UserError: The file is missing, or a line is not a valid task (its number is named).
    """
    p = Path(path)
    if not p.is_file():
        raise UserError(f"task file {p} does not exist")
    tasks: list[BenchTask] = []
    for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            tasks.append(BenchTask.model_validate(json.loads(line)))
        except (json.JSONDecodeError, ValidationError) as exc:
            raise UserError(f"{p}, line {i}: not a valid task: {exc}") from None
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise UserError(f"{p}: task id {dup!r} appears more than once")
    return tasks


def save_tasks(tasks: Iterable[BenchTask], path: str | Path) -> Path:
    """Write tasks as JSON Lines (one compact object per line); missing folders are made.

    Raises:
        OutputError: The file cannot be written (a file that was there is kept).
    """
    p = Path(path)
    write_text(p, "".join(t.model_dump_json() + "\n" for t in tasks))
    return p


def expand_episodes(
    tasks: Iterable[BenchTask],
    methods: Iterable[str],
    levels: Iterable[str] = LEVELS,
    settings: Iterable[str] = SETTINGS,
    *,
    seed: int = 0,
) -> Iterator[EpisodeSpec]:
    """Every (method, task, level, setting) episode; O only for tasks with an obstacle."""
    lv = [lvl for lvl in LEVELS if lvl in set(levels)]
    st = [s for s in SETTINGS if s in set(settings)]
    tl = list(tasks)
    for method in methods:
        for t in tl:
            for level in lv:
                for setting in st:
                    if setting == "O" and t.obstacle is None:
                        continue
                    yield EpisodeSpec(
                        task=t, level=level, setting=setting, method=method, seed=seed
                    )
