from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from planning_support import MapBuilder, strip_map

from haltnav_agent.errors import PlanningError
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import costs as costs_module
from haltnav_agent.planning.costs import (
    COST_DECIMALS,
    AreaCosts,
    PairPath,
    build_costs,
    cache_key,
    compute_area_costs,
    simplify_polyline,
)
from haltnav_agent.planning.graph import PassageGraph
from haltnav_agent.planning.grid import GridParams
from haltnav_agent.planning.planner import Planner
from haltnav_agent.resources import bundled_map

REPO = Path(__file__).resolve().parents[1]


def _cache_file(tmp: Path) -> Path:
    files = list(tmp.glob("costs-*.jsonl"))
    assert len(files) == 1
    return files[0]


def test_pair_costs_are_metres_and_parallel_doors_count() -> None:
    m = strip_map()
    ac, _ = compute_area_costs(m, "C", GridParams())
    ps = set(ac.passages)
    assert ps == {"ac", "dc", "bc1", "bc2"}
    assert len(ac.pairs) == 6  # every pair, the two doors of B included
    along = ac.get("ac", "bc2")
    assert along is not None and not along.fallback
    # Door midpoints are 9.9 m apart along a straight corridor: the cost is that, plus stepping
    # 0.2 m off the wall line and back at each end.
    assert 9.9 <= along.cost_m <= 10.6
    assert along.polyline[0] == (1.5, 2.0) and along.polyline[-1] == (11.4, 2.0)
    back = ac.get("bc2", "ac")
    assert back is not None and back.cost_m == along.cost_m
    assert back.polyline == along.polyline[::-1]
    parallel = ac.get("bc1", "bc2")
    assert parallel is not None and parallel.cost_m >= math.dist((9.5, 2), (11.4, 2))
    in_b, _ = compute_area_costs(m, "B", GridParams())
    assert in_b.get("bc1", "bc2") is not None  # upstream skipped parallel doors


def test_fallback_where_the_grid_has_no_path() -> None:
    mb = MapBuilder()
    # A 0.3 m wide sliver: after inflation nothing but the door discs is free.
    mb.area("E", [(0, 0), (0.3, 0), (0.3, 3), (0, 3)], kind="elevator")
    mb.area("L", [(-2, 0), (0, 0), (0, 3), (-2, 3)]).area("R", [(0.3, 0), (2, 0), (2, 3), (0.3, 3)])
    mb.door("l", "L", "E", (0, 0.2), (0, 0.5)).door("r", "E", "R", (0.3, 2.5), (0.3, 2.8))
    m = mb.build()
    ac, _ = compute_area_costs(m, "E", GridParams(door_disc_m=0.1, robot_radius=0.3))
    p = ac.get("l", "r")
    assert p is not None and p.fallback
    assert p.cost_m == pytest.approx(math.dist((0, 0.35), (0.3, 2.65)), abs=5e-4)  # whole mm


def test_vertical_pairs_use_the_level_gap() -> None:
    mb = MapBuilder()
    mb.area("S1", [(0, 0), (3, 0), (3, 3), (0, 3)], level="1", kind="stairs")
    mb.area("H1", [(3, 0), (6, 0), (6, 3), (3, 3)], level="1")
    mb.area("H2", [(3, 0), (6, 0), (6, 3.5), (3, 3.5)], level="2")
    mb.door("d1", "S1", "H1", (3, 1), (3, 2), level="1")
    mb.door("d2", "H2", "S1", (3, 1.1), (3, 2.1), level="2")
    m = mb.build()
    ac, _ = compute_area_costs(m, "S1", GridParams())
    p = ac.get("d1", "d2")
    assert p is not None and p.fallback
    # One storey of the default 3 m; costs are in whole millimetres.
    assert p.cost_m == pytest.approx(math.hypot(0.1, 3.0), abs=5e-4)


