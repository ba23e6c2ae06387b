"""Exact shortest paths on an occupancy grid: 8-connected, no corner cutting, octile costs.

Two engines give the same distances:

- :func:`astar`, a heapq A* for one start and one goal with the (admissible, consistent) octile
  heuristic. It returns only once the goal is popped, so paths are optimal (upstream returned
  early near the goal and floored its heuristic; see osmag.md §10.3).
- :func:`octile_fields`, distance fields from several sources at once, for "one passage to all
  others" inside an area. It is Bellman-Ford relaxation organised as row sweeps (down, then up)
  with numpy doing each row for every source at once, repeated until nothing changes; at that
  fixpoint the distances are exact. It is much faster than one Python Dijkstra per source.

Costs here are in cells (1 per straight step, sqrt(2) per diagonal); multiply by the resolution to
get metres. A diagonal step is allowed only when both cells it passes between are free.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

__all__ = [
    "GridPath",
    "astar",
    "descend",
    "move_penalties",
    "octile",
    "octile_fields",
    "parent_field",
    "trace",
]

SQRT2 = math.sqrt(2.0)
Cell = tuple[int, int]
BoolGrid = npt.NDArray[np.bool_]
FloatArr = npt.NDArray[np.float64]

# Neighbour offsets (dr, dc) and step costs; diagonals last.
_MOVES: tuple[tuple[int, int, float], ...] = (
    (-1, 0, 1.0),
    (1, 0, 1.0),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (-1, -1, SQRT2),
    (-1, 1, SQRT2),
    (1, -1, SQRT2),
    (1, 1, SQRT2),
)


@dataclass(frozen=True)
class GridPath:
    """A grid search result.

    Attributes:
        status: ``"ok"`` or ``"no_path"``.
        cells: The cells from start to goal (empty without a path).
        cost: Path cost in cells (``inf`` without a path).
        expanded: Cells popped from the open set (for benchmarks).
    """

    status: Literal["ok", "no_path"]
    cells: tuple[Cell, ...]
    cost: float
    expanded: int = 0


def octile(a: Cell, b: Cell) -> float:
    """Octile distance in cells: the exact cost between two cells on an empty grid."""
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)


def astar(free: BoolGrid, start: Cell, goal: Cell) -> GridPath:
    """Optimal 8-connected path from ``start`` to ``goal`` over ``free`` cells (heapq A*)."""
    rows, cols = free.shape
    if not (0 <= start[0] < rows and 0 <= start[1] < cols and free[start]):
        return GridPath("no_path", (), math.inf)
    if not (0 <= goal[0] < rows and 0 <= goal[1] < cols and free[goal]):
        return GridPath("no_path", (), math.inf)
    # A one-cell frame of obstacles lets the inner loop skip bounds checks.
    w = cols + 2
    padded = np.zeros((rows + 2, w), dtype=bool)
    padded[1:-1, 1:-1] = free
    ok = padded.ravel().tolist()
    s = (start[0] + 1) * w + start[1] + 1
    t = (goal[0] + 1) * w + goal[1] + 1
    gr, gc = divmod(t, w)
    k = SQRT2 - 1.0
    straight = ((-w, 1.0), (w, 1.0), (-1, 1.0), (1, 1.0))
    diag = ((-w - 1, -w, -1), (-w + 1, -w, 1), (w - 1, w, -1), (w + 1, w, 1))
    g: dict[int, float] = {s: 0.0}
    parent: dict[int, int] = {s: -1}
    closed: set[int] = set()
    heap: list[tuple[float, float, int]] = [(octile(start, goal), 0.0, s)]
    expanded = 0
    while heap:
        _, gu, u = heapq.heappop(heap)
        if u in closed:
            continue
        closed.add(u)
        expanded += 1
        if u == t:
            break
        cand: list[tuple[int, float]] = [(u + d, c) for d, c in straight if ok[u + d]]
        cand += [(u + d, SQRT2) for d, a, b in diag if ok[u + d] and ok[u + a] and ok[u + b]]
        for v, c in cand:
            gv = gu + c
            if v not in closed and gv < g.get(v, math.inf):
                g[v] = gv
                parent[v] = u
                vr, vc = divmod(v, w)
                dr, dc = abs(vr - gr), abs(vc - gc)
                h = (dr if dr > dc else dc) + k * (dc if dr > dc else dr)
                heapq.heappush(heap, (gv + h, gv, v))
    if t not in closed:
        return GridPath("no_path", (), math.inf, expanded)
    out: list[Cell] = []
    v = t
    while v != -1:
        r, c = divmod(v, w)
        out.append((r - 1, c - 1))
        v = parent[v]
    out.reverse()
    return GridPath("ok", tuple(out), g[t], expanded)


def _all_segment_offsets(fr: BoolGrid, big: float) -> tuple[FloatArr, FloatArr]:
    """Offsets turning a min-plus scan along each row's span into a plain cumulative minimum.

    Inside a span ``lo:hi`` of row ``r``, ``d[c] = min(d[c], d[c-1] + 1)`` within runs of free
    cells becomes ``cummin(d + fwd) - fwd`` with ``fwd = -k - big * walls`` (``k`` the position
    in the span, ``walls`` the blocked cells from its start up to ``k``): values carried across
    an obstacle pick up at least ``big`` and are thrown away afterwards. Row ``r``'s forward
    offsets are ``fwd[r, lo:hi]``; ``bwd[r, cols - hi : cols - lo]`` serves the reversed span.
    All rows at once, in the float operations of a one-row ``np.arange``/``np.cumsum`` version.
    """
    rows, cols = fr.shape
    blocked = ~fr
    col = np.arange(cols)
    lo = fr.argmax(axis=1)[:, None]
    cs = np.cumsum(blocked, axis=1)
    # Walls before the span (none inside it before its first free cell) are not counted.
    base = np.where(lo > 0, np.take_along_axis(cs, np.maximum(lo - 1, 0), axis=1), 0)
    fwd = -(col[None, :] - lo).astype(np.float64) - big * (cs - base)
    start = fr[:, ::-1].argmax(axis=1)[:, None]  # cols - hi: where the span starts reversed
    rcs = np.cumsum(blocked[:, ::-1], axis=1)
    rbase = np.where(start > 0, np.take_along_axis(rcs, np.maximum(start - 1, 0), axis=1), 0)
    bwd = -(col[None, :] - start).astype(np.float64) - big * (rcs - rbase)
    return fwd, bwd


class _Sweeper:
    """Row sweeps over a stack of distance fields (one per source) on one grid."""

    def __init__(self, fr: BoolGrid, n_src: int) -> None:
        rows, cols = fr.shape
        self.d = np.full((n_src, rows, cols), np.inf)
        # Junk carried across an obstacle by a row scan is >= big; true distances stay below big/2.
        self.big = 2.0 * (float(fr.sum()) * SQRT2 + cols) + 4.0
        # Step costs between rows k and k+1: the move's cost where allowed, inf where not.
        self.vert = np.where(fr[:-1] & fr[1:], 1.0, np.inf)
        # A diagonal step needs the whole 2x2 block free; diag[k, c] covers columns c and c+1.
        self.diag = np.where(fr[:-1, :-1] & fr[:-1, 1:] & fr[1:, :-1] & fr[1:, 1:], SQRT2, np.inf)
        # Each row only touches its span of free columns (plus one either side for diagonals).
        self.span: list[tuple[int, int] | None] = []
        self.offs: list[tuple[FloatArr, FloatArr]] = []
        fwd, bwd = _all_segment_offsets(fr, self.big)
        any_free: list[bool] = np.any(fr, axis=1).tolist()
        los = fr.argmax(axis=1).tolist()
        his = (cols - fr[:, ::-1].argmax(axis=1)).tolist()
        for r in range(rows):
            if not any_free[r]:
                self.span.append(None)
                self.offs.append((np.empty(0), np.empty(0)))
                continue
            lo, hi = los[r], his[r]
            self.span.append((lo, hi))
            self.offs.append((fwd[r, lo:hi], bwd[r, cols - hi : cols - lo]))
        self.tmp = np.empty((n_src, cols))

    def scan(self, r: int) -> None:
        sp = self.span[r]
        if sp is None:
            return
        lo, hi = sp
        row = self.d[:, r, lo:hi]
        tmp = self.tmp[:, : hi - lo]
        fwd, bwd = self.offs[r]
        np.add(row, fwd, out=tmp)
        np.minimum.accumulate(tmp, axis=1, out=tmp)
        np.subtract(tmp, fwd, out=tmp)
        np.minimum(row, tmp, out=row)
        rev = row[:, ::-1]
        np.add(rev, bwd, out=tmp)
        np.minimum.accumulate(tmp, axis=1, out=tmp)
        np.subtract(tmp, bwd, out=tmp)
        np.minimum(rev, tmp, out=rev)

    def relax(self, r: int, src: int) -> bool:
        """Update row ``r`` from its neighbour row ``src``; True if it improved."""
        sp, sq = self.span[r], self.span[src]
        if sp is None or sq is None:
            return False
        a = max(sp[0], sq[0] - 1)
        b = min(sp[1], sq[1] + 1)
        if a >= b:
            return False
        k = min(r, src)
        a0, b1 = max(a - 1, 0), min(b + 1, self.d.shape[2])
        row, prev = self.d[:, r, a0:b1], self.d[:, src, a0:b1]
        old = row.copy()
        dg = self.diag[k, a0 : b1 - 1]
        np.minimum(row, prev + self.vert[k, a0:b1], out=row)
        np.minimum(row[:, 1:], prev[:, :-1] + dg, out=row[:, 1:])
        np.minimum(row[:, :-1], prev[:, 1:] + dg, out=row[:, :-1])
        # Rounding in the scan offsets leaves ~1e-7 jitter; a real improvement is far larger
        # (distances are a + b*sqrt(2) with bounded integers a, b), so 1e-6 tells them apart.
        if not (old > row + 1e-6).any():
            return False
        self.scan(r)
        return True


def octile_fields(free: BoolGrid, sources: Sequence[Cell], max_rounds: int = 10_000) -> FloatArr:
    """Exact octile distance (in cells) from each source to every cell.

    Args:
        free: Traversable cells.
        sources: One cell per field; a source on a blocked cell gives an all-``inf`` field.
        max_rounds: Safety bound on down+up sweep pairs (convergence takes a handful).

    Returns:
        Array ``(len(sources), rows, cols)``; ``inf`` where unreachable.
    """
    free = np.asarray(free, dtype=bool)
    transpose = free.shape[0] > free.shape[1]
    # Sweep along the short axis: fewer Python-level row steps, longer numpy vectors.
    fr = np.ascontiguousarray(free.T) if transpose else free
    rows, cols = fr.shape
    sw = _Sweeper(fr, len(sources))
    d = sw.d
    seeded: set[int] = set()
    for i, (r, c) in enumerate(sources):
        if transpose:
            r, c = c, r
        if 0 <= r < rows and 0 <= c < cols and fr[r, c]:
            d[i, r, c] = 0.0
            seeded.add(r)
    if seeded:
        # Bellman-Ford in Gauss-Seidel order: a row is relaxed from a neighbour only when that
        # neighbour changed since it was last used, so the final (verifying) round is cheap.
        version = [1 if r in seeded else 0 for r in range(rows)]
        used_below = [0] * rows  # version of row r-1 last used to relax row r
        used_above = [0] * rows  # version of row r+1 last used to relax row r
        for r in seeded:
            sw.scan(r)
        for _ in range(max_rounds):
            changed = False
            for r in range(1, rows):
                if used_below[r] != version[r - 1]:
                    used_below[r] = version[r - 1]
                    if sw.relax(r, r - 1):
                        version[r] += 1
                        changed = True
            for r in range(rows - 2, -1, -1):
                if used_above[r] != version[r + 1]:
                    used_above[r] = version[r + 1]
                    if sw.relax(r, r + 1):
                        version[r] += 1
                        changed = True
            if not changed:
                break
        d[d >= sw.big * 0.5] = np.inf
        d[:, ~fr] = np.inf
    return d.transpose(0, 2, 1) if transpose else d


def move_penalties(free: BoolGrid) -> FloatArr:
    """Per move (as in ``_MOVES``), the step cost into each cell, ``inf`` where not allowed.

    Entry ``[k, r, c]`` is the cost of reaching ``(r, c)`` from its neighbour in direction ``k``.
    Shared by every :func:`parent_field` call on the same grid.
    """
    rows, cols = free.shape
    fpad = np.zeros((rows + 2, cols + 2), dtype=bool)
    fpad[1:-1, 1:-1] = free
    out = np.empty((len(_MOVES), rows, cols))
    for k, (dr, dc, cost) in enumerate(_MOVES):
        ok = fpad[1 + dr : rows + 1 + dr, 1 + dc : cols + 1 + dc] & free
        if dr and dc:
            ok = ok & fpad[1 + dr : rows + 1 + dr, 1 : cols + 1]
            ok &= fpad[1 : rows + 1, 1 + dc : cols + 1 + dc]
        out[k] = np.where(ok, cost, np.inf)
    return out


def parent_field(
    field: FloatArr, free: BoolGrid, penalties: FloatArr | None = None
) -> npt.NDArray[np.int8]:
    """For each cell, the move index (into the 8 moves) towards the source.

    -1 marks the source, -2 a cell the field does not reach.

    Args:
        field: One distance field from :func:`octile_fields` (cells).
        free: The grid it was computed on.
        penalties: :func:`move_penalties` of ``free``, to share between fields.
    """
    rows, cols = field.shape
    pen = move_penalties(free) if penalties is None else penalties
    pad = np.full((rows + 2, cols + 2), np.inf)
    pad[1:-1, 1:-1] = field
    best = np.full((rows, cols), np.inf)
    arg = np.full((rows, cols), -2, dtype=np.int8)
    cand = np.empty((rows, cols))
    better = np.empty((rows, cols), dtype=bool)
    # A running minimum over the 8 moves: three times faster than argmin over a stacked axis.
    for k, (dr, dc, _cost) in enumerate(_MOVES):
        np.add(pad[1 + dr : rows + 1 + dr, 1 + dc : cols + 1 + dc], pen[k], out=cand)
        np.less(cand, best, out=better)
        np.copyto(best, cand, where=better)
        np.copyto(arg, np.int8(k), where=better)
    arg[field <= 0.0] = -1
    arg[~np.isfinite(field)] = -2
    return arg


def descend(
    field: FloatArr, free: BoolGrid, start: Cell, memo: dict[Cell, Cell] | None = None
) -> list[Cell]:
    """The cells from ``start`` down ``field`` to its source; empty if ``start`` is unreached.

    Follows, at each cell, a neighbour whose distance plus the step cost equals the cell's own
    distance. Cheaper than :func:`parent_field` when only a few paths are needed.

    Args:
        field: One distance field from :func:`octile_fields`.
        free: The grid it was computed on.
        start: Where the path starts.
        memo: Shared by calls on the same field and grid: each cell's next step, filled in as
            paths are found. The step from a cell depends on nothing else, so a path that meets
            an earlier one follows it to the source unchanged (paths from an area's doors to
            one door share the cells near it).
    """
    rows, cols = field.shape
    r, c = start
    if not (0 <= r < rows and 0 <= c < cols) or not math.isfinite(float(field[r, c])):
        return []
    value, ok = field.item, free.item  # bound once: this loop runs for every cell of a path
    out = [(r, c)]
    here = float(field[r, c])
    while here > 0.0:
        if memo is not None and (r, c) in memo:
            known: Cell | None = memo[(r, c)]
            while known is not None:
                out.append(known)
                known = memo.get(known)
            return out
        step = None
        for dr, dc, cost in _MOVES:
            rr, cc = r + dr, c + dc
            if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                continue
            # The field is exact to ~1e-7; a valid predecessor matches to well within 1e-5.
            if abs(value(rr, cc) + cost - here) > 1e-5:
                continue
            if dr and dc and not (ok(rr, c) and ok(r, cc)):
                continue
            step = (rr, cc)
            break
        if step is None:  # cannot happen on a converged field; fail safe rather than loop
            return []
        r, c = step
        here = value(r, c)
        out.append(step)
    if memo is not None:
        # Only a path that reached the source is remembered: every chain in memo ends there.
        memo.update(zip(out[:-1], out[1:], strict=True))
    return out


def trace(parents: npt.NDArray[np.int8], start: Cell, limit: int = 10_000_000) -> list[Cell]:
    """Follow :func:`parent_field` from ``start`` back to the source; empty if unreached."""
    r, c = start
    rows, cols = parents.shape
    if not (0 <= r < rows and 0 <= c < cols):
        return []
    out = [(r, c)]
    flat = parents.ravel()
    for _ in range(limit):
        k = int(flat[r * cols + c])
        if k == -1:
            return out
        if k < 0:
            return []
        dr, dc, _cost = _MOVES[k]
        r, c = r + dr, c + dc
        out.append((r, c))
    return []
