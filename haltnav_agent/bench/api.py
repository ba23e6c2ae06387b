"""The benchmark in one call: load a suite, run it (resumably), write the report."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from haltnav_agent.bench.generate import builtin_suite_path
from haltnav_agent.bench.report import ReportFiles, write_report
from haltnav_agent.bench.runner import BenchConfig, run_bench
from haltnav_agent.bench.tasks import expand_episodes, load_tasks

__all__ = ["run_and_report"]


def run_and_report(
    suite: str,
    out_dir: str | Path,
    *,
    methods: Sequence[str] = ("haltnav",),
    levels: Sequence[str] = ("L0", "L1", "L2"),
    settings: Sequence[str] = ("B", "O"),
    workers: int = 2,
    engine: str = "local",
    limit: int | None = None,
    llm: str = "route",
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    scorer: str | None = None,
    scorer_options: Mapping[str, Any] | None = None,
) -> ReportFiles:
    """Run ``suite`` (``builtin`` or a JSONL file) and write the report into ``out_dir``.

    ``scorer`` (a registry name, with ``scorer_options``) is the full monitor's visual scorer;
    None keeps the default (depth geometry).
    """
    path = builtin_suite_path() if suite == "builtin" else Path(suite)
    tasks = load_tasks(path)[: limit if limit is not None else None]
    cfg = BenchConfig(
        methods=tuple(methods), levels=tuple(levels), settings=tuple(settings),
        workers=workers, engine=engine, llm=llm, seed=seed, scorer=scorer,
        scorer_options=scorer_options,
    )  # fmt: skip
    total = sum(1 for _ in expand_episodes(tasks, cfg.methods, cfg.levels, cfg.settings))
    count = {"n": 0}

    def tick(_: dict[str, object]) -> None:
        count["n"] += 1
        if progress is not None:
            progress(count["n"], total)

    began = time.perf_counter()
    run = run_bench(tasks, out_dir, cfg, progress=tick)
    meta = {
        "suite": str(path), "tasks": len(tasks), "episodes": len(run.records),
        "ran now": run.ran, "resumed (already done)": run.skipped,
        "methods": ", ".join(methods), "dispatcher": llm,
        **({"visual scorer": scorer} if scorer is not None else {}), "engine": engine,
        "workers": workers, "seed": seed, "wall time (s)": round(time.perf_counter() - began, 1),
        "success radius": "3.0 m geodesic (strict), STOP = finish()",
    }  # fmt: skip
    return write_report(run.records, out_dir, meta=meta)