def test_far_passage_gets_no_pairs() -> None:
    mb = MapBuilder().area("A", [(0, 0), (4, 0), (4, 4), (0, 4)])
    mb.area("B", [(4, 0), (8, 0), (8, 4), (4, 4)]).area("Z", [(20, 0), (24, 0), (24, 4), (20, 4)])
    mb.door("ab", "A", "B", (4, 1), (4, 2))
    mb.door("bz", "B", "Z", (20, 1), (20, 2))  # drawn on Z's wall, 12 m from B
    mb.door("b2", "B", "A", (4, 3), (4, 3.8))
    m = mb.build()
    ac, _ = compute_area_costs(m, "B", GridParams())
    assert ac.unattached == ("bz",)
    assert ac.get("ab", "bz") is None and ac.get("ab", "b2") is not None


def test_cache_hit_and_key(tmp_path: Path) -> None:
    m = strip_map()
    first = build_costs(m, cache_dir=tmp_path)
    assert first.status == "built" and first.cache_path is not None
    again = build_costs(m, cache_dir=tmp_path)
    assert again.status == "cached" and again.key == first.key
    for aid, ac in first.areas.items():
        assert again.areas[aid].passages == ac.passages
        for k, p in ac.pairs.items():
            q = again.areas[aid].pairs[k]
            assert q.cost_m == pytest.approx(p.cost_m) and q.fallback == p.fallback
            assert [c for pt in q.polyline for c in pt] == pytest.approx(
                [c for pt in p.polyline for c in pt]
            )
    other = build_costs(m, GridParams(robot_radius=0.25), cache_dir=tmp_path)
    assert other.status == "built" and other.key != first.key
    assert cache_key(m, GridParams()) == first.key
    assert len(list(tmp_path.glob("costs-*.jsonl"))) == 2
    header = Path(first.cache_path).read_text().splitlines()[0]
    assert json.loads(header)["format"] == "haltnav-planner-costs"


@pytest.mark.parametrize(
    "garbage",
    [
        b"\x00\xff not json",
        b'{"format": "haltnav-planner-costs", "version": 2}',
        b"[1, 2, 3]",
        b'{"format": "haltnav-planner-costs", "version": 2, "key": "KEY", "areas": {"C": '
        b'{"passages": ["ac"], "pairs": [[0, 5, 1.0, 0, [0, 0, 1, 1]]]}}}',
    ],
)
def test_corrupt_cache_recomputes_with_a_warning(tmp_path: Path, garbage: bytes) -> None:
    m = strip_map()
    good = build_costs(m, cache_dir=tmp_path)
    path = _cache_file(tmp_path)
    path.write_bytes(garbage.replace(b"KEY", good.key.encode()))
    with pytest.warns(RuntimeWarning, match="unreadable planner cache"):
        again = build_costs(m, cache_dir=tmp_path)
    assert again.status == "built"
    assert again.areas["C"].get("ac", "bc2") is not None
    assert build_costs(m, cache_dir=tmp_path).status == "cached"  # rewritten


def test_no_cache_writes_nothing_and_env_sets_the_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    m = strip_map()
    assert build_costs(m, cache_dir=tmp_path, use_cache=False).cache_path is None
    assert not list(tmp_path.iterdir())
    monkeypatch.setenv("HALTNAV_CACHE", str(tmp_path / "env"))
    t = build_costs(m)
    assert t.cache_path is not None and Path(t.cache_path).parent == tmp_path / "env"


# ---- a cache that cannot be trusted ----------------------------------------------------------


def _poison(path: Path, change: Any, *, checksum: bool = True) -> None:
    """Rewrite the cache at ``path`` after ``change(doc)``; re-sign it unless told not to.

    ``doc`` is ``{"areas": payload}``. Re-signing proves the value checks on their own: a
    matching checksum does not make a nonsensical value acceptable.
    """
    head, body = path.read_text().splitlines()
    header = json.loads(head)
    doc = {"areas": json.loads(body)}
    change(doc)
    blob = json.dumps(doc["areas"], separators=(",", ":"))
    if checksum:
        header["payload_sha256"] = hashlib.sha256(blob.encode()).hexdigest()
    path.write_text(json.dumps(header) + "\n" + blob + "\n")


def _pair(doc: dict[str, Any], area: str = "C", k: int = 0) -> list[Any]:
    pair: list[Any] = doc["areas"][area]["pairs"][k]
    return pair


def _set_cost(value: float) -> Any:
    return lambda doc: _pair(doc).__setitem__(2, value)


