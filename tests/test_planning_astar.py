from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from haltnav_agent.planning.astar import (
    SQRT2,
    astar,
    descend,
    octile,
    octile_fields,
    parent_field,
    trace,
)


def _graph(free: np.ndarray) -> nx.Graph:
    """Reference: 8-connected, a diagonal needs both orthogonal neighbours free."""
    g = nx.Graph()
    rows, cols = free.shape
    for r, c in zip(*np.nonzero(free), strict=True):
        g.add_node((int(r), int(c)))
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            rr, cc = r + dr, c + dc
            if not (0 <= rr < rows and 0 <= cc < cols and free[rr, cc]):
                continue
            if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                continue
            g.add_edge((int(r), int(c)), (int(rr), int(cc)), weight=SQRT2 if dr and dc else 1.0)
    return g


def _length(path: list[tuple[int, int]] | tuple[tuple[int, int], ...]) -> float:
    return sum(
        SQRT2 if a[0] != b[0] and a[1] != b[1] else 1.0
        for a, b in zip(path, path[1:], strict=False)
    )


@pytest.mark.parametrize("seed", range(25))
def test_fields_and_astar_are_optimal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rows, cols = (int(v) for v in rng.integers(2, 22, 2))
    free = rng.random((rows, cols)) > rng.uniform(0.0, 0.45)
    cells = [(int(r), int(c)) for r, c in np.argwhere(free)]
    if len(cells) < 2:
        pytest.skip("degenerate grid")
    g = _graph(free)
    sources = [cells[i] for i in rng.integers(0, len(cells), 3)]
    fields = octile_fields(free, sources)
    for k, s in enumerate(sources):
        ref = nx.single_source_dijkstra_path_length(g, s)
        for r, c in np.ndindex(rows, cols):
            want = ref.get((r, c), math.inf)
            got = float(fields[k, r, c])
            assert (math.isinf(want) and math.isinf(got)) or got == pytest.approx(want, abs=1e-6)
        parents = parent_field(fields[k], free)
        target = cells[int(rng.integers(len(cells)))]
        gp = astar(free, s, target)
        if target in ref:
            for path in (trace(parents, target), descend(fields[k], free, target)):
                assert path[0] == target and path[-1] == s
                assert all(g.has_edge(a, b) for a, b in zip(path, path[1:], strict=False))
                assert _length(path) == pytest.approx(ref[target], abs=1e-6)
            assert gp.status == "ok" and gp.cost == pytest.approx(ref[target], abs=1e-9)
            assert gp.cells[0] == s and gp.cells[-1] == target
            assert _length(gp.cells) == pytest.approx(gp.cost)
            assert octile(s, target) <= gp.cost + 1e-9  # the heuristic is admissible
        else:
            assert gp.status == "no_path" and trace(parents, target) == []
            assert descend(fields[k], free, target) == []


def test_no_corner_cutting() -> None:
    free = np.array([[1, 0], [0, 1]], dtype=bool)
    assert astar(free, (0, 0), (1, 1)).status == "no_path"
    assert math.isinf(octile_fields(free, [(0, 0)])[0, 1, 1])


def test_open_grid_costs_are_octile() -> None:
    free = np.ones((30, 50), dtype=bool)
    f = octile_fields(free, [(3, 4)])[0]
    for cell in [(3, 4), (29, 49), (0, 40), (20, 4)]:
        assert f[cell] == pytest.approx(octile((3, 4), cell))
        assert astar(free, (3, 4), cell).cost == pytest.approx(octile((3, 4), cell))


def test_long_detour_converges() -> None:
    # A serpentine forces many sweep rounds: walls alternate open at the top and bottom.
    free = np.ones((40, 61), dtype=bool)
    for k, c in enumerate(range(5, 60, 6)):
        free[(0 if k % 2 else 3) : (37 if k % 2 else 40), c] = False
    f = octile_fields(free, [(0, 0)])[0]
    ref = nx.single_source_dijkstra_path_length(_graph(free), (0, 0))
    assert float(f[39, 60]) == pytest.approx(ref[(39, 60)])


def test_blocked_start() -> None:
    free = np.ones((4, 4), dtype=bool)
    free[0, 0] = False
    assert astar(free, (0, 0), (3, 3)).status == "no_path"
    assert np.isinf(octile_fields(free, [(0, 0)])).all()


@pytest.mark.parametrize("seed", range(8))
def test_descend_memo_gives_the_same_paths(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    free = rng.random((30, 40)) > 0.3
    cells = [(int(r), int(c)) for r, c in np.argwhere(free)]
    sources = [cells[i] for i in rng.integers(0, len(cells), 2)]
    fields = octile_fields(free, sources)
    for k in range(len(sources)):
        memo: dict[tuple[int, int], tuple[int, int]] = {}
        targets = [cells[i] for i in rng.integers(0, len(cells), 40)]
        for target in targets:
            # Paths that meet earlier ones follow them: exactly the path found without memo.
            assert descend(fields[k], free, target, memo) == descend(fields[k], free, target)
        assert memo  # the memo was used (most of these targets are reachable)


def _one_row_offsets(free_row: np.ndarray, big: float) -> tuple[np.ndarray, np.ndarray]:
    """The per-row formula octile_fields' offsets were first computed with (one row span)."""
    idx = np.arange(free_row.shape[0], dtype=np.float64)
    return -idx - big * np.cumsum(~free_row), -idx - big * np.cumsum((~free_row)[::-1])


@pytest.mark.parametrize("seed", range(6))
def test_all_row_offsets_match_the_one_row_formula_bit_for_bit(seed: int) -> None:
    from haltnav_agent.planning.astar import _all_segment_offsets

    rng = np.random.default_rng(seed)
    fr = rng.random((25, 60)) > rng.uniform(0.2, 0.9)
    fr[3] = False  # a row with no free cell
    big = 2.0 * (float(fr.sum()) * SQRT2 + fr.shape[1]) + 4.0
    fwd, bwd = _all_segment_offsets(fr, big)
    cols = fr.shape[1]
    for r in range(fr.shape[0]):
        nz = np.flatnonzero(fr[r])
        if nz.size == 0:
            continue
        lo, hi = int(nz[0]), int(nz[-1]) + 1
        want_f, want_b = _one_row_offsets(fr[r, lo:hi], big)
        got_f, got_b = fwd[r, lo:hi], bwd[r, cols - hi : cols - lo]
        assert got_f.tobytes() == want_f.tobytes() and got_b.tobytes() == want_b.tobytes()
