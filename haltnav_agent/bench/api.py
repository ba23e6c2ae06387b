"""The benchmark in one call: load a suite, run it (resumably), write the report."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from haltnav_agent.bench.methods import Observe
from haltnav_agent.bench.report import ReportFiles, report_markdown, write_report
from haltnav_agent.bench.runner import EPISODES_FILE, BenchConfig, BenchRun, run_bench
from haltnav_agent.bench.suite import load_suite
from haltnav_agent.bench.tasks import expand_episodes
from haltnav_agent.errors import OutputError
from haltnav_agent.executor.sim.profiles import get_profile
from haltnav_agent.planning.budget import StepBudget

__all__ = ["BenchReport", "run_and_report"]


@dataclass(frozen=True)
class BenchReport:
    """A finished benchmark and what became of its report files.

    Attributes:
        status: ``written``, or ``write_failed`` (the episodes are recorded; the report is not).
        run: The run (records, resumed and retried counts, skipped log lines).
        markdown: The report text (as ``report.md`` holds it, or would).
        files: Where the report went, if it was written.
        error: Why it was not.
        notes: What a person should know about the resume (skipped lines, retried errors)
            and about the task maps (changed since the tasks were made, when accepted).
    """

    status: Literal["written", "write_failed"]
    run: BenchRun
    markdown: str
    files: ReportFiles | None = None
    error: OutputError | None = None
    notes: tuple[str, ...] = ()

    @property
    def errored(self) -> int:
        """Episodes recorded with status ``error`` (they ran into an exception, not a failure)."""
        return sum(1 for r in self.run.records if r.get("status") == "error")

    @property
    def all_errored(self) -> bool:
        """True when there were episodes and every one of them ended in an error."""
        return bool(self.run.records) and self.errored == len(self.run.records)

    def first_error(self) -> str:
        """The error text of the first errored episode (empty when none)."""
        return next(
            (f"{r['key']}: {r.get('error', '')}" for r in self.run.records
             if r.get("status") == "error"),
            "",
        )  # fmt: skip


def run_and_report(
    suite: str,
    out_dir: str | Path,
    *,
    methods: Sequence[str] = ("haltnav",),
    levels: Sequence[str] = ("L0", "L1", "L2", "L2p"),
    settings: Sequence[str] = ("B", "O"),
    workers: int = 2,
    engine: str = "local",
    limit: int | None = None,
    llm: str = "route",
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    snippet_budget: StepBudget | None = None,
    scorer: str | None = None,
    scorer_options: Mapping[str, Any] | None = None,
    accept_changed_maps: bool = False,
    profile: str = "realistic",
    noise_scale: float = 1.0,
    policy: str = "builtin",
    observe: Observe | None = None,
    real_maps: str | Path | None = None,
    hide_objects: bool = False,
    detector: str = "sim",
    detector_options: Mapping[str, Any] | None = None,
) -> BenchReport:
    """Run ``suite`` (a suite name or a JSONL file) and write the report into ``out_dir``.

    Suite names are :func:`~haltnav_agent.bench.suite.load_suite`'s.

    ``scorer`` (a registry name, with ``scorer_options``) is the full monitor's visual scorer;
    None keeps the default (depth geometry). A task map whose geometry changed since its
    tasks were made is refused unless ``accept_changed_maps``. ``profile`` is the world profile
    (``realistic`` by default; ``ideal`` is the reference world), its noise times
    ``noise_scale``; ``policy`` the local policy by registry name or URL. ``observe`` watches
    each dispatcher episode that runs (see :class:`~haltnav_agent.bench.runner.BenchConfig`).
    ``real_maps`` is the folder of the built-in suite's real buildings
    (:func:`~haltnav_agent.bench.suite.real_maps_dir` says where it is looked for otherwise).
    ``hide_objects`` keeps the objects in the world but not in the dispatcher's map;
    ``detector`` (a registry name, with ``detector_options``) looks for objects in room searches.

    Raises:
        UserError: A bad suite, method, engine or scorer; a task map that cannot be found or
            has changed.
        OutputError: ``out_dir`` or its episode log cannot be written; a report that cannot be
            written is returned as ``write_failed`` instead, with its text.
    """
    loaded = load_suite(suite, real_maps=real_maps, accept_changed_maps=accept_changed_maps)
    tasks = list(loaded.tasks[: limit if limit is not None else None])
    cfg = BenchConfig(
        methods=tuple(methods), levels=tuple(levels), settings=tuple(settings),
        workers=workers, engine=engine, llm=llm, seed=seed, snippet_budget=snippet_budget,
        scorer=scorer, scorer_options=scorer_options, profile=profile,
        noise_scale=noise_scale, policy=policy,
        observe=observe, hide_objects=hide_objects, detector=detector,
        detector_options=detector_options,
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
        "suite": suite, "tasks": len(tasks),
        **({"real buildings from": str(loaded.real_maps)} if loaded.real_maps else {}),
        "episodes": len(run.records),
        "ran now": run.ran, "resumed (already done)": run.skipped,
        "methods": ", ".join(methods), "dispatcher": llm,
        "profile": get_profile(profile, noise_scale).label, "local policy": policy,
        **({"visual scorer": scorer} if scorer is not None else {}),
        **({"object detector": detector} if detector != "sim" else {}), "engine": engine,
        "workers": workers, "seed": seed, "wall time (s)": round(time.perf_counter() - began, 1),
        "success radius": "3.0 m geodesic (strict), STOP = finish(success=true)",
    }  # fmt: skip
    notes = list(loaded.notes)
    if run.retried:
        meta["retried (status error before)"] = run.retried
        notes.append(f"retried {run.retried} episode(s) recorded with status error")
    if run.superseded:
        meta["run again (recorded with other settings)"] = run.superseded
        notes.append(
            f"ran {run.superseded} episode(s) again: recorded before with other settings "
            "(dispatcher, scorer, seed or budgets); the newest record counts"
        )
    if run.bad_lines:
        log = Path(out_dir) / EPISODES_FILE
        lines = _lines(run.bad_lines)
        meta[f"unreadable {EPISODES_FILE} lines skipped"] = lines
        notes.append(
            f"skipped {lines} of {log}: not episode records; their episodes were run again "
            "(the lines are kept; remove them to silence this)"
        )
    text = report_markdown(run.records, meta)
    try:
        files = write_report(run.records, out_dir, meta=meta)
    except OutputError as exc:
        return BenchReport("write_failed", run, text, error=exc, notes=tuple(notes))
    return BenchReport("written", run, text, files, notes=tuple(notes))


def _lines(numbers: Sequence[int], shown: int = 10) -> str:
    more = f" and {len(numbers) - shown} more" if len(numbers) > shown else ""
    word = "line" if len(numbers) == 1 else "lines"
    return f"{len(numbers)} {word} ({', '.join(map(str, numbers[:shown]))}{more})"
