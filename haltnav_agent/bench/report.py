"""Benchmark reports in the paper's layout: Markdown and CSV tables, a JSON of episodes, plots.

B and O columns are computed over the *paired* tasks (those with an O variant), so that Drop
(B - O) compares the same tasks; the B-only tasks are reported in a line of their own. SR and OS
are in percent, SPL in [0, 1], NE in metres (ne_delta = NE_O - NE_B). ``grounding`` is the
percentage of the level's episodes (all tasks, both settings) whose dispatcher committed to the
task's goal area: how well the instruction was understood, apart from how well it was driven.
False halts are halts where the way was passable (any halt in B; in O, one not at the blocked
passage); recovery steps are the local policy's re-scans and the like, per episode.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from haltnav_agent.bench.halt_causes import HALT_CAUSES
from haltnav_agent.outputs import ensure_dir, write_image, write_text

__all__ = ["CSV_COLUMNS", "ReportFiles", "report_markdown", "summarise", "write_report"]

CSV_COLUMNS = (
    "method", "level", "episodes", "sr_B", "sr_O", "sr_drop", "spl_B", "spl_O", "spl_drop",
    "os_B", "os_O", "os_drop", "ne_B", "ne_O", "ne_delta", "grounding",
    "false_halts_per_ep", "recovery_steps_per_ep",
)  # fmt: skip


@dataclass(frozen=True)
class ReportFiles:
    """Where a report was written."""

    markdown: Path
    csv: Path
    episodes_json: Path
    plots: tuple[Path, ...]


def _mean(xs: Sequence[float]) -> float:
    vals = [x for x in xs if x is not None and math.isfinite(x)]
    return sum(vals) / len(vals) if vals else float("nan")


def summarise(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (method, level) with the paper's B/O/Drop columns."""
    recs = [r for r in records if r.get("status") != "error" or "sr" in r]
    paired = {(r["method"], r["task_id"]) for r in recs if r["setting"] == "O"}
    groups: dict[tuple[str, str], dict[str, list[dict[str, Any]]]] = defaultdict(
        lambda: {"B": [], "O": []}
    )
    grounded: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in recs:
        if (r["method"], r["task_id"]) in paired:
            groups[(r["method"], r["level"])][r["setting"]].append(r)
        if r.get("grounded") is not None:
            grounded[(r["method"], r["level"])].append(100.0 * bool(r["grounded"]))
    rows = []
    for (method, level), by in sorted(groups.items()):
        b, o = by["B"], by["O"]

        def m(rs: list[dict[str, Any]], key: str, scale: float = 1.0) -> float:
            return _mean(
                [float(r[key]) * scale if r.get(key) is not None else math.nan for r in rs]
            )

        row: dict[str, Any] = {"method": method, "level": level, "episodes": len(b) + len(o)}
        for key, scale in (("sr", 100.0), ("spl", 1.0), ("os", 100.0)):
            vb, vo = m(b, key, scale), m(o, key, scale)
            row[f"{key}_B"], row[f"{key}_O"], row[f"{key}_drop"] = vb, vo, vb - vo
        nb, no = m(b, "ne"), m(o, "ne")
        row["ne_B"], row["ne_O"], row["ne_delta"] = nb, no, no - nb
        row["grounding"] = _mean(grounded.get((method, level), []))
        both = b + o
        row["false_halts_per_ep"] = m(both, "false_halts")
        row["recovery_steps_per_ep"] = m(both, "recovery_steps")
        rows.append(row)
    return rows


def _fmt(v: Any, key: str) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return (
            f"{v:.3f}"
            if key.startswith("spl")
            else f"{v:.1f}"
            if key.startswith(("sr", "os", "grounding"))
            else f"{v:.2f}"
        )
    return str(v)


