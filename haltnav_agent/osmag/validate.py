"""Checking a map file and summarising its diagnostics (library side of ``haltnav validate``).

Besides the parser's diagnostics, validation looks for implausible geometry, which parses fine but
makes planning grids explode (one vertex moved a kilometre asks the planner for gigabytes):
``implausible_extent`` errors for an area far larger than the other areas of its level, and for
a level whose bounding box is beyond :attr:`GeometryLimits.max_level_extent_m`. The reading limits
(file size, element budget) are those of :mod:`haltnav_agent.osmag.xmlload`.

A usable map also gets a connectivity report (components of the
passage graph, level links, stair and elevator shafts; see :mod:`haltnav_agent.osmag.connectivity`)
and the list of duplicate areas with the copy every lookup uses. :func:`fix_vertical_links`
writes a copy of the map with the vertical links its shafts lack.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from haltnav_agent.errors import MapError, UserError
from haltnav_agent.osmag.connectivity import (
    ConnectivityReport,
    LinkSuggestion,
    analyse_connectivity,
    with_vertical_links,
)
from haltnav_agent.osmag.diagnostics import count_by_kind
from haltnav_agent.osmag.model import Area, Diagnostic, OsmAGMap
from haltnav_agent.osmag.parse import parse_osm
from haltnav_agent.osmag.write import write_osm

__all__ = [
    "EXIT_CODES",
    "FixResult",
    "GeometryLimits",
    "ValidationReport",
    "fix_vertical_links",
    "format_fix",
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


Status = Literal["ok", "usable_with_errors", "errors", "unreadable"]

# Usable maps exit 0 whether or not elements were skipped; --strict turns those into "errors".
EXIT_CODES: dict[Status, int] = {"ok": 0, "usable_with_errors": 0, "errors": 1, "unreadable": 2}


@dataclass(frozen=True)
class ValidationReport:
    """The outcome of validating one map file.

    Attributes:
        status: ``ok`` (usable, no error-severity defect), ``usable_with_errors`` (usable; the
            elements with errors were skipped), ``errors`` (strict mode found error-severity
            defects, or no usable area), ``unreadable`` (missing file, not XML, DTD/entities,
            too large).
        source: The file checked.
        strict: Whether error-severity defects count as failure.
        map: The parsed map (``None`` when unreadable).
        message: Why it is unreadable or failed, for people.
        diagnostics: Every diagnostic of the tolerant parse.
        connectivity: Components, level links and shafts (``None`` without usable areas).
    """

    status: Status
    source: str
    strict: bool
    map: OsmAGMap | None = None
    message: str = ""
    diagnostics: tuple[Diagnostic, ...] = field(default=())
    connectivity: ConnectivityReport | None = None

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
            "duplicates": [
                {
                    "id": d.area.id,
                    "kept": d.kept,
                    "name": d.area.name,
                    "level": d.area.level,
                    "line": d.area.line,
                }
                for d in (m.duplicates.values() if m else ())
            ],
            "connectivity": (
                self.connectivity.to_json(m) if self.connectivity and m is not None else None
            ),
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
    conn = analyse_connectivity(m)
    if strict and errors:
        first = errors[0]
        where = f"line {first.line}, " if first.line is not None else ""
        msg = f"{len(errors)} error(s); first: {where}element {first.element_id}: {first.message}"
        return ValidationReport("errors", name, strict, m, msg, diags, conn)
    if errors:
        msg = f"{len(errors)} error-severity defect(s), listed above"
        return ValidationReport("usable_with_errors", name, strict, m, msg, diags, conn)
    return ValidationReport("ok", name, strict, m, "", diags, conn)


def _group(diags: Sequence[Diagnostic]) -> dict[str, list[Diagnostic]]:
    out: dict[str, list[Diagnostic]] = {}
    for d in diags:
        out.setdefault(d.kind, []).append(d)
    return out


def format_report(
    report: ValidationReport, *, max_per_kind: int = 3, suggest_links: bool = False
) -> str:
    """Human-readable summary: totals, counts per kind and the first few of each kind.

    Then the duplicate areas, the connectivity summary and the shafts; ``suggest_links`` lists
    every shaft and each missing vertical link.
    """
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
    lines += _duplicate_lines(m)
    if report.connectivity is not None:
        lines += _connectivity_lines(m, report.connectivity, max_per_kind, suggest_links)
    verdict = {
        "ok": "OK: usable",
        "usable_with_errors": f"USABLE WITH ERRORS: {report.message}; the elements concerned "
        "were skipped or flagged (--strict fails on them)",
        "errors": f"FAILED: {report.message}",
    }[report.status]
    lines.append(verdict)
    return "\n".join(lines)


def _label(m: OsmAGMap, aid: str) -> str:
    a = m.areas[aid]
    return f"{a.label} (level {a.level})" if a.level is not None else a.label


def _names(m: OsmAGMap, ids: Sequence[str], limit: int) -> str:
    shown = ", ".join(_label(m, a) for a in ids[:limit])
    return shown + (f", ... {len(ids) - limit} more" if len(ids) > limit else "")


def _duplicate_lines(m: OsmAGMap) -> list[str]:
    return [
        f"duplicate: area {d.area.id} ({d.area.label!r}, level {d.area.level}) is a copy of "
        f"{d.kept}; {d.kept} is used everywhere"
        for d in m.duplicates.values()
    ]


def _connectivity_lines(
    m: OsmAGMap, c: ConnectivityReport, limit: int, suggest_links: bool
) -> list[str]:
    sizes = [x.size for x in c.components]
    big = [x for x in sizes if x > 1]
    ones = len(sizes) - len(big)
    size_text = ", ".join(map(str, big)) + (f", and {ones} of 1 area" if ones else "")
    if not sizes:
        lines = ["connectivity: no area to plan in (only structures)"]
    elif len(sizes) == 1:
        lines = [f"connectivity: one component of the passage graph ({sizes[0]} areas)"]
    else:
        lines = [f"connectivity: {len(sizes)} component(s) of the passage graph ({size_text})"]
    if c.components[1:]:
        main = c.components[0]
        lines.append(
            f"  {len(c.cut_off)} area(s) cut off from the largest component ({main.size} areas, "
            f"levels {', '.join(main.levels) or '-'})"
        )
        pieces = [x for x in c.components[1:] if x.size > 1]
        for x in pieces[:limit]:
            alone = " (reaches no other level)" if len(x.levels) == 1 and len(m.levels) > 1 else ""
            lines.append(
                f"      {x.size} areas on level {', '.join(x.levels) or '-'}{alone}: "
                f"{', '.join(m.areas[a].label for a in x.areas[:6])}"
                + (f", ... {x.size - 6} more" if x.size > 6 else "")
            )
        if len(pieces) > limit:
            lines.append(f"      ... {len(pieces) - limit} more component(s)")
        if c.isolated:
            lines.append(f"      no passage at all: {_names(m, c.isolated, limit * 3)}")
    if len(m.levels) > 1:
        for j in c.level_joins:
            lines.append(
                f"  levels {j.levels[0]} and {j.levels[1]} are joined by {len(j.passages)} "
                f"passage(s): {', '.join(j.passages[:limit])}"
                + (" ..." if len(j.passages) > limit else "")
            )
        if c.unlinked_levels:
            lines.append(
                f"  levels without a passage to another level: {', '.join(c.unlinked_levels)}"
            )
        joined = [g for g in c.level_groups if len(g) > 1]
        if len(joined) > 1:
            groups = "; ".join(", ".join(g) for g in joined)
            lines.append(f"  levels fall into groups that do not reach each other: {groups}")
    if c.shafts:
        lines.append(
            f"shafts: {len(c.shafts)} stairs/elevator(s) look like one shaft on several levels"
        )
        for s in c.shafts[: limit if not suggest_links else len(c.shafts)]:
            steps = len(s.levels) - 1
            state = (
                "linked"
                if len(s.linked) == steps
                else "not linked"
                if not s.linked
                else f"{len(s.linked)} of {steps} level steps linked"
            )
            gaps = f"; no area on level {', '.join(s.gaps)}" if s.gaps else ""
            lines.append(f"  {s.kind} {s.name!r}: levels {', '.join(s.levels)}, {state}{gaps}")
        if not suggest_links and len(c.shafts) > limit:
            lines.append(f"  ... {len(c.shafts) - limit} more")
    if c.suggestions:
        after = c.sizes_with_links
        lines.append(
            f"  {len(c.suggestions)} vertical link(s) missing; with them: {len(after)} "
            f"component(s), largest {after[0]} areas"
            + ("" if suggest_links else " (--suggest-links lists them, --fix OUT.osm adds them)")
        )
        if suggest_links:
            lines += [_suggestion_line(m, g) for g in c.suggestions]
    return lines


def _suggestion_line(m: OsmAGMap, g: LinkSuggestion) -> str:
    x, y = g.point
    text = (
        f"  link {g.shaft!r}: {g.lower} (level {g.levels[0]}) <-> {g.upper} (level "
        f"{g.levels[1]}) at ({x:.2f}, {y:.2f}), footprints overlap {g.overlap:.0%}"
    )
    if g.dead_ends:
        text += "; no other door on " + ", ".join(_label(m, a) for a in g.dead_ends)
    return text


@dataclass(frozen=True)
class FixResult:
    """What :func:`fix_vertical_links` wrote.

    Attributes:
        status: ``linked`` (links were added) or ``nothing_to_link`` (a plain copy).
        path: The file written.
        links: The links added.
        passages: The new passages' ids, in the order of ``links``.
        after: The written file, validated.
    """

    status: Literal["linked", "nothing_to_link"]
    path: str
    links: tuple[LinkSuggestion, ...]
    passages: tuple[str, ...]
    after: ValidationReport

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready summary, with the written file's connectivity."""
        after = self.after.to_json()
        return {
            "status": self.status,
            "path": self.path,
            "links": len(self.links),
            "passages": list(self.passages),
            "after": {k: after[k] for k in ("status", "areas", "passages", "connectivity")},
        }


