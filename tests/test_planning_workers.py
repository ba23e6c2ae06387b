"""Cost tables built in worker processes: the same table, byte for byte, as a serial build."""

from __future__ import annotations

import numpy as np
import pytest

from haltnav_agent.errors import MapError, UserError
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import costs as costs_module
from haltnav_agent.planning import workers as workers_module
from haltnav_agent.planning.costs import build_costs
from haltnav_agent.planning.grid import AreaGrid, GridParams
from haltnav_agent.planning.workers import ENV_PLAN_WORKERS, MAX_AUTO_WORKERS, plan_workers
from haltnav_agent.resources import bundled_map


def test_workers_build_the_same_table(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(workers_module, "MIN_PARALLEL_WORK", 0.0)  # a small map, for speed
    m = load_map(bundled_map("office_floor"))
    serial_grids: dict[str, AreaGrid] = {}
    grids: dict[str, AreaGrid] = {}
    serial = build_costs(m, use_cache=False, workers=1, grids=serial_grids)
    par = build_costs(m, use_cache=False, workers=2, grids=grids)
    assert (serial.workers, par.workers) == (1, 2)
    assert list(par.areas) == list(serial.areas) and par.areas == serial.areas
    params = GridParams()
    encode = costs_module._encode
    assert encode(par.areas, "k", m, params) == encode(serial.areas, "k", m, params)
    assert grids.keys() == serial_grids.keys()
    assert all(np.array_equal(grids[a].free, serial_grids[a].free) for a in grids)


def test_an_area_that_fails_in_a_worker_raises_its_error_here(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(workers_module, "MIN_PARALLEL_WORK", 0.0)
    m = load_map(bundled_map("office_floor"))
    with pytest.raises(MapError, match="over the budget of 2,000"):
        build_costs(m, GridParams(max_cells=2000), use_cache=False, workers=2)


def test_small_maps_are_built_here() -> None:
    m = load_map(bundled_map("home_apartment"))
    assert build_costs(m, use_cache=False, workers=4).workers == 1


def test_worker_count_from_argument_and_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ENV_PLAN_WORKERS, raising=False)
    assert plan_workers() == 1  # the library default: no processes
    monkeypatch.setenv(ENV_PLAN_WORKERS, "3")
    assert plan_workers() == 3 and plan_workers(2) == 2
    monkeypatch.setenv(ENV_PLAN_WORKERS, "auto")
    assert 1 <= plan_workers() <= MAX_AUTO_WORKERS
    for bad in ("0", "-2", "many"):
        monkeypatch.setenv(ENV_PLAN_WORKERS, bad)
        with pytest.raises(UserError, match=f"{ENV_PLAN_WORKERS}='{bad}'"):
            plan_workers()
    with pytest.raises(UserError, match="workers=0"):
        plan_workers(0)