def _markdown(
    rows: list[dict[str, Any]], records: list[dict[str, Any]], meta: dict[str, Any]
) -> str:
    lines = ["# HaltNav benchmark", ""]
    for k, v in meta.items():
        lines.append(f"- {k}: {v}")
    lines += [
        "",
        "SR and OS in %, SPL in [0, 1], NE in m; B and O over the same (paired) tasks; "
        "Drop = B - O, NE delta = O - B; Grounding: % of the level's episodes whose "
        "dispatcher chose the task's goal area.",
        "",
        "| method | level | episodes | SR B | SR O | SR Drop | SPL B | SPL O | SPL Drop | "
        "OS B | OS O | OS Drop | NE B | NE O | NE delta | Grounding | False halts/ep | "
        "Recovery steps/ep |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[c], c) for c in CSV_COLUMNS) + " |")
    # Where the obstacle setting still fails, by obstacle kind and by final status.
    fails: dict[tuple[str, str], int] = defaultdict(int)
    totals: dict[tuple[str, str], int] = defaultdict(int)
    for r in records:
        if r["setting"] == "O":
            mk = (str(r["method"]), str(r.get("obstacle")))
            totals[mk] += 1
            fails[mk] += int(not r.get("sr"))
    if totals:
        lines += ["", "O-setting failures by obstacle kind:", "",
                  "| method | obstacle | failed | episodes |", "|---|---|---:|---:|"]  # fmt: skip
        for (meth, kind), n in sorted(totals.items()):
            lines.append(f"| {meth} | {kind} | {fails[(meth, kind)]} | {n} |")
    lines += _halt_lines(records) + _object_lines(records) + _map_lines(records)
    status: dict[tuple[str, str, str], int] = defaultdict(int)
    for r in records:
        status[(r["method"], r["setting"], str(r.get("status")))] += 1
    lines += ["", "Episode end status:", "", "| method | setting | status | episodes |",
              "|---|---|---|---:|"]  # fmt: skip
    for (meth, st, s), n in sorted(status.items()):
        lines.append(f"| {meth} | {st} | {s} | {n} |")
    return "\n".join(lines) + "\n"


def _halt_lines(records: list[dict[str, Any]]) -> list[str]:
    """Halts by kind, false halts and the cost of recoveries, per method and setting."""
    acc: dict[tuple[str, str], dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for r in records:
        a = acc[(str(r["method"]), str(r["setting"]))]
        a["episodes"] += 1
        for kind in r.get("halt_kinds") or ():
            a[str(kind)] += 1
        a["false"] += float(r.get("false_halts") or 0)
        a["recovery"] += float(r.get("recovery_steps") or 0)
        a["fixes"] += float(r.get("relocalisations") or 0)
        for cause, count in (r.get("false_halt_causes") or {}).items():
            a[f"false:{cause}"] += float(count)
    if not acc:
        return []
    causes = [c for c in HALT_CAUSES if c != "blocked"]
    out = ["", "Halts by kind, false halts by cause and recovery cost (per episode; a cause is "
           "what stood on the way when the halt fired):", "",
           "| method | setting | episodes | collision halts | visual halts | false halts | "
           + "".join(f"false: {c} | " for c in causes) + "recovery steps | re-localisations |",
           "|---|---|---:|---:|---:|---:|" + "---:|" * len(causes) + "---:|---:|"]  # fmt: skip
    for (meth, st), a in sorted(acc.items()):
        n = max(a["episodes"], 1.0)
        by_cause = "".join(f"{a['false:' + c] / n:.2f} | " for c in causes)
        out.append(
            f"| {meth} | {st} | {int(a['episodes'])} | {a['collision'] / n:.2f} | "
            f"{a['visual'] / n:.2f} | {a['false'] / n:.2f} | {by_cause}{a['recovery'] / n:.1f} | "
            f"{a['fixes'] / n:.1f} |"
        )
    return out


def _object_lines(records: list[dict[str, Any]]) -> list[str]:
    """Object goals: found, rooms searched, detections and search steps per episode.

    Only records a dispatcher ran with an object goal count (``rooms_searched`` is set).
    """
    acc: dict[tuple[str, str, bool], dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for r in records:
        if r.get("goal_object") is None or r.get("rooms_searched") is None:
            continue
        a = acc[(str(r["method"]), str(r["setting"]), bool(r.get("hide_objects")))]
        a["episodes"] += 1
        a["found"] += float(bool(r.get("object_found")))
        a["sr"] += float(r.get("sr") or 0.0)
        for k in ("rooms_searched", "detections", "search_steps"):
            a[k] += float(r.get(k) or 0)
    if not acc:
        return []
    out = ["", "Object goals (per episode; hidden: objects not on the dispatcher's map):", "",
           "| method | setting | objects | episodes | found % | SR % | rooms searched | "
           "detections | search steps |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for (meth, st, hidden), a in sorted(acc.items()):
        n = max(a["episodes"], 1.0)
        out.append(
            f"| {meth} | {st} | {'hidden' if hidden else 'mapped'} | {int(a['episodes'])} | "
            f"{100 * a['found'] / n:.1f} | {100 * a['sr'] / n:.1f} | "
            f"{a['rooms_searched'] / n:.2f} | {a['detections'] / n:.1f} | "
            f"{a['search_steps'] / n:.0f} |"
        )
    return out


def _map_lines(records: list[dict[str, Any]]) -> list[str]:
    """SR per method and map (real buildings are their own rows), B and O apart."""
    acc: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for r in records:
        acc[(str(r["method"]), str(r.get("map")), str(r["setting"]))].append(float(r["sr"]))
    keys = sorted({(m, mp) for m, mp, _ in acc})
    if len({mp for _, mp in keys}) < 2:
        return []
    out = ["", "SR (%) by map:", "", "| method | map | episodes | SR B | SR O |",
           "|---|---|---:|---:|---:|"]  # fmt: skip
    for meth, mp in keys:
        b, o = acc.get((meth, mp, "B"), []), acc.get((meth, mp, "O"), [])
        cells = [_fmt(100.0 * _mean(v), "sr") if v else "-" for v in (b, o)]
        out.append(f"| {meth} | {_short_map(mp)} | {len(b) + len(o)} | {cells[0]} | {cells[1]} |")
    return out


def _short_map(ref: str) -> str:
    return Path(ref).stem if ("/" in ref or "\\" in ref) else ref


def _bar_plot(rows: list[dict[str, Any]], path: Path) -> Path:
    methods = sorted({r["method"] for r in rows})
    levels = sorted({r["level"] for r in rows})
    w, h, pad = max(220 * max(len(methods), 1) + 120, 520), 420, 60
    img = np.full((h, w, 3), 255, np.uint8)
    base = h - pad
    cv2.line(img, (pad, base), (w - 20, base), (0, 0, 0), 1)
    for pct in (0, 25, 50, 75, 100):
        y = int(base - pct / 100 * (h - 2 * pad))
        cv2.line(img, (pad - 5, y), (w - 20, y), (225, 225, 225), 1)
        cv2.putText(img, str(pct), (10, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    colors = {"B": (180, 120, 40), "O": (40, 90, 220)}
    bw = 12
    for mi, meth in enumerate(methods):
        x0 = pad + 20 + mi * 220
        cv2.putText(img, meth[:24], (x0, h - 20), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1)
        for li, lvl in enumerate(levels):
            row = next((r for r in rows if r["method"] == meth and r["level"] == lvl), None)
            for si, st in enumerate(("B", "O")):
                v = row[f"sr_{st}"] if row else float("nan")
                x = x0 + li * (2 * bw + 14) + si * bw
                if not math.isnan(v):
                    top = int(base - v / 100 * (h - 2 * pad))
                    cv2.rectangle(img, (x, top), (x + bw - 1, base), colors[st], -1)
            cv2.putText(img, lvl, (x0 + li * (2 * bw + 14), base + 15),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1)  # fmt: skip
    cv2.putText(img, "SR (%) by level: B (blue) vs O (red)", (pad, 30),
                cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1)  # fmt: skip
    return write_image(path, img)


def _trajectory_plots(records: list[dict[str, Any]], out: Path, n: int) -> list[Path]:
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.osmag.render import render_map
    from haltnav_agent.resources import bundled_map

    # One episode per task, those that halted first: they show the detour.
    seen: set[tuple[str, str]] = set()
    chosen: list[dict[str, Any]] = []
    cands = [r for r in records if r["setting"] == "O" and r.get("trajectory")]
    for r in sorted(cands, key=lambda r: (-(r.get("halts") or 0), r["key"])):
        if (r["method"], r["task_id"]) not in seen and len(chosen) < n:
            seen.add((r["method"], r["task_id"]))
            chosen.append(r)
    paths = []
    maps: dict[str, Any] = {}
    for r in chosen:
        if r["map"] not in maps:  # several chosen episodes share a map: parse it once
            maps[r["map"]] = load_map(bundled_map(r["map"]))
        m = maps[r["map"]]
        traj = [(p[0], p[1], p[2]) for p in r["trajectory"]]
        p = out / f"traj_{r['key'].replace('/', '_')}.png"
        blocked = [r["obstacle_passage"]] if r.get("obstacle_passage") else []
        goal = tuple(r["goal_point"]) if r.get("goal_point") else None
        title = (
            f"{r['key']}: {r.get('obstacle')} in {blocked[0] if blocked else '-'}, "
            f"SR={r['sr']:.0f} SPL={r['spl']:.2f} halts={r.get('halts', 0)}"
        )
        render_map(
            m, p, level=traj[0][2], driven_path=traj, blocked_passages=blocked,
            start=traj[0], goal=goal, title=title,
        )  # fmt: skip
        paths.append(p)
    return paths


def report_markdown(records: Sequence[dict[str, Any]], meta: dict[str, Any] | None = None) -> str:
    """The Markdown report of ``records`` (what ``report.md`` holds)."""
    recs = list(records)
    return _markdown(summarise(recs), recs, meta or {})


def write_report(
    records: Sequence[dict[str, Any]],
    out_dir: str | Path,
    *,
    meta: dict[str, Any] | None = None,
    trajectory_plots: int = 4,
) -> ReportFiles:
    """Write ``report.md``, ``report.csv``, ``episodes.json`` and the plots into ``out_dir``.

    Raises:
        OutputError: A file cannot be written (``out_dir`` is made if missing).
    """
    out = ensure_dir(out_dir)
    recs = list(records)
    rows = summarise(recs)
    md = write_text(out / "report.md", _markdown(rows, recs, meta or {}))
    table = io.StringIO(newline="")
    w = csv.DictWriter(table, fieldnames=list(CSV_COLUMNS))
    w.writeheader()
    for r in rows:
        w.writerow({c: (round(r[c], 4) if isinstance(r[c], float) else r[c]) for c in CSV_COLUMNS})
    cp = write_text(out / "report.csv", table.getvalue())
    ej = write_text(out / "episodes.json", json.dumps(recs, indent=1))
    plots = [_bar_plot(rows, out / "sr_by_level.png")]
    plots += _trajectory_plots(recs, out, trajectory_plots)
    return ReportFiles(md, cp, ej, tuple(plots))