POISONS: dict[str, tuple[Any, bool, str]] = {
    # name: (change, re-sign, reason the warning gives)
    "negative_cost": (_set_cost(-5.0), True, "below the"),
    "zero_cost": (_set_cost(0.0), True, "below the"),
    "inflated_cost": (lambda doc: _pair(doc).__setitem__(2, _pair(doc)[2] * 10), False, "checksum"),
    "nan_cost": (_set_cost(math.nan), True, "not finite"),
    "infinite_cost": (_set_cost(math.inf), True, "not finite"),
    "nan_unsigned": (_set_cost(math.nan), False, "checksum"),
    "string_cost": (lambda doc: _pair(doc).__setitem__(2, "3.0"), True, "not a number"),
    "bool_index": (lambda doc: _pair(doc).__setitem__(0, False), True, "not passage indices"),
    "unknown_passage": (
        lambda doc: doc["areas"]["C"]["passages"].__setitem__(0, "nope"),
        True,
        "are not the map's",
    ),
    "unknown_area": (lambda doc: doc["areas"].update(Z=doc["areas"]["C"]), True, "unknown ['Z']"),
    "missing_pair": (lambda doc: doc["areas"]["C"]["pairs"].pop(), True, "missing or extra"),
    "index_out_of_range": (lambda doc: _pair(doc).__setitem__(1, 99), True, "not passage indices"),
    "polyline_elsewhere": (
        lambda doc: _pair(doc).__setitem__(4, [50.0, 50.0, 51.0, 51.0]),
        True,
        "does not run between",
    ),
    "string_coordinate": (lambda doc: _pair(doc)[4].__setitem__(1, "2"), True, "not a number"),
    "nan_coordinate": (lambda doc: _pair(doc)[4].__setitem__(1, math.nan), True, "not finite"),
    "wrong_shape": (lambda doc: doc["areas"].__setitem__("C", [1, 2]), True, "not a costs entry"),
    "unhashable_unattached": (
        lambda doc: doc["areas"]["C"].__setitem__("unattached", [[1]]),
        True,
        "unattached passages",
    ),
}


def _detour(doc: dict[str, Any]) -> None:
    # The right ends, but a 100 m excursion in the middle: longer than the cost says.
    flat = _pair(doc)[4]
    _pair(doc)[4] = [*flat[:2], 100.0, 100.0, *flat[-2:]]


POISONS["polyline_longer_than_cost"] = (_detour, True, "longer than its cost")


@pytest.mark.parametrize("name", list(POISONS))
def test_poisoned_cache_is_rebuilt_with_a_warning_naming_the_file(
    tmp_path: Path, name: str
) -> None:
    change, sign, reason = POISONS[name]
    m = strip_map()
    good = build_costs(m, cache_dir=tmp_path)
    path = _cache_file(tmp_path)
    _poison(path, change, checksum=sign)
    with pytest.warns(RuntimeWarning) as caught:
        again = build_costs(m, cache_dir=tmp_path)
    text = str(caught[0].message)
    assert str(path) in text and reason in text, text
    assert again.status == "built"
    assert {a: dict(ac.pairs) for a, ac in again.areas.items()} == {
        a: dict(ac.pairs) for a, ac in good.areas.items()
    }
    assert build_costs(m, cache_dir=tmp_path).status == "cached"  # rewritten, and valid


def test_deeply_nested_cache_is_rebuilt(tmp_path: Path) -> None:
    m = strip_map()
    build_costs(m, cache_dir=tmp_path)
    path = _cache_file(tmp_path)
    path.write_text('{"format": "haltnav-planner-costs", "x": ' + "[" * 100_000 + "]" * 100_000)
    with pytest.warns(RuntimeWarning, match="nested 100001 deep"):
        assert build_costs(m, cache_dir=tmp_path).status == "built"