def fix_vertical_links(
    report: ValidationReport,
    out: str | Path,
    *,
    max_elements: int | None = None,
    limits: GeometryLimits | None = None,
) -> FixResult:
    """Write a copy of the validated map with the vertical links its shafts lack.

    The copy is written as :func:`haltnav_agent.osmag.write.write_osm` writes (comments are not
    kept), then validated with the same ``max_elements`` and ``limits``; the map file itself is
    never touched.

    Raises:
        UserError: The map is unusable, or ``out`` is the map file itself.
        OutputError: ``out`` cannot be written.
    """
    m, conn = report.map, report.connectivity
    if m is None or conn is None or not m.areas:
        raise UserError(f"{report.source}: cannot fix a map that is not usable")
    target = Path(out)
    if m.source is not None and target.exists() and target.resolve() == Path(m.source).resolve():
        raise UserError(
            f"--fix {out}: that is the map file itself; write the fixed copy to another file"
        )
    before = set(m.passages)
    fixed = with_vertical_links(m, conn.suggestions)
    write_osm(fixed, target)
    new = tuple(p for p in fixed.passages if p not in before)
    after = validate_map(target, strict=report.strict, max_elements=max_elements, limits=limits)
    status: Literal["linked", "nothing_to_link"] = "linked" if new else "nothing_to_link"
    return FixResult(status, str(target), conn.suggestions, new, after)


def format_fix(fix: FixResult) -> str:
    """Human-readable lines about the fixed copy."""
    if fix.status == "nothing_to_link":
        return f"wrote {fix.path}: no vertical link was missing (a plain copy)"
    after = fix.after
    lines = [f"wrote {fix.path} with {len(fix.links)} inferred vertical link(s):"]
    lines += [
        f"  passage {pid}: {g.shaft!r} levels {g.levels[0]} <-> {g.levels[1]}"
        for pid, g in zip(fix.passages, fix.links, strict=True)
    ]
    if after.connectivity is not None and after.connectivity.components:
        c = after.connectivity
        joins = ", ".join(
            f"{j.levels[0]}-{j.levels[1]} by {len(j.passages)} passage(s)" for j in c.level_joins
        )
        lines.append(
            f"  there: {len(c.components)} component(s), largest {c.components[0].size} areas; "
            f"levels joined: {joins or 'none'}"
        )
    return "\n".join(lines)
