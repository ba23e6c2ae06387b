"""The dataset card (CARD.md): what a synthesized halting dataset holds and how to load it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from haltnav_agent.synth.types import DatasetSummary

__all__ = ["render_card"]

_SPLITS = ("train", "val", "test")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def render_card(summary: DatasetSummary, notes: Mapping[str, str] | None = None) -> str:
    """Markdown with totals, per-split and per-kind counts, provenance and the file layout."""
    c = summary.counts
    kinds = sorted({k for _, k, _ in c}, key=lambda k: (k != "none", k))
    halt = sum(v for (_, _, lab), v in c.items() if lab == "halt")
    lines = [
        "# HaltNav halting dataset",
        "",
        "Frames labelled `halt` (the way to the snippet's target passage is blocked) or `no_halt`",
        "(it is free; the assistant answers `continue`), each with its plan context.",
        "",
        f"- frames: **{summary.total}** (halt {halt}, no_halt {summary.total - halt})",
        f"- scenes: {sum(summary.scenes.values())} (split by scene: no scene is in two splits)",
        "- sources: " + ", ".join(f"{k} {v}" for k, v in sorted(summary.sources.items())),
        "- maps: " + ", ".join(f"{k} {v}" for k, v in sorted(summary.maps.items())),
    ]
    for key, val in (notes or {}).items():
        lines.append(f"- {key}: {val}")
    lines += ["", "## Splits", ""]
    rows = []
    for s in _SPLITS:
        h = sum(v for (sp, _, lab), v in c.items() if sp == s and lab == "halt")
        n = summary.frames.get(s, 0)
        rows.append([s, str(n), str(summary.scenes.get(s, 0)), str(h), str(n - h)])
    lines += _table(["split", "frames", "scenes", "halt", "no_halt"], rows)
    lines += ["", "## Obstacle kind by label", ""]
    rows = []
    for k in kinds:
        h = sum(v for (_, kk, lab), v in c.items() if kk == k and lab == "halt")
        n = sum(v for (_, kk, _), v in c.items() if kk == k)
        rows.append([k, str(h), str(n - h), str(n)])
    lines += _table(["obstacle_kind", "halt", "no_halt", "total"], rows)
    lines += ["", "## Obstacle kind by split and label", ""]
    header = ["obstacle_kind"] + [f"{s} {lab}" for s in _SPLITS for lab in ("halt", "no_halt")]
    rows = [
        [k] + [str(c.get((s, k, lab), 0)) for s in _SPLITS for lab in ("halt", "no_halt")]
        for k in kinds
    ]
    lines += _table(header, rows)
    if summary.placements:
        lines += [
            "",
            "## Placement",
            "",
            "`aside`: an obstacle in view that leaves the way free.",
            "",
        ]
        rows = [[p, lab, str(v)] for (p, lab), v in sorted(summary.placements.items())]
        lines += _table(["placement", "label", "frames"], rows)
    lines += [
        "",
        "## Files",
        "",
        "- `train.jsonl`, `val.jsonl`, `test.jsonl`: TRL conversational layout, one example per",
        '  line: `messages` (user content `[{"type": "image"}, {"type": "text", ...}]`, assistant',
        "  `halt` or `continue`), `images` (paths relative to this folder) and `meta` (label,",
        "  obstacle kind, placement, scene, pose, passage, route, distance and bearing).",
        "- `images/<id>.png` RGB; `images/<id>_depth.png` depth as 16-bit PNG in millimetres.",
        "- `llamafactory/*.jsonl` + `dataset_info.json`: the same examples in LLaMA-Factory's",
        "  sharegpt layout (`<image>` placeholder); use `--dataset_dir <this folder> --dataset",
        "  haltnav_train`.",
        "",
    ]
    return "\n".join(lines)
