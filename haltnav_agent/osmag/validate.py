"""Checking a map file and summarising its diagnostics (library side of ``haltnav validate``).

Besides the parser's diagnostics, validation looks for implausible geometry, which parses fine but
makes planning grids explode (one vertex moved a kilometre asks the planner for gigabytes):
``implausible_extent`` errors for an area far larger than the other areas of its level, and for
a level whose bounding box is beyond :attr:`GeometryLimits.max_level_extent_m`. The reading limits
(file size, element budget) are those of :mod:`haltnav_agent.osmag.xmlload`.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from haltnav_agent.errors import MapError
from haltnav_agent.osmag.diagnostics import count_by_kind
from haltnav_agent.osmag.model import Area, Diagnostic, OsmAGMap
from haltnav_agent.osmag.parse import parse_osm

__all__ = [
    "EXIT_CODES",
    "GeometryLimits",
    "ValidationReport",
    "format_report",
    "geometry_diagnostics",
    "validate_map",
]


@dataclass(frozen=True)
class GeometryLimits:
    """What counts as implausible geometry.

    Attributes:
        max_level_extent_m: A level whose bounding box is longer than this on either side is
            flagged (the largest real level, fixid's level 1, is 161 m x 218 m).
        max_sibling_ratio: An area whose extent (longer bounding-box side) is more than this
            many times the median extent of the other areas of its kind on its level is flagged
            (rooms and corridors are compared with each other, structures with structures; the
            real maps reach 16).
        min_extent_m: Areas smaller than this are never flagged as outliers.
        min_siblings: Levels with fewer areas of a kind are not compared.
    """

    max_level_extent_m: float = 1000.0
    max_sibling_ratio: float = 40.0
    min_extent_m: float = 50.0
    min_siblings: int = 3


def _extent(a: Area) -> float:
    x0, y0, x1, y1 = a.bounds
    return max(x1 - x0, y1 - y0)


def _far_vertex(a: Area) -> str:
    """Id of the vertex farthest from the polygon's median vertex (the likely misplaced one)."""
    mx = statistics.median(p[0] for p in a.polygon)
    my = statistics.median(p[1] for p in a.polygon)
    k = max(range(len(a.polygon)), key=lambda i: math.dist(a.polygon[i], (mx, my)))
    return a.node_ids[k] if k < len(a.node_ids) else "?"


def geometry_diagnostics(m: OsmAGMap, limits: GeometryLimits | None = None) -> list[Diagnostic]:
    """``implausible_extent`` errors for outlying areas and oversized levels."""
    limits = limits or GeometryLimits()
    out: list[Diagnostic] = []
    by_level: dict[str | None, list[Area]] = {}
    for a in m.areas.values():
        by_level.setdefault(a.level, []).append(a)
    for level, areas in by_level.items():
        for structure in (False, True):
            group = [a for a in areas if (a.area_type == "structure") == structure]
            if len(group) < limits.min_siblings:
                continue
            extents = [_extent(a) for a in group]
            # One median for the group: an outlier moves it by one rank at most.
            median = statistics.median(extents)
            for a, e in zip(group, extents, strict=True):
                if e < limits.min_extent_m or e <= limits.max_sibling_ratio * max(median, 1e-9):
                    continue
                x0, y0, x1, y1 = a.bounds
                kind = "structures" if structure else "rooms and corridors"
                out.append(
                    Diagnostic(
                        "implausible_extent",
                        a.id,
                        f"{a.area_type} {a.label!r} spans {x1 - x0:.0f} m x {y1 - y0:.0f} m, "
                        f"{e / max(median, 1e-9):.0f} times the median extent of the "
                        f"{len(group)} {kind} on level {level} ({median:.1f} m); "
                        f"vertex {_far_vertex(a)} looks "
                        "misplaced (planning it would need a huge grid)",
                        severity="error",
                        line=a.line,
                        value=f"{e:.1f}",
                    )
                )
        x0 = min(a.bounds[0] for a in areas)
        y0 = min(a.bounds[1] for a in areas)
        x1 = max(a.bounds[2] for a in areas)
        y1 = max(a.bounds[3] for a in areas)
        if max(x1 - x0, y1 - y0) > limits.max_level_extent_m:
            cx = statistics.median((a.bounds[0] + a.bounds[2]) / 2 for a in areas)
            cy = statistics.median((a.bounds[1] + a.bounds[3]) / 2 for a in areas)
            far = max(areas, key=lambda a: max(math.dist(p, (cx, cy)) for p in a.polygon))
            out.append(
                Diagnostic(
                    "implausible_extent",
                    far.id,
                    f"level {level} spans {x1 - x0:.0f} m x {y1 - y0:.0f} m, beyond the "
                    f"{limits.max_level_extent_m:.0f} m limit; its farthest area is "
                    f"{far.label!r} (raise the limit with --max-level-extent if this is real)",
                    severity="error",
                    line=far.line,
                    value=f"{max(x1 - x0, y1 - y0):.1f}",
                )
            )
    return out


EXIT_CODES = {"ok": 0, "errors": 1, "unreadable": 2}


@dataclass(frozen=True)
class ValidationReport:
    """The outcome of validating one map file.

    Attributes:
        status: ``ok`` (usable; in strict mode also free of errors), ``errors`` (strict mode found
            error-severity defects, or no usable area), ``unreadable`` (missing file, not XML,
            DTD/entities, too large).
        source: The file checked.
        strict: Whether error-severity defects count as failure.
        map: The parsed map (``None`` when unreadable).
        message: Why it is unreadable or failed, for people.
        diagnostics: Every diagnostic of the tolerant parse.
    """

    status: Literal["ok", "errors", "unreadable"]
    source: str
    strict: bool
    map: OsmAGMap | None = None
    message: str = ""
    diagnostics: tuple[Diagnostic, ...] = field(default=())

    @property
    def exit_code(self) -> int:
        """0 usable, 1 errors, 2 unreadable."""
        return EXIT_CODES[self.status]

    @property
    def counts(self) -> dict[str, int]:
        """Diagnostic counts per kind."""
        return count_by_kind(self.diagnostics)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready summary including every diagnostic."""
        m = self.map
        errors = [d for d in self.diagnostics if d.severity == "error"]
        return {
            "source": self.source,
            "status": self.status,
            "usable": m is not None and bool(m.areas),
            "strict": self.strict,
            "message": self.message,
            "areas": len(m.areas) if m else 0,
            "passages": len(m.passages) if m else 0,
            "leaf_areas": len(m.leaf_ids) if m else 0,
            "levels": list(m.levels) if m else [],
            "reference_style": m.reference_style if m else None,
            "errors": len(errors),
            "warnings": len(self.diagnostics) - len(errors),
            "counts": self.counts,
            "diagnostics": [
                {
                    "kind": d.kind,
                    "severity": d.severity,
                    "element_id": d.element_id,
                    "line": d.line,
                    "value": d.value,
                    "message": d.message,
                }
                for d in self.diagnostics
            ],
        }


def validate_map(
    source: str | Path | bytes,
    *,
    strict: bool = False,
    max_bytes: int | None = None,
    max_elements: int | None = None,
    limits: GeometryLimits | None = None,
) -> ValidationReport:
    """Parse ``source`` tolerantly and judge it, implausible geometry included.

    Strict mode does not stop at the first defect here: it lists them all and fails if any is an
    error (the verdict of ``parse_osm(strict=True)`` plus the geometry checks, with the full list).

    Args:
        source: A path, XML text or bytes.
        strict: Fail on any error-severity diagnostic.
        max_bytes: File size limit (see :mod:`haltnav_agent.osmag.xmlload`).
        max_elements: XML element budget (see :mod:`haltnav_agent.osmag.xmlload`).
        limits: Thresholds of the geometry checks.
    """
    name = "<bytes>" if isinstance(source, bytes) else str(source)
    try:
        m = parse_osm(source, max_bytes=max_bytes, max_elements=max_elements)
    except MapError as exc:
        return ValidationReport("unreadable", name, strict, message=exc.message)
    diags = (*m.diagnostics, *geometry_diagnostics(m, limits))
    errors = [d for d in diags if d.severity == "error"]
    if not m.areas:
        return ValidationReport("errors", name, strict, m, "the map has no usable area", diags)
    if strict and errors:
        first = errors[0]
        where = f"line {first.line}, " if first.line is not None else ""
        msg = f"{len(errors)} error(s); first: {where}element {first.element_id}: {first.message}"
        return ValidationReport("errors", name, strict, m, msg, diags)
    return ValidationReport("ok", name, strict, m, "", diags)


def _group(diags: Sequence[Diagnostic]) -> dict[str, list[Diagnostic]]:
    out: dict[str, list[Diagnostic]] = {}
    for d in diags:
        out.setdefault(d.kind, []).append(d)
    return out


def format_report(report: ValidationReport, *, max_per_kind: int = 3) -> str:
    """Human-readable summary: totals, counts per kind and the first few of each kind."""
    if report.status == "unreadable":
        return f"{report.source}: UNREADABLE: {report.message}"
    m = report.map
    assert m is not None
    errors = sum(d.severity == "error" for d in report.diagnostics)
    lines = [
        f"{report.source}: {len(m.areas)} areas ({len(m.leaf_ids)} leaves), "
        f"{len(m.passages)} passages, levels {', '.join(m.levels) or '-'}, "
        f"{m.reference_style} references",
        f"{errors} error(s), {len(report.diagnostics) - errors} warning(s)",
    ]
    groups = _group(report.diagnostics)
    ordered = sorted(groups.items(), key=lambda kv: (kv[1][0].severity != "error", -len(kv[1])))
    for kind, items in ordered:
        n = len(items)
        lines.append(f"  {kind} [{items[0].severity}]: {n}")
        for d in items[:max_per_kind]:
            where = f"line {d.line}" if d.line is not None else "-"
            lines.append(f"      {where}, {d.element_id}: {d.message}")
        if n > max_per_kind:
            lines.append(f"      ... {n - max_per_kind} more")
    verdict = {"ok": "OK: usable", "errors": f"FAILED: {report.message}"}[report.status]
    if report.status == "ok" and errors:
        verdict += " (elements with errors were skipped; --strict fails on them)"
    lines.append(verdict)
    return "\n".join(lines)