def test_nesting_is_measured_outside_strings_only(tmp_path: Path) -> None:
    # Brackets inside ids do not count towards the nesting bound.
    mb = MapBuilder().area("[[[[[[[[[[[[[[[[[[[[A", [(0, 0), (4, 0), (4, 4), (0, 4)])
    mb.area('B"]]]]', [(4, 0), (8, 0), (8, 4), (4, 4)])
    m = mb.door("{{{{{{{{{{{{{{{{{{{{d", "[[[[[[[[[[[[[[[[[[[[A", 'B"]]]]', (4, 1), (4, 2)).build()
    m = mb.door("e", "[[[[[[[[[[[[[[[[[[[[A", 'B"]]]]', (4, 2.5), (4, 3.5)).build()
    build_costs(m, cache_dir=tmp_path)
    assert build_costs(m, cache_dir=tmp_path).status == "cached"


def test_negative_costs_in_the_cache_do_not_hang_haltnav_plan(tmp_path: Path) -> None:
    env = {**os.environ, "HALTNAV_CACHE": str(tmp_path), "PYTHONPATH": str(REPO)}
    cmd = [
        sys.executable, "-m", "haltnav_agent", "plan", "home_apartment",
        "--from", "living_room", "--to", "master_bedroom", "--json",
    ]  # fmt: skip
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert first.returncode == 0, first.stderr
    path = _cache_file(tmp_path)

    def negative(doc: dict[str, Any]) -> None:
        # -5 m everywhere: negative cycles, on which the old search relaxed forever.
        for entry in doc["areas"].values():
            for pair in entry["pairs"]:
                pair[2] = -5.0

    _poison(path, negative)
    try:
        again = subprocess.run(
            cmd, env=env, capture_output=True, text=True, timeout=120, check=False
        )
    except subprocess.TimeoutExpired:
        pytest.fail("haltnav plan hung on a cache with negative costs")
    assert again.returncode == 0, again.stderr
    assert str(path) in again.stderr and "rebuilding" in again.stderr
    assert json.loads(again.stdout) == json.loads(first.stdout)


# ---- reproducible costs ----------------------------------------------------------------------


def test_built_and_cached_costs_are_identical_whole_millimetres(tmp_path: Path) -> None:
    m = load_map(bundled_map("home_apartment"))
    cold = Planner(m, cache_dir=tmp_path)
    warm = Planner(m, cache_dir=tmp_path)
    assert (cold.costs.status, warm.costs.status) == ("built", "cached")
    for aid, ac in cold.costs.areas.items():
        assert dict(warm.costs.areas[aid].pairs) == dict(ac.pairs)
        for p in ac.pairs.values():
            assert p.cost_m * 1000 == pytest.approx(round(p.cost_m * 1000), abs=1e-6)
    a = cold.route("living_room", "master_bedroom")
    b = warm.route("living_room", "master_bedroom")
    assert a.cost_m == b.cost_m and a.polyline == b.polyline
    assert a.cost_m == round(a.cost_m, COST_DECIMALS)
    assert all(leg.cost_m == round(leg.cost_m, COST_DECIMALS) for leg in a.legs)


