"""The noise sweep: one benchmark per noise scale of a profile, and SR plotted against it.

Each scale runs in its own folder under the output folder (``scale_0.5`` ...), so a sweep
resumes like a benchmark does. ``sweep.csv`` holds SR (B, O and both) per method and scale,
``sr_vs_noise.png`` the plot.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from haltnav_agent.bench.api import BenchReport, run_and_report
from haltnav_agent.errors import UserError
from haltnav_agent.outputs import ensure_dir, write_image, write_text

__all__ = ["SweepResult", "plot_sweep", "run_sweep", "sweep_rows"]

SWEEP_COLUMNS = ("scale", "method", "episodes", "sr", "sr_B", "sr_O", "false_halts_per_ep")


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep.

    Attributes:
        status: ``written`` (every scale's report and the sweep files), or ``partial`` (some
            scale's report could not be written; its episodes are recorded).
        rows: One per (scale, method): SR in percent over all, B and O episodes.
        csv: ``sweep.csv``.
        plot: ``sr_vs_noise.png``.
        reports: Each scale's benchmark report.
    """

    status: str
    rows: tuple[dict[str, Any], ...]
    csv: Path
    plot: Path
    reports: tuple[BenchReport, ...]


def sweep_rows(scale: float, records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """SR per method of one scale's records (errors count as failures)."""
    by: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        m = by[str(r["method"])]
        m[str(r["setting"])].append(float(r.get("sr") or 0.0))
        m["fh"].append(float(r.get("false_halts") or 0.0))

    def pct(xs: list[float]) -> float:
        return 100.0 * sum(xs) / len(xs) if xs else math.nan

    rows = []
    for method, d in sorted(by.items()):
        both = d["B"] + d["O"]
        rows.append({
            "scale": scale, "method": method, "episodes": len(both), "sr": pct(both),
            "sr_B": pct(d["B"]), "sr_O": pct(d["O"]),
            "false_halts_per_ep": sum(d["fh"]) / len(d["fh"]) if d["fh"] else math.nan,
        })  # fmt: skip
    return rows


_COLOURS = ((180, 120, 40), (40, 90, 220), (60, 160, 60), (150, 60, 160), (20, 160, 200))


def plot_sweep(rows: Sequence[dict[str, Any]], path: Path, profile: str = "") -> Path:
    """SR (all episodes) against the noise scale, one line per method."""
    w, h, pad = 640, 420, 60
    img = np.full((h, w, 3), 255, np.uint8)
    scales = sorted({float(r["scale"]) for r in rows}) or [0.0, 1.0]
    lo, hi = scales[0], max(scales[-1], scales[0] + 1e-6)

    def xy(s: float, v: float) -> tuple[int, int]:
        x = pad + (s - lo) / (hi - lo) * (w - 2 * pad - 120)
        return int(x), int(h - pad - v / 100.0 * (h - 2 * pad))

    for pct in (0, 25, 50, 75, 100):
        y = xy(lo, pct)[1]
        cv2.line(img, (pad, y), (w - pad - 120, y), (225, 225, 225), 1)
        cv2.putText(img, str(pct), (15, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    for s in scales:
        x = xy(s, 0)[0]
        cv2.putText(img, f"{s:g}x", (x - 10, h - pad + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 0, 0), 1)  # fmt: skip
    methods = sorted({str(r["method"]) for r in rows})
    for i, meth in enumerate(methods):
        col = _COLOURS[i % len(_COLOURS)]
        pts = sorted((float(r["scale"]), float(r["sr"])) for r in rows if r["method"] == meth)
        pts = [p for p in pts if not math.isnan(p[1])]
        for a, b in zip(pts, pts[1:], strict=False):
            cv2.line(img, xy(*a), xy(*b), col, 2)
        for p in pts:
            cv2.circle(img, xy(*p), 4, col, -1)
        cv2.putText(img, meth[:18], (w - pad - 110, pad + 20 * i), cv2.FONT_HERSHEY_SIMPLEX,
                    0.42, col, 1)  # fmt: skip
    title = f"SR (%) against noise scale{' of ' + profile if profile else ''}"
    cv2.putText(img, title, (pad, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1)
    return write_image(path, img)


def run_sweep(
    suite: str,
    out_dir: str | Path,
    scales: Sequence[float],
    *,
    profile: str = "realistic",
    progress: Callable[[float, int, int], None] | None = None,
    **bench: Any,
) -> SweepResult:
    """Run the benchmark at each noise scale of ``profile`` and plot SR against the scale.

    Args:
        suite: ``builtin`` or a task file.
        out_dir: The sweep's folder (each scale in ``scale_<k>`` under it).
        scales: Noise multiples, e.g. ``0, 0.5, 1, 1.5, 2``.
        profile: The profile whose noise is scaled.
        progress: Called with (scale, done, total) as episodes finish.
        **bench: Further :func:`run_and_report` arguments (methods, levels, workers ...).

    Raises:
        UserError: No scale, a negative one, or what :func:`run_and_report` refuses.
    """
    if not scales:
        raise UserError("a sweep needs at least one noise scale")
    bad = [s for s in scales if s < 0 or not math.isfinite(s)]
    if bad:
        raise UserError(f"noise scales must be finite and >= 0, got {bad}")
    out = ensure_dir(out_dir)
    rows: list[dict[str, Any]] = []
    reports = []
    for k in scales:
        tick = None
        if progress is not None:

            def tick(done: int, total: int, _k: float = k) -> None:
                progress(_k, done, total)

        rep = run_and_report(
            suite, out / f"scale_{k:g}", profile=profile, noise_scale=k, progress=tick, **bench
        )
        reports.append(rep)
        rows += sweep_rows(k, rep.run.records)
    table = io.StringIO(newline="")
    wr = csv.DictWriter(table, fieldnames=list(SWEEP_COLUMNS))
    wr.writeheader()
    for r in rows:
        wr.writerow(
            {c: (round(r[c], 3) if isinstance(r[c], float) else r[c]) for c in SWEEP_COLUMNS}
        )
    cp = write_text(out / "sweep.csv", table.getvalue())
    plot = plot_sweep(rows, out / "sr_vs_noise.png", profile)
    status = "written" if all(r.status == "written" for r in reports) else "partial"
    return SweepResult(status, tuple(rows), cp, plot, tuple(reports))
