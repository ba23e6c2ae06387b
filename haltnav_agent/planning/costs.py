"""Per-area passage-pair costs in metres, with their polylines, and their on-disk cache.

For each leaf area, one distance field per passage gives the grid cost to every other passage of
the area (parallel doors joining the same two areas included, unlike upstream). Where the grid has
no path (a tiny elevator, a passage far off its polygon) or the two passages lie on different
levels, the cost is the straight-line distance in metres (3-D for level changes) and the pair is
flagged ``fallback``.

Reproducibility: costs are quantised to whole millimetres (:data:`COST_DECIMALS`) when they are
computed, so a freshly built table and one read back from the cache are identical, and float noise
far below a millimetre can change a figure only where it straddles a half-millimetre boundary.
Polylines are simplified by this module's own Douglas-Peucker (plain numpy, no GEOS), so they do
not depend on shapely's version either.

The cache: one file per key, ``costs-<key>.jsonl`` under ``$HALTNAV_CACHE`` (default
``~/.cache/haltnav``), a JSON header line then a JSON payload line. The key
covers the map's content hash, the parameters, :data:`COSTS_VERSION` and a fingerprint of the code
that computes costs (the source of this module, ``grid.py`` and ``astar.py``, and cv2's version),
so a cache written by another version of the planner is never read. (A stale cache of that kind,
built before door carving changed, is the likely source of the prompt cassette's 10.87 m route
where a fresh install computed 10.82 m, issue 11: such a cache replays the old cassette exactly.)
Nothing read from the file is trusted: the payload's SHA-256 must match the header's, the
areas and passage ids must be exactly the map's, every pair of attached passages must be there
once, every cost must be finite and at least the straight-line distance between the two passages
(the search's heuristic relies on it), every polyline must run from one passage to the other and
be no longer than its cost, and JSON nesting is bounded. A file that fails any check is ignored
with a warning naming it and the reason, and rebuilt.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import re
import tempfile
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from haltnav_agent.osmag.model import Area, OsmAGMap, Passage, Point
from haltnav_agent.planning.astar import descend, octile_fields
from haltnav_agent.planning.grid import AreaGrid, GridParams, rasterise_area, snap_point
from haltnav_agent.planning.workers import parallel_build

__all__ = [
    "COSTS_VERSION",
    "COST_DECIMALS",
    "AreaCosts",
    "CostTable",
    "PairPath",
    "build_costs",
    "cache_key",
    "cells_to_polyline",
    "code_fingerprint",
    "compute_area_costs",
    "default_cache_dir",
    "level_gap_m",
    "passage_level_in",
    "quantise_cost",
    "simplify_polyline",
]

COSTS_VERSION = 3
COST_DECIMALS = 3
DEFAULT_STOREY_M = 3.0
_FORMAT = "haltnav-planner-costs"
# Slack for checks against geometry: costs are rounded to 1 mm and use midpoints snapped to 0.1 mm.
_EPS_M = 2e-3
_MAX_JSON_DEPTH = 16
# Field arrays (sources x cells float64) are computed in chunks no bigger than this many values.
_FIELD_BUDGET = 1 << 25
_CODE_FILES = ("costs.py", "grid.py", "astar.py")
# Douglas-Peucker sections longer than this are measured with numpy, shorter ones in a loop.
_DP_NUMPY = 48


def quantise_cost(metres: float) -> float:
    """``metres`` rounded to whole millimetres, the resolution every planner cost is given at."""
    return round(metres, COST_DECIMALS)


@functools.cache
def code_fingerprint() -> str:
    """Hash of the code that computes costs: these modules' source and cv2's version."""
    h = hashlib.sha256(f"cv2 {cv2.__version__};".encode())
    here = Path(__file__).resolve().parent
    for name in _CODE_FILES:
        try:
            h.update((here / name).read_bytes())
        except OSError:
            # Without readable sources (a frozen app) the version constant has to do.
            h.update(f"{name} unreadable, version {COSTS_VERSION}".encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class PairPath:
    """The way between two points inside one area.

    Attributes:
        cost_m: Length in metres (grid path length, or straight-line length for a fallback).
        polyline: Simplified metric polyline from the first point to the second.
        fallback: True when no grid path was found and the straight line stands in.
    """

    cost_m: float
    polyline: tuple[Point, ...]
    fallback: bool = False

    def reversed(self) -> PairPath:
        """The same way walked backwards."""
        return PairPath(self.cost_m, self.polyline[::-1], self.fallback)


@dataclass(frozen=True)
class AreaCosts:
    """All passage-pair costs of one area.

    Attributes:
        area_id: The area.
        passages: Its passages, in the order used by ``pairs``.
        pairs: ``(i, j)`` with ``i < j`` (indices into ``passages``) to the path ``i`` -> ``j``.
        unattached: Passages too far from the polygon to use from this area (no pairs).
    """

    area_id: str
    passages: tuple[str, ...]
    pairs: Mapping[tuple[int, int], PairPath]
    unattached: tuple[str, ...] = ()

    def get(self, p: str, q: str) -> PairPath | None:
        """The path from passage ``p`` to passage ``q`` (``None`` if either is not here)."""
        try:
            i, j = self.passages.index(p), self.passages.index(q)
        except ValueError:
            return None
        if i == j:
            return None
        path = self.pairs.get((min(i, j), max(i, j)))
        if path is None:
            return None
        return path if i < j else path.reversed()


@dataclass(frozen=True)
class CostTable:
    """Costs for every leaf area of a map.

    Attributes:
        status: ``"built"`` (computed now) or ``"cached"`` (read from disk).
        key: The cache key (map content hash + parameters + version).
        params: The grid parameters used.
        areas: Area id to its costs.
        seconds: Time taken to build or load.
        cache_path: The cache file read or written, if any.
        workers: Processes that computed a built table (1: this one; see ``build_costs``).
    """

    status: Literal["built", "cached"]
    key: str
    params: GridParams
    areas: Mapping[str, AreaCosts]
    seconds: float = 0.0
    cache_path: str | None = None
    workers: int = 1

    @property
    def unattached(self) -> list[tuple[str, str]]:
        """``(area, passage)`` where a passage lies too far from the area to be used from it."""
        return [(a, p) for a, ac in self.areas.items() for p in ac.unattached]

    @property
    def fallback_pairs(self) -> int:
        """How many pairs use the straight-line fallback."""
        return sum(p.fallback for a in self.areas.values() for p in a.pairs.values())


def default_cache_dir() -> Path:
    """``$HALTNAV_CACHE`` if set, else ``~/.cache/haltnav``."""
    env = os.environ.get("HALTNAV_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "haltnav"


def _key_params(params: GridParams) -> dict[str, Any]:
    out = asdict(params)
    del out["max_cells"]  # a refusal threshold, not an input of any cost
    return out


def cache_key(m: OsmAGMap, params: GridParams) -> str:
    """Key of a map's cost table: content hash, parameters, version and code fingerprint."""
    blob = json.dumps(
        {
            "map": m.content_hash,
            "params": _key_params(params),
            "version": COSTS_VERSION,
            "code": code_fingerprint(),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def level_gap_m(m: OsmAGMap, a: str | None, b: str | None, area: Area | None = None) -> float:
    """Vertical distance between two levels: storeys apart times the area's height (or 3 m)."""
    if a == b or a is None or b is None:
        return 0.0
    levels = m.levels
    if a not in levels or b not in levels:
        return 0.0
    storey = DEFAULT_STOREY_M
    if area is not None:
        with contextlib.suppress(ValueError):
            storey = float(area.tags.get("height", "")) or DEFAULT_STOREY_M
    return abs(levels.index(a) - levels.index(b)) * storey


def simplify_polyline(pts: Sequence[Point], tolerance: float) -> list[Point]:
    """Douglas-Peucker: the points of ``pts`` needed to stay within ``tolerance`` of them all.

    Ends are kept; a section is split at its farthest point (the first of equals) while that is
    farther than ``tolerance`` from the chord. Squared distances from IEEE basic operations only,
    so the result is the same on every platform and library version.
    """
    n = len(pts)
    if n <= 2:
        return list(pts)
    keep = [False] * n
    keep[0] = keep[-1] = True
    tol2 = tolerance * tolerance
    xy = np.asarray(pts, dtype=np.float64) if n > _DP_NUMPY else None
    xs = [p[0] for p in pts]
    ys = [p[1] for p in pts]
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        ax, ay = xs[i], ys[i]
        dx, dy = xs[j] - ax, ys[j] - ay
        n2 = dx * dx + dy * dy
        if xy is not None and j - i > _DP_NUMPY:
            # The same operations in the same order as the loop below, elementwise.
            px, py = xy[i + 1 : j, 0] - ax, xy[i + 1 : j, 1] - ay
            if n2 == 0:
                t = np.zeros(j - i - 1)
            else:
                t = np.minimum(1.0, np.maximum(0.0, (px * dx + py * dy) / n2))
            ex, ey = px - t * dx, py - t * dy
            d2s = ex * ex + ey * ey
            k = int(np.argmax(d2s))  # the first of equals, as the loop's strict ">"
            best, arg = float(d2s[k]), i + 1 + k
        else:
            best, arg = -1.0, i
            for k in range(i + 1, j):
                qx, qy = xs[k] - ax, ys[k] - ay
                if n2 == 0:
                    u = 0.0
                else:
                    # min(1.0, max(0.0, u)) without two calls per point (NaN gives 0.0 alike).
                    u = (qx * dx + qy * dy) / n2
                    u = u if u > 0.0 else 0.0
                    u = u if u < 1.0 else 1.0
                fx, fy = qx - u * dx, qy - u * dy
                d2 = fx * fx + fy * fy
                if d2 > best:
                    best, arg = d2, k
        if best > tol2:
            keep[arg] = True
            stack.append((arg, j))
            stack.append((i, arg))
    return [p for p, k in zip(pts, keep, strict=True) if k]


def cells_to_polyline(
    grid: AreaGrid, cells: list[tuple[int, int]], start: Point, end: Point
) -> tuple[Point, ...]:
    """Metric polyline ``start -> cell centres -> end``, simplified to within half a cell."""
    pts: list[Point] = [start, end]
    if cells:
        arr = np.asarray(cells, dtype=np.int64)
        # Only the cells where the path turns can survive the simplification (a point inside a
        # straight run is never farther from a chord than the run's ends), so drop the rest first.
        step = np.diff(arr, axis=0)
        turns = np.flatnonzero((step[1:] != step[:-1]).any(axis=1)) + 1
        kept = arr[np.unique(np.concatenate(([0], turns, [len(arr) - 1])))]
        ox, oy = grid.origin
        res = grid.resolution
        centres = [(ox + (c + 0.5) * res, oy + (r + 0.5) * res) for r, c in kept.tolist()]
        pts = simplify_polyline([start, *centres, end], res * 0.5)
    out: list[Point] = []
    for x, y in pts:
        p = (round(float(x), 4), round(float(y), 4))
        if not out or out[-1] != p:
            out.append(p)
    if len(out) == 1:
        out.append(out[0])
    return tuple(out)


def _straight(a: Point, b: Point, dz: float = 0.0) -> PairPath:
    d = math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + dz * dz)
    ends = (round(a[0], 4), round(a[1], 4)), (round(b[0], 4), round(b[1], 4))
    return PairPath(quantise_cost(d), ends, fallback=True)


def passage_level_in(m: OsmAGMap, p: Passage, area: Area) -> str | None:
    """The floor a passage is on as seen from inside ``area``.

    A door is on its area's floor, except where a stairs or elevator area is entered from
    another floor: the climb happens inside that area, so there the door is on the other
    area's floor. Where neither (or both) sides are vertical, the passage's ``level`` tag says
    which floor the door is on. (Real files tag such a passage with either floor, osmag.md §7.)
    """
    a, b = p.areas
    other = m.areas.get(b if area.id == a else a)
    la = area.level
    lo = other.level if other is not None else None
    if la is None or lo is None or la == lo or other is None:
        return la if la is not None else p.level
    if area.is_vertical != other.is_vertical:
        return lo if area.is_vertical else la
    return p.level if p.level in (la, lo) else la


def compute_area_costs(
    m: OsmAGMap, area_id: str, params: GridParams, grid: AreaGrid | None = None
) -> tuple[AreaCosts, AreaGrid]:
    """Costs between every pair of passages of one area.

    Args:
        m: The map.
        area_id: A leaf area id.
        params: Grid parameters.
        grid: The area's grid, if already rasterised.

    Returns:
        The area's costs and its grid.
    """
    area = m.area(area_id)
    ps = [p for p in m.passages_of(area_id) if p.areas[0] != p.areas[1]]
    grid = grid or rasterise_area(area, ps, params)
    # The snapped midpoints the grid was built from (see grid.py), not the raw ones.
    mids = [grid.doors[p.id].point for p in ps]
    anchored = [i for i, p in enumerate(ps) if grid.doors[p.id].cell is not None]
    # The last anchored passage needs no field of its own: symmetry covers its pairs.
    src_idx = anchored[:-1]
    chunk = max(1, _FIELD_BUDGET // max(grid.free.size, 1))
    res = grid.resolution
    pairs: dict[tuple[int, int], PairPath] = {}
    for start in range(0, len(src_idx), chunk):
        part = src_idx[start : start + chunk]
        sources = [grid.doors[ps[i].id].cell for i in part]
        fields = octile_fields(grid.free, [c for c in sources if c is not None])
        for k, i in enumerate(part):
            pi = ps[i]
            ci = grid.doors[pi.id].cell
            assert ci is not None
            steps: dict[tuple[int, int], tuple[int, int]] = {}  # shared by the paths to door i
            for j in anchored:
                if j <= i:
                    continue
                pj = ps[j]
                li, lj = passage_level_in(m, pi, area), passage_level_in(m, pj, area)
                if li != lj:
                    continue
                cj = grid.doors[pj.id].cell
                assert cj is not None
                dist = float(fields[k][cj])
                if not math.isfinite(dist):
                    continue
                cells_ji = descend(fields[k], grid.free, cj, steps)
                cells_ji.reverse()
                snap = math.dist(mids[i], grid.centre(ci)) + math.dist(mids[j], grid.centre(cj))
                pairs[(i, j)] = PairPath(
                    quantise_cost(dist * res + snap),
                    cells_to_polyline(grid, cells_ji, mids[i], mids[j]),
                )
        del fields
    # A passage too far from the polygon to attach gets no pairs here: a straight line from it
    # would cross walls (real files have door segments drawn metres away from one of their rooms).
    for i in anchored:
        for j in anchored:
            if j > i and (i, j) not in pairs:
                li, lj = passage_level_in(m, ps[i], area), passage_level_in(m, ps[j], area)
                pairs[(i, j)] = _straight(mids[i], mids[j], level_gap_m(m, li, lj, area))
    unattached = tuple(p.id for i, p in enumerate(ps) if i not in set(anchored))
    return AreaCosts(area_id, tuple(p.id for p in ps), pairs, unattached), grid


# ---- cache ----------------------------------------------------------------------------------


def _areas_json(table_areas: Mapping[str, AreaCosts]) -> dict[str, Any]:
    areas: dict[str, Any] = {}
    for aid, ac in table_areas.items():
        areas[aid] = {
            "passages": list(ac.passages),
            "unattached": list(ac.unattached),
            "pairs": [
                [i, j, pp.cost_m, int(pp.fallback), [c for pt in pp.polyline for c in pt]]
                for (i, j), pp in sorted(ac.pairs.items())
            ],
        }
    return areas


def _encode(
    table_areas: Mapping[str, AreaCosts], key: str, m: OsmAGMap, params: GridParams
) -> bytes:
    """Two JSON lines: a header (with the payload's SHA-256), then the payload (the areas)."""
    body = json.dumps(_areas_json(table_areas), separators=(",", ":"), allow_nan=False).encode()
    header = {
        "format": _FORMAT,
        "version": COSTS_VERSION,
        "key": key,
        "map_hash": m.content_hash,
        "params": _key_params(params),
        "payload_sha256": hashlib.sha256(body).hexdigest(),
    }
    return json.dumps(header, separators=(",", ":")).encode() + b"\n" + body + b"\n"


class _Invalid(ValueError):
    """A cache file that must not be used; the message says why."""


_STRINGS = re.compile(rb'"(?:[^"\\]|\\.)*"')


def _json_depth(data: bytes) -> int:
    """Deepest ``[``/``{`` nesting of a JSON text, strings ignored (checked before parsing)."""
    body = np.frombuffer(_STRINGS.sub(b'""', data), dtype=np.uint8)
    step = np.zeros(len(body), dtype=np.int64)
    step[(body == ord("[")) | (body == ord("{"))] = 1
    step[(body == ord("]")) | (body == ord("}"))] = -1
    return int(np.cumsum(step).max(initial=0))


def _area_from_json(aid: str, entry: Any, expected: list[Passage]) -> AreaCosts:
    if not isinstance(entry, dict) or set(entry) != {"passages", "unattached", "pairs"}:
        raise _Invalid(f"area {aid}: not a costs entry")
    ids = [p.id for p in expected]
    if entry["passages"] != ids:
        raise _Invalid(f"area {aid}: passages {entry['passages']!r} are not the map's {ids!r}")
    passages = tuple(ids)
    un = entry["unattached"]
    if (
        not isinstance(un, list)
        or not all(isinstance(p, str) for p in un)
        or not set(un) <= set(ids)
        or len(set(un)) != len(un)
    ):
        raise _Invalid(f"area {aid}: unattached passages are not passages of the area")
    unattached = tuple(str(p) for p in un)
    raw_pairs = entry["pairs"]
    if not isinstance(raw_pairs, list):
        raise _Invalid(f"area {aid}: pairs is not a list")
    n = len(passages)
    mids = [snap_point(p.midpoint) for p in expected]
    pairs: dict[tuple[int, int], PairPath] = {}
    for item in raw_pairs:
        if type(item) is not list or len(item) != 5:
            raise _Invalid(f"area {aid}: a pair is not [i, j, cost, fallback, polyline]")
        i, j, cost, fallback, flat = item
        # type() rather than isinstance(): True is an int to isinstance, never an index or a cost.
        if type(i) is not int or type(j) is not int or not 0 <= i < j < n or (i, j) in pairs:
            raise _Invalid(f"area {aid}: pair indices {i!r}, {j!r} are not passage indices i < j")
        where = f"area {aid}, pair {ids[i]}-{ids[j]}"
        if type(cost) is not float and type(cost) is not int:
            raise _Invalid(f"{where}: cost is not a number")
        if not math.isfinite(cost):
            raise _Invalid(f"{where}: cost is not finite")
        straight = math.dist(mids[i], mids[j])
        if cost < straight - _EPS_M:
            raise _Invalid(
                f"{where}: cost {cost} m is below the {straight:.3f} m straight line between them"
            )
        if type(fallback) is not int or fallback not in (0, 1):
            raise _Invalid(f"{where}: fallback flag is not 0 or 1")
        if type(flat) is not list or len(flat) < 4 or len(flat) % 2:
            raise _Invalid(f"{where}: polyline is not a list of x, y pairs")
        # Plain Python, for ten-odd points several times faster than numpy: sum() refuses
        # anything but numbers, and is finite only if every coordinate is.
        try:
            total = sum(flat)
        except TypeError:
            raise _Invalid(f"{where}: polyline coordinate is not a number") from None
        if not math.isfinite(total):
            raise _Invalid(f"{where}: polyline coordinate is not finite")
        pts = tuple(zip(flat[0::2], flat[1::2], strict=True))
        if math.dist(pts[0], mids[i]) > _EPS_M or math.dist(pts[-1], mids[j]) > _EPS_M:
            raise _Invalid(f"{where}: polyline does not run between the two passages")
        length = sum(map(math.dist, pts[:-1], pts[1:]))
        # The polyline keeps a subset of the path's vertices (rounded to 0.1 mm), so it is never
        # longer than the path.
        if length > cost + _EPS_M + 2e-4 * len(pts):
            raise _Invalid(f"{where}: polyline of {length:.3f} m is longer than its cost {cost} m")
        pairs[(i, j)] = PairPath(float(cost), pts, bool(fallback))
    attached = [k for k, p in enumerate(passages) if p not in set(unattached)]
    want = {(a, b) for a in attached for b in attached if a < b}
    if set(pairs) != want:
        raise _Invalid(f"area {aid}: {len(want ^ set(pairs))} passage pair(s) missing or extra")
    return AreaCosts(aid, passages, pairs, unattached)


def _load_json(data: bytes, what: str) -> Any:
    depth = _json_depth(data)
    if depth > _MAX_JSON_DEPTH:
        raise _Invalid(f"{what} nested {depth} deep (a cost cache is {_MAX_JSON_DEPTH} at most)")
    try:
        return json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise _Invalid(f"{what} is not JSON: {exc}") from None


def _decode(data: bytes, key: str, m: OsmAGMap) -> dict[str, AreaCosts]:
    head, _, body = data.partition(b"\n")
    doc = _load_json(head, "header")
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise _Invalid("not a haltnav cost cache")
    if doc.get("version") != COSTS_VERSION or doc.get("key") != key:
        raise _Invalid("cache was written for another version, map or parameters")
    body = body.removesuffix(b"\n")
    # The hash catches plausible but edited values (a cost raised tenfold) that no check below
    # could; the checks catch what a matching hash would not excuse.
    if doc.get("payload_sha256") != hashlib.sha256(body).hexdigest():
        raise _Invalid("checksum mismatch: the file was changed after it was written")
    areas = _load_json(body, "payload")
    if not isinstance(areas, dict):
        raise _Invalid("no areas")
    expected = {aid: _area_passages(m, aid) for aid in m.leaf_ids if m.passages_of(aid)}
    if set(areas) != set(expected):
        extra = sorted(set(areas) - set(expected))[:3]
        missing = sorted(set(expected) - set(areas))[:3]
        raise _Invalid(f"areas do not match the map (unknown {extra}, missing {missing})")
    return {aid: _area_from_json(aid, areas[aid], expected[aid]) for aid in expected}


def _area_passages(m: OsmAGMap, aid: str) -> list[Passage]:
    return [p for p in m.passages_of(aid) if p.areas[0] != p.areas[1]]


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def build_costs(
    m: OsmAGMap,
    params: GridParams | None = None,
    *,
    cache_dir: str | Path | None = None,
    use_cache: bool = True,
    grids: dict[str, AreaGrid] | None = None,
    workers: int | str | None = None,
) -> CostTable:
    """Costs for all leaf areas of ``m``, from the cache when it is valid.

    Args:
        m: The map.
        params: Grid parameters (defaults: 0.1 m, 0.2 m robot radius).
        cache_dir: Cache folder (default :func:`default_cache_dir`).
        use_cache: Read and write the cache; False always computes and writes nothing.
        grids: If given, receives the grids rasterised during a build (for reuse).
        workers: Processes for a build of a large map: a count or ``"auto"`` (default
            ``$HALTNAV_PLAN_WORKERS``, else 1); see :mod:`haltnav_agent.planning.workers`.
            The table is the same whatever the count.

    Returns:
        The cost table; ``status`` says whether it was built or read from the cache.

    Raises:
        UserError: ``workers`` (or ``$HALTNAV_PLAN_WORKERS``) is neither a count nor ``auto``.
        MapError: An area's grid would be over the cell budget.
    """
    params = params or GridParams()
    t0 = time.perf_counter()
    key = cache_key(m, params)
    path = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    path = path / f"costs-{key}.jsonl"
    if use_cache and path.is_file():
        try:
            areas = _decode(path.read_bytes(), key, m)
            return CostTable("cached", key, params, areas, time.perf_counter() - t0, str(path))
        # _Invalid says what is wrong; the others are a last line for shapes no check foresaw.
        except (OSError, ValueError, TypeError, KeyError, IndexError, RecursionError) as exc:
            warnings.warn(
                f"ignoring unreadable planner cache {path} ({exc}); rebuilding it",
                RuntimeWarning,
                stacklevel=2,
            )
    todo = [aid for aid in m.leaf_ids if m.passages_of(aid)]
    done, n_workers = parallel_build(m, todo, params, workers)
    built: dict[str, AreaCosts] = {}
    for aid in todo:  # the map's order, whoever computed the area
        ac, grid = done[aid] if aid in done else compute_area_costs(m, aid, params)
        built[aid] = ac
        if grids is not None:
            grids[aid] = grid
    written = None
    if use_cache:
        try:
            _write_atomic(path, _encode(built, key, m, params))
            written = str(path)
        except OSError as exc:
            warnings.warn(
                f"cannot write planner cache {path} ({exc})", RuntimeWarning, stacklevel=2
            )
    seconds = time.perf_counter() - t0
    return CostTable("built", key, params, built, seconds, written, workers=n_workers)