def test_a_cache_written_by_other_planner_code_is_not_used(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    m = strip_map()
    first = build_costs(m, cache_dir=tmp_path)
    assert build_costs(m, cache_dir=tmp_path).status == "cached"
    # Another rasteriser or search (a different fingerprint) must not read this table.
    monkeypatch.setattr(costs_module, "code_fingerprint", lambda: "other-code")
    other = build_costs(m, cache_dir=tmp_path)
    assert other.status == "built" and other.key != first.key


def test_code_fingerprint_covers_the_sources_and_cv2() -> None:
    fp = costs_module.code_fingerprint()
    h = hashlib.sha256(f"cv2 {cv2.__version__};".encode())
    here = Path(costs_module.__file__).parent
    for name in ("costs.py", "grid.py", "astar.py"):
        h.update((here / name).read_bytes())
    assert fp == h.hexdigest()[:16]


def test_max_cells_is_not_part_of_the_cache_key() -> None:
    m = strip_map()
    assert cache_key(m, GridParams(max_cells=10)) == cache_key(m, GridParams())


def test_graph_refuses_costs_that_would_break_the_search() -> None:
    m = strip_map()
    table = build_costs(m, use_cache=False)
    for bad in (-1.0, math.nan, math.inf):
        ac = table.areas["C"]
        k = next(iter(ac.pairs))
        pairs = dict(ac.pairs)
        pairs[k] = PairPath(bad, pairs[k].polyline)
        areas = dict(table.areas)
        areas["C"] = AreaCosts(ac.area_id, ac.passages, pairs, ac.unattached)
        with pytest.raises(PlanningError, match="costs must be finite and >= 0"):
            PassageGraph(m, replace(table, areas=areas))


# ---- polyline simplification -----------------------------------------------------------------


def test_simplify_keeps_ends_drops_collinear_and_stays_within_tolerance(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    line = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.04), (4.0, 0.0), (4.0, 1.0), (4.0, 3.0)]
    assert simplify_polyline(line, 0.05) == [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)]
    assert simplify_polyline(line, 0.01) == [
        (0.0, 0.0), (2.0, 0.0), (3.0, 0.04), (4.0, 0.0), (4.0, 3.0)
    ]  # fmt: skip
    rng = np.random.default_rng(0)
    walk = [tuple(p) for p in np.cumsum(rng.normal(size=(200, 2)), axis=0).tolist()]
    kept = simplify_polyline(walk, 0.5)
    assert kept[0] == walk[0] and kept[-1] == walk[-1] and set(kept) <= set(walk)
    # Every dropped point is within the tolerance of the simplified line.
    seg = [(np.array(kept[i]), np.array(kept[i + 1])) for i in range(len(kept) - 1)]
    for p in walk:
        assert min(_point_segment(np.array(p), a, b) for a, b in seg) <= 0.5 + 1e-12
    assert simplify_polyline(walk[:2], 1.0) == walk[:2]
    # Long sections go through numpy: the same choice as the loop, point for point.
    monkeypatch.setattr(costs_module, "_DP_NUMPY", 10**9)
    assert simplify_polyline(walk, 0.5) == kept


def test_grid_polylines_keep_only_turns_and_stay_near_the_path() -> None:
    m = strip_map()
    ac, grid = compute_area_costs(m, "C", GridParams())
    for (i, j), p in ac.pairs.items():
        if p.fallback:
            continue
        # Turns only: far fewer points than the cells walked (at least cost / (0.1 m * sqrt 2)).
        assert len(p.polyline) < p.cost_m / 0.1 / 2
        assert p.polyline[0] == grid.doors[ac.passages[i]].point
        assert p.polyline[-1] == grid.doors[ac.passages[j]].point


def _point_segment(p: Any, a: Any, b: Any) -> float:
    d = b - a
    n2 = float(d @ d)
    t = 0.0 if n2 == 0 else min(1.0, max(0.0, float((p - a) @ d) / n2))
    return float(np.hypot(*(p - (a + t * d))))


def _simplify_reference(
    pts: list[tuple[float, float]], tolerance: float
) -> list[tuple[float, float]]:
    """Douglas-Peucker as first written (min/max clamp, one loop), to pin the faster one."""
    n = len(pts)
    if n <= 2:
        return list(pts)
    keep = [False] * n
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        ax, ay = pts[i]
        dx, dy = pts[j][0] - ax, pts[j][1] - ay
        n2 = dx * dx + dy * dy
        best, arg = -1.0, i
        for k in range(i + 1, j):
            qx, qy = pts[k][0] - ax, pts[k][1] - ay
            u = 0.0 if n2 == 0 else min(1.0, max(0.0, (qx * dx + qy * dy) / n2))
            fx, fy = qx - u * dx, qy - u * dy
            if fx * fx + fy * fy > best:
                best, arg = fx * fx + fy * fy, k
        if best > tolerance * tolerance:
            keep[arg] = True
            stack += [(arg, j), (i, arg)]
    return [p for p, k in zip(pts, keep, strict=True) if k]


@pytest.mark.parametrize("seed", range(6))
def test_simplify_is_the_reference_douglas_peucker(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for n in (3, 10, 47, 49, 120, 400):  # both sides of the numpy threshold
        walk = np.cumsum(rng.integers(-1, 2, (n, 2)), axis=0) * 0.1
        pts = [(float(x), float(y)) for x, y in walk]
        pts[n // 2] = pts[0]  # a closed loop: a chord of length 0
        for tol in (0.05, 0.3):
            assert simplify_polyline(pts, tol) == _simplify_reference(pts, tol)
