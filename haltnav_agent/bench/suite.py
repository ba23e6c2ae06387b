"""Which tasks ``--suite`` names: a task file, or the built-in suite with its real buildings.

The built-in suite is two files in the package: ``builtin.jsonl`` over the bundled maps, and
``real.jsonl`` over real university buildings whose maps are not shipped (their licence and size
keep them out of the wheel). Its tasks record each map by file name, found in the real-maps
folder: the one given, else ``$HALTNAV_REAL_MAPS``, else ``../shared/maps/real`` or
``shared/maps/real`` below the working folder (this project's checkout layout). Without the
folder the real-building tasks are left out, and a note says so.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from haltnav_agent.bench.generate import builtin_suite_path, real_suite_path
from haltnav_agent.bench.tasks import BenchTask, check_task_maps, load_tasks
from haltnav_agent.errors import UserError

__all__ = ["REAL_MAPS_ENV", "SUITE_NAMES", "Suite", "load_suite", "real_maps_dir"]

REAL_MAPS_ENV = "HALTNAV_REAL_MAPS"
SUITE_NAMES = ("builtin", "bundled", "real")
_LAYOUT_DIRS = ("../shared/maps/real", "shared/maps/real")


@dataclass(frozen=True)
class Suite:
    """The tasks a suite names.

    Attributes:
        status: ``full`` (every task), ``bundled_only`` (the built-in suite without its real
            buildings: their folder was not found).
        source: What was asked (a suite name or the task file).
        tasks: The tasks, maps resolved and checked.
        real_maps: The real-maps folder the real-building tasks came from, if any.
        notes: Lines for a person (maps that changed, tasks left out).
    """

    status: str
    source: str
    tasks: tuple[BenchTask, ...]
    real_maps: Path | None = None
    notes: tuple[str, ...] = ()


def _real_map_files() -> list[str]:
    refs = (json.loads(line)["map"] for line in real_suite_path().read_text("utf-8").splitlines()
            if line.strip())  # fmt: skip
    return sorted(set(refs))


def real_maps_dir(given: str | Path | None = None) -> Path | None:
    """The folder holding the real buildings' maps; None when it cannot be found.

    Raises:
        UserError: ``given`` (or ``$HALTNAV_REAL_MAPS``) is not a folder holding every real map
            of the suite (the missing files are named).
    """
    asked = given if given is not None else os.environ.get(REAL_MAPS_ENV) or None
    if asked is None:
        found = [Path(d) for d in _LAYOUT_DIRS if Path(d).is_dir()]
        return next((d.resolve() for d in found if _missing(d) == []), None)
    d = Path(asked)
    what = "--real-maps" if given is not None else f"${REAL_MAPS_ENV}"
    if not d.is_dir():
        raise UserError(f"{what} {d}: not a folder; give the folder of the real osmAG maps")
    missing = _missing(d)
    if missing:
        raise UserError(
            f"{what} {d}: the built-in suite's real buildings need {', '.join(missing)} there"
        )
    return d.resolve()


def _missing(d: Path) -> list[str]:
    return [f for f in _real_map_files() if not (d / f).is_file()]


def load_suite(
    suite: str, *, real_maps: str | Path | None = None, accept_changed_maps: bool = False
) -> Suite:
    """Read ``suite`` and check its maps.

    ``suite`` is a JSONL task file or a name: ``builtin`` (the bundled maps' tasks and, where
    their folder is found, the real buildings'), ``bundled`` or ``real`` (one part alone).

    Raises:
        UserError: A bad task file, a map that cannot be found or has changed since its tasks
            were made (unless ``accept_changed_maps``), a bad ``real_maps`` folder.
    """
    if suite not in SUITE_NAMES:
        given = load_tasks(suite)
        checked = check_task_maps(given, suite, accept_changed=accept_changed_maps)
        return Suite("full", suite, tuple(given), None, checked)
    tasks: list[BenchTask] = []
    notes: list[str] = []
    if suite != "real":
        path = builtin_suite_path()
        tasks = load_tasks(path)
        notes += check_task_maps(tasks, path, accept_changed=accept_changed_maps)
    if suite == "bundled":
        return Suite("full", suite, tuple(tasks), None, tuple(notes))
    d = real_maps_dir(real_maps)
    if d is None and suite == "real":
        raise UserError(
            f"--suite real: no real-maps folder; pass --real-maps DIR or set ${REAL_MAPS_ENV} "
            f"to the folder holding {', '.join(_real_map_files())}"
        )
    if d is None:
        notes.append(
            f"the built-in suite's real-building tasks were left out: no real-maps folder "
            f"(pass --real-maps DIR or set ${REAL_MAPS_ENV} to the folder holding "
            f"{', '.join(_real_map_files())})"
        )
        return Suite("bundled_only", suite, tuple(tasks), None, tuple(notes))
    real = load_tasks(real_suite_path(), maps_dir=d)
    notes += check_task_maps(real, real_suite_path(), accept_changed=accept_changed_maps)
    return Suite("full", suite, (*tasks, *real), d, tuple(notes))
