"""The benchmark's task format: one physical task per JSON line, expanded into episodes.

A task fixes a map, a start pose, a goal (area, object and point), its instructions (L0 step by
step, L1 landmarks, L2 goal only, and L2p, L2 as a person asks; task files made before L2p have
three) and the obstacle of its O setting. An *episode* is a task run
at one instruction level in one setting (B: the world as the map says; O: with the obstacle).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, ValidationError

from haltnav_agent.errors import UserError
from haltnav_agent.outputs import write_text
from haltnav_agent.resources import bundled_maps, maps_dir

__all__ = [
    "LEVELS",
    "SETTINGS",
    "BenchTask",
    "EpisodeSpec",
    "ObstacleSpec",
    "check_task_maps",
    "expand_episodes",
    "load_tasks",
    "map_reference",
    "save_tasks",
]

Level = Literal["L0", "L1", "L2", "L2p"]
Setting = Literal["B", "O"]
LEVELS: tuple[Level, ...] = ("L0", "L1", "L2", "L2p")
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
        map: A bundled map name, or the map file's path relative to the task file's folder
            (:func:`load_tasks` turns it into a path that opens from anywhere).
        map_hash: The map's ``content_hash`` when the tasks were made; ``bench`` refuses a map
            whose geometry has changed since (the start poses and routes may no longer fit).
        difficulty: ``easy`` (the adjacent room), ``medium`` (several rooms away).
        start: ``[x, y, level, yaw]``.
        start_area: The start area id.
        goal_area: The goal area id.
        goal_object: The goal object, if the goal is an object.
        goal_object_point: ``[x, y, level]`` of that object in the simulated world (its map node,
            or where the simulator places a tag-only object), if any.
        goal_point: ``[x, y, level]`` the metrics measure distance to.
        instructions: ``L0``, ``L1``, ``L2`` and ``L2p`` texts (``L2p`` may be missing).
        obstacle: The O setting's obstacle (a door on the shortest route whose closing leaves a
            detour); ``None`` when the task has no O variant.
        route_areas: The shortest route's areas at generation time (for reports).
        route_cost_m: The planner's route cost in the B setting at generation.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    task_id: str
    map: str
    map_hash: str | None = None
    difficulty: Literal["easy", "medium"]
    start: tuple[float, float, str | None, float]
    start_area: str
    goal_area: str
    goal_object: str | None = None
    goal_object_point: tuple[float, float, str | None] | None = None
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


def map_reference(map_file: str | Path, task_file: str | Path) -> str:
    """How a task file records a map file: its path relative to the task file's folder.

    A map on another drive than the task file (Windows) is recorded by its absolute path.
    """
    target = Path(map_file).resolve()
    try:
        return Path(os.path.relpath(target, Path(task_file).resolve().parent)).as_posix()
    except ValueError:
        return str(target)


def _is_bundled_name(ref: str) -> bool:
    return "/" not in ref and "\\" not in ref and (maps_dir() / f"{ref}.osm").is_file()


def _resolve_map(ref: str, base: Path) -> str | None:
    """A map reference as an opening path (or a bundled name); None when neither exists."""
    p = Path(ref)
    cand = p if p.is_absolute() else base / p
    if cand.is_file():
        return str(cand.resolve())
    if _is_bundled_name(ref) or (p.suffix == ".osm" and _is_bundled_name(p.stem)):
        return p.stem
    return None


def load_tasks(path: str | Path, *, maps_dir: str | Path | None = None) -> list[BenchTask]:
    """Read a JSON Lines task file; each task's map is resolved against the file's folder.

    ``maps_dir``, where given, is the folder maps are resolved against instead (a task file
    shipped apart from its maps).

    Raises:
        UserError: The file is missing, a line is not a valid task (its number is named), or
            a task's map is neither a file relative to the task file nor a bundled map.
    """
    p = Path(path)
    if not p.is_file():
        raise UserError(f"task file {p} does not exist")
    base = Path(maps_dir).resolve() if maps_dir is not None else p.resolve().parent
    resolved: dict[str, str | None] = {}
    tasks: list[BenchTask] = []
    for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            task = BenchTask.model_validate(json.loads(line))
        except (json.JSONDecodeError, ValidationError) as exc:
            raise UserError(f"{p}, line {i}: not a valid task: {exc}") from None
        if task.map not in resolved:
            resolved[task.map] = _resolve_map(task.map, base)
        where = resolved[task.map]
        if where is None:
            where_from = "the maps folder" if maps_dir is not None else "the task file"
            names = ", ".join(m.stem for m in bundled_maps()) or "none"
            raise UserError(
                f"{p}, line {i}: task {task.task_id!r}: its map {task.map!r} is neither a file "
                f"relative to {where_from} (no {base / task.map}) nor a bundled map ({names}); "
                f"put the map there, or make the tasks again with "
                f"`haltnav bench-tasks MAP --out {p}`"
            )
        tasks.append(task if where == task.map else task.model_copy(update={"map": where}))
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise UserError(f"{p}: task id {dup!r} appears more than once")
    return tasks


def check_task_maps(
    tasks: Sequence[BenchTask], source: str | Path, *, accept_changed: bool = False
) -> tuple[str, ...]:
    """Check each task map against the content hash its tasks recorded.

    Args:
        tasks: Tasks as :func:`load_tasks` returns them (maps resolved).
        source: The task file, for messages.
        accept_changed: Run tasks on a changed map anyway (a note says so) instead of refusing.

    Returns:
        Notes for a person: maps that changed (when accepted), maps without a recorded hash.

    Raises:
        UserError: A map's geometry changed since its tasks were made (unless accepted).
    """
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    notes: list[str] = []
    recorded: dict[str, set[str | None]] = {}
    for t in tasks:
        recorded.setdefault(t.map, set()).add(t.map_hash)
    for ref, hashes in recorded.items():
        wanted = sorted(h for h in hashes if h is not None)
        if not wanted:
            continue  # tasks made before maps were hashed (the built-in suite's bundled maps)
        now = load_map(bundled_map(ref)).content_hash
        if all(h == now for h in wanted):
            continue
        msg = (
            f"{source}: the map {ref} has changed since its tasks were made (content hash "
            f"{', '.join(wanted)} then, {now} now): start poses, goals and obstacles may no "
            f"longer fit it"
        )
        if not accept_changed:
            raise UserError(
                msg + "; make the tasks again with `haltnav bench-tasks`, or pass "
                "--accept-changed-maps to run them anyway"
            )
        notes.append(msg + "; run anyway (--accept-changed-maps)")
    return tuple(notes)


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
    """Every (method, task, level, setting) episode; O only for tasks with an obstacle.

    A level a task has no instruction for (L2p in task files made before it) is left out.
    """
    lv = [lvl for lvl in LEVELS if lvl in set(levels)]
    st = [s for s in SETTINGS if s in set(settings)]
    tl = list(tasks)
    for method in methods:
        for t in tl:
            for level in lv:
                if level not in t.instructions:
                    continue
                for setting in st:
                    if setting == "O" and t.obstacle is None:
                        continue
                    yield EpisodeSpec(
                        task=t, level=level, setting=setting, method=method, seed=seed
                    )
