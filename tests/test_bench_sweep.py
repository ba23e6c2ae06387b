"""The noise sweep's table and plot (the benchmark runs themselves are the runner's tests)."""

from __future__ import annotations

import math

import cv2
import pytest

from haltnav_agent.bench.report import report_markdown
from haltnav_agent.bench.sweep import plot_sweep, run_sweep, sweep_rows
from haltnav_agent.errors import UserError


def _rec(method: str, setting: str, sr: float, **kw: object) -> dict[str, object]:
    return {"key": f"{method}/t/L0/{setting}", "method": method, "task_id": "t", "level": "L0",
            "setting": setting, "status": "ok", "sr": sr, "map": "m", **kw}  # fmt: skip


def test_sweep_rows_give_sr_per_method_and_setting() -> None:
    recs = [_rec("a", "B", 1.0), _rec("a", "O", 0.0, false_halts=2), _rec("b", "B", 0.0)]
    rows = {r["method"]: r for r in sweep_rows(0.5, recs)}
    assert rows["a"]["sr"] == 50.0 and rows["a"]["sr_B"] == 100.0 and rows["a"]["sr_O"] == 0.0
    assert rows["a"]["false_halts_per_ep"] == 1.0 and rows["a"]["scale"] == 0.5
    assert math.isnan(rows["b"]["sr_O"]) and rows["b"]["episodes"] == 1


def test_the_plot_is_an_image_with_one_line_per_method(tmp_path) -> None:
    rows = sweep_rows(0.0, [_rec("a", "B", 1.0)]) + sweep_rows(2.0, [_rec("a", "B", 0.0)])
    img = cv2.imread(str(plot_sweep(rows, tmp_path / "p.png", "realistic")))
    assert img is not None and img.shape == (420, 640, 3)
    assert (img != 255).any(axis=2).sum() > 500  # axes, labels and the line were drawn


def test_bad_scales_are_refused_before_anything_runs(tmp_path) -> None:
    with pytest.raises(UserError, match="at least one"):
        run_sweep("builtin", tmp_path, [])
    with pytest.raises(UserError, match=r">= 0, got \[-1.0\]"):
        run_sweep("builtin", tmp_path, [0.0, -1.0])
    assert not any(tmp_path.iterdir())


def test_the_report_counts_halts_by_kind_false_halts_and_recovery() -> None:
    recs = [
        _rec(
            "haltnav", "B", 1.0, halt_kinds=["visual"], false_halts=1, recovery_steps=24,
            false_halt_causes={"walker": 1},
        ),
        _rec("haltnav", "O", 1.0, halt_kinds=["collision", "visual"], false_halts=0),
    ]  # fmt: skip
    md = report_markdown(recs)
    # Kinds, false halts, false halts by cause (walker, clutter, obstacle, none), recoveries.
    assert "| haltnav | B | 1 | 0.00 | 1.00 | 1.00 | 1.00 | 0.00 | 0.00 | 0.00 | 24.0 | 0.0 |" in md
    assert "| haltnav | O | 1 | 1.00 | 1.00 | 0.00 | 0.00 | 0.00 | 0.00 | 0.00 | 0.0 | 0.0 |" in md
