"""Runs a benchmark: episodes in a local process pool (default) or on Ray, resumably.

Each finished episode is appended to ``episodes.jsonl`` in the output folder and flushed at
once, so an interrupted run loses nothing: the next run with the same folder skips every episode
already recorded (a torn last line from a kill is ignored and redone).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from haltnav_agent.bench.methods import METHODS, run_episode_spec
from haltnav_agent.bench.tasks import BenchTask, EpisodeSpec, expand_episodes
from haltnav_agent.errors import DependencyMissing, UserError
from haltnav_agent.registry import SCORERS

__all__ = ["BenchConfig", "BenchRun", "load_records", "run_bench"]

EPISODES_FILE = "episodes.jsonl"


@dataclass(frozen=True)
class BenchConfig:
    """What to run.

    Attributes:
        methods: Method names (see ``METHODS``).
        levels: Instruction levels.
        settings: ``B`` and/or ``O``.
        workers: Parallel workers.
        engine: ``local`` (process pool) or ``ray``.
        llm: Dispatcher backend name for the HaltNav methods.
        llm_options: Its keyword arguments.
        seed: Seed of the policies' noise (deterministic runs).
        max_steps: Step budget per episode.
        scorer: The full monitor's visual scorer by registry name (None: the default).
        scorer_options: Its constructor options.
    """

    methods: tuple[str, ...] = ("haltnav",)
    levels: tuple[str, ...] = ("L0", "L1", "L2")
    settings: tuple[str, ...] = ("B", "O")
    workers: int = 1
    engine: str = "local"
    llm: str = "route"
    llm_options: Mapping[str, Any] | None = None
    seed: int = 0
    max_steps: int = 3000
    scorer: str | None = None
    scorer_options: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class BenchRun:
    """A finished (or resumed) run: every record in the output folder."""

    out_dir: Path
    records: tuple[dict[str, Any], ...]
    ran: int
    skipped: int


def load_records(out_dir: Path) -> list[dict[str, Any]]:
    """The episode records already in ``out_dir`` (a torn last line is ignored)."""
    path = out_dir / EPISODES_FILE
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def _run(
    spec_json: str,
    llm: str,
    llm_options: Mapping[str, Any] | None,
    max_steps: int,
    scorer: str | None = None,
    scorer_options: Mapping[str, Any] | None = None,
) -> str:
    spec = EpisodeSpec.model_validate_json(spec_json)
    try:
        rec = run_episode_spec(
            spec, llm=llm, llm_options=llm_options, max_steps=max_steps, scorer=scorer,
            scorer_options=scorer_options,
        )  # fmt: skip
    except Exception as exc:  # one broken episode is recorded as such, not a lost run
        rec = {
            "key": spec.key, "method": spec.method, "task_id": spec.task.task_id,
            "map": spec.task.map, "difficulty": spec.task.difficulty, "level": spec.level,
            "setting": spec.setting, "status": "error", "error": f"{type(exc).__name__}: {exc}",
            "sr": 0.0, "spl": 0.0, "os": 0.0, "ne": None, "stop_called": False,
        }  # fmt: skip
    return json.dumps(rec)


def _args(cfg: BenchConfig) -> tuple[Any, ...]:
    opts = dict(cfg.scorer_options or {})
    return (cfg.llm, dict(cfg.llm_options or {}), cfg.max_steps, cfg.scorer, opts)


def _local(todo: Sequence[EpisodeSpec], cfg: BenchConfig, emit: Callable[[str], None]) -> None:
    args = _args(cfg)
    if cfg.workers <= 1:
        for spec in todo:
            emit(_run(spec.model_dump_json(), *args))
        return
    with ProcessPoolExecutor(max_workers=cfg.workers) as pool:
        pending: set[Future[str]] = set()
        it = iter(todo)
        # Keep a bounded number in flight so an interrupt loses at most a few episodes.
        for spec in it:
            pending.add(pool.submit(_run, spec.model_dump_json(), *args))
            if len(pending) >= cfg.workers * 2:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    emit(f.result())
        for f in pending:
            emit(f.result())


def _ray(todo: Sequence[EpisodeSpec], cfg: BenchConfig, emit: Callable[[str], None]) -> None:
    try:
        import ray
    except ImportError:
        raise DependencyMissing("ray", "ray", "the Ray benchmark engine") from None
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=max(cfg.workers, 1), include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(_run)
        args = _args(cfg)
        refs = [remote.remote(s.model_dump_json(), *args) for s in todo]
        while refs:
            done, refs = ray.wait(refs, num_returns=1)
            for r in done:
                emit(ray.get(r))
    finally:
        if started:
            ray.shutdown()


def run_bench(
    tasks: Iterable[BenchTask],
    out_dir: str | Path,
    config: BenchConfig | None = None,
    *,
    limit: int | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> BenchRun:
    """Run every episode of ``tasks`` not yet recorded in ``out_dir``.

    Args:
        tasks: The physical tasks.
        out_dir: Output folder; reused to resume.
        config: Methods, levels, settings, workers, engine.
        limit: Only the first ``limit`` tasks.
        progress: Called with each finished record.
    """
    cfg = config or BenchConfig()
    unknown = [m for m in cfg.methods if m not in METHODS]
    if unknown:
        raise UserError(f"unknown method(s) {', '.join(unknown)}; choose from {', '.join(METHODS)}")
    if cfg.engine not in ("local", "ray"):
        raise UserError(f"unknown engine {cfg.engine!r}: use local or ray")
    if cfg.scorer is not None:
        SCORERS.part(cfg.scorer)  # an unknown name fails here, before any episode runs
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    task_list = list(tasks)[: limit if limit is not None else None]
    done = {r["key"] for r in load_records(out)}
    specs = list(expand_episodes(task_list, cfg.methods, cfg.levels, cfg.settings, seed=cfg.seed))
    todo = [s for s in specs if s.key not in done]
    path = out / EPISODES_FILE
    # A torn last line (killed mid-write) would glue onto the next record: end it first.
    if path.is_file() and path.stat().st_size and not path.read_bytes().endswith(b"\n"):
        with path.open("a", encoding="utf-8") as f:
            f.write("\n")
    with path.open("a", encoding="utf-8") as f:

        def emit(line: str) -> None:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
            if progress is not None:
                progress(json.loads(line))

        (_ray if cfg.engine == "ray" else _local)(todo, cfg, emit)
    keys = {s.key for s in specs}
    records = tuple(r for r in load_records(out) if r.get("key") in keys)
    return BenchRun(out, records, len(todo), len(specs) - len(todo))
