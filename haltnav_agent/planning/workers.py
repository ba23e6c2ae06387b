"""Building a map's cost table in worker processes, area by area.

A cold cost table is almost all numpy and Python over independent areas (distance fields, path
descents, rasterisation), so it parallelises by area. Each worker computes whole areas with the
same code as the serial build, and the parent puts them back in the map's area order, so the
table (and its cache file) is byte-identical to a serial build.

Workers are opt-in: ``$HALTNAV_PLAN_WORKERS`` (or ``workers=`` of
:func:`~haltnav_agent.planning.costs.build_costs`) is a count or ``auto`` (the CPUs this process
may use, at most :data:`MAX_AUTO_WORKERS`). Unset means serial: worker processes are started
with ``spawn``, which imports the caller's main module again (a script without an
``if __name__ == "__main__":`` guard would run twice), and each imports the planner, about a
second of CPU that a loaded machine does not win back (tools/bench_first_plan.py --workers).
Small maps are always built serially (:data:`MIN_PARALLEL_WORK`).
"""

from __future__ import annotations

import multiprocessing
import os
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING

from haltnav_agent.errors import UserError

if TYPE_CHECKING:
    from haltnav_agent.osmag.model import OsmAGMap
    from haltnav_agent.planning.costs import AreaCosts
    from haltnav_agent.planning.grid import AreaGrid, GridParams

__all__ = [
    "ENV_PLAN_WORKERS",
    "MAX_AUTO_WORKERS",
    "MIN_PARALLEL_WORK",
    "area_work",
    "build_in_workers",
    "parallel_build",
    "plan_workers",
]

ENV_PLAN_WORKERS = "HALTNAV_PLAN_WORKERS"
MAX_AUTO_WORKERS = 8
# Estimated work (grid cells x distance fields, see area_work) below which a serial build is
# faster than starting workers: about two seconds of serial work on a laptop core.
MIN_PARALLEL_WORK = 8e6


def plan_workers(workers: int | str | None = None) -> int:
    """How many processes build a cost table: ``workers``, else ``$HALTNAV_PLAN_WORKERS``, else 1.

    Raises:
        UserError: Not a positive integer or ``auto``.
    """
    if multiprocessing.parent_process() is not None:
        return 1  # a worker (or a script re-run by spawn in one) never starts workers itself
    what = "workers"
    if workers is None:
        workers = os.environ.get(ENV_PLAN_WORKERS, "").strip() or 1
        what = ENV_PLAN_WORKERS
    if workers == "auto":
        try:
            cpus = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            cpus = os.cpu_count() or 1
        return max(1, min(cpus, MAX_AUTO_WORKERS))
    try:
        n = int(workers)
    except (TypeError, ValueError):
        n = 0
    if n < 1:
        raise UserError(f"{what}={workers!r} is not a positive integer or 'auto'")
    return n


def area_work(m: OsmAGMap, area_id: str, params: GridParams) -> float:
    """Rough cost of one area's table: its bounding box in cells times its distance fields."""
    x0, y0, x1, y1 = m.areas[area_id].bounds
    pad = 2 * (params.margin_cells * params.resolution + params.robot_radius)
    cells = (x1 - x0 + pad) * (y1 - y0 + pad) / (params.resolution * params.resolution)
    return cells * max(len(m.passages_of(area_id)) - 1, 1)


_MAP: OsmAGMap | None = None
_PARAMS: GridParams | None = None


def _init(m: OsmAGMap, params: GridParams) -> None:
    global _MAP, _PARAMS
    _MAP, _PARAMS = m, params


def _compute(area_id: str) -> tuple[str, AreaCosts, AreaGrid] | tuple[str, None, None]:
    from haltnav_agent.planning.costs import compute_area_costs

    assert _MAP is not None and _PARAMS is not None
    try:
        ac, grid = compute_area_costs(_MAP, area_id, _PARAMS)
    except Exception:  # the parent recomputes the area and raises the error itself
        return area_id, None, None
    return area_id, ac, grid


def parallel_build(
    m: OsmAGMap, area_ids: Sequence[str], params: GridParams, workers: int | str | None = None
) -> tuple[dict[str, tuple[AreaCosts, AreaGrid]], int]:
    """The areas computed in worker processes, and how many processes computed them.

    Nothing (and 1) when :func:`plan_workers` says 1, for a single area, below
    :data:`MIN_PARALLEL_WORK`, or when the workers fail (a warning says so).

    Raises:
        UserError: ``workers`` (or ``$HALTNAV_PLAN_WORKERS``) is neither a count nor ``auto``.
    """
    n = min(plan_workers(workers), len(area_ids))
    if n < 2 or sum(area_work(m, a, params) for a in area_ids) < MIN_PARALLEL_WORK:
        return {}, 1
    done = build_in_workers(m, area_ids, params, n)
    return (done, n) if done is not None else ({}, 1)


def build_in_workers(
    m: OsmAGMap, area_ids: Sequence[str], params: GridParams, workers: int
) -> dict[str, tuple[AreaCosts, AreaGrid]] | None:
    """Each area's costs and grid, computed by ``workers`` processes.

    Returns ``None`` (with a warning) when the processes cannot be started or die, so that the
    caller builds serially instead. An area whose computation raises is left out; the caller
    computes it again itself, which raises the same error with its full message.
    """
    order = sorted(area_ids, key=lambda a: -area_work(m, a, params))  # longest first
    ctx = multiprocessing.get_context("spawn")
    out: dict[str, tuple[AreaCosts, AreaGrid]] = {}
    try:
        with ProcessPoolExecutor(
            max_workers=min(workers, len(order)), mp_context=ctx, initializer=_init,
            initargs=(m, params),
        ) as pool:  # fmt: skip
            for aid, ac, grid in pool.map(_compute, order):
                if ac is not None and grid is not None:
                    out[aid] = (ac, grid)
    except (BrokenProcessPool, OSError, RuntimeError) as exc:
        warnings.warn(
            f"cannot build the planner's costs in {workers} worker processes ({exc}); "
            f"building them in this process (set {ENV_PLAN_WORKERS}=1 to skip the attempt)",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
    return out
