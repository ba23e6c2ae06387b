"""Runs a benchmark: episodes in a local process pool (default) or on Ray, resumably.

Each finished episode is appended to ``episodes.jsonl`` in the output folder and flushed at
once, so an interrupted run loses nothing: the next run with the same folder skips every episode
already recorded with the same settings. Each record carries a ``resume_key``, a hash of
everything its result depends on (the task as stored, level, setting, method, seed, dispatcher
and its options, step budgets, scorer and its options): a record made with other settings does
not count as done, so a resumed run with another ``--scorer`` or ``--llm`` runs its episodes
again instead of reusing the old results. Lines that are not episode records (a torn last line
from a kill, a stray ``{}``, bytes that are not UTF-8) are skipped and reported by line number,
and their episodes run again; so do episodes recorded with status ``error``. The file is only
ever appended to, so the lines that were skipped stay for a person to look at; the newest
record of a key counts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from haltnav_agent.bench.methods import METHODS, Observe, run_episode_spec
from haltnav_agent.bench.tasks import BenchTask, EpisodeSpec, expand_episodes
from haltnav_agent.bench.workers import orphan_safe_pool
from haltnav_agent.errors import DependencyMissing, OutputError, UserError
from haltnav_agent.executor.sim.profiles import get_profile
from haltnav_agent.outputs import ensure_dir, output_errors
from haltnav_agent.planning.budget import StepBudget
from haltnav_agent.registry import POLICIES, SCORERS

__all__ = [
    "BenchConfig",
    "BenchRun",
    "EpisodeLog",
    "EpisodeSettings",
    "load_records",
    "read_episode_log",
    "resume_key",
    "run_bench",
]

EPISODES_FILE = "episodes.jsonl"

# What the report reads from every record; a line without these is not a record.
_RECORD_FIELDS: dict[str, type | tuple[type, ...]] = {
    "key": str, "method": str, "task_id": str, "level": str, "setting": str, "status": str,
    "sr": (int, float),
}  # fmt: skip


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
        snippet_budget: Step budget of each snippet (``None``: the Navigator's default).
        scorer: The full monitor's visual scorer by registry name (None: the default).
        scorer_options: Its constructor options.
        profile: The world profile (``ideal``, ``realistic``, ``harsh``).
        noise_scale: Multiplies the profile's noise (the sweep; 1.0: as documented).
        policy: The local policy by registry name or URL.
        hide_objects: Keep the objects in the world but not in the dispatcher's map: object
            goals are searched for (a suite dimension: records carry it, resume tells it apart).
        detector: The object detector of room searches by registry name (``sim``: the
            simulator's objects the camera sees, with its noise).
        detector_options: Its constructor options.
        observe: Called with each dispatcher episode's navigator and episode key before it runs
            (a recorder); it must pickle (a module-level function or a partial of one) to reach
            the workers. Episodes resumed from the log do not run, so it never sees them.
    """

    methods: tuple[str, ...] = ("haltnav",)
    levels: tuple[str, ...] = ("L0", "L1", "L2", "L2p")
    settings: tuple[str, ...] = ("B", "O")
    workers: int = 1
    engine: str = "local"
    llm: str = "route"
    llm_options: Mapping[str, Any] | None = None
    seed: int = 0
    max_steps: int = 3000
    snippet_budget: StepBudget | None = None
    scorer: str | None = None
    scorer_options: Mapping[str, Any] | None = None
    profile: str = "realistic"
    noise_scale: float = 1.0
    policy: str = "builtin"
    observe: Observe | None = None
    hide_objects: bool = False
    detector: str = "sim"
    detector_options: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class BenchRun:
    """A finished (or resumed) run: every record in the output folder.

    Attributes:
        out_dir: The output folder.
        records: The newest record of each episode of this run's tasks.
        ran: Episodes run now (new ones, retried errors, and those of skipped lines).
        skipped: Episodes already recorded, not run again.
        retried: Of ``ran``, episodes whose earlier record had status ``error``.
        bad_lines: 1-based numbers of the lines of ``episodes.jsonl`` that are not records.
        superseded: Of ``ran``, episodes recorded before with other settings (another
            ``resume_key``: dispatcher, scorer, seed, budgets or the task itself changed).
    """

    out_dir: Path
    records: tuple[dict[str, Any], ...]
    ran: int
    skipped: int
    retried: int = 0
    bad_lines: tuple[int, ...] = ()
    superseded: int = 0


@dataclass(frozen=True)
class EpisodeLog:
    """What ``episodes.jsonl`` holds.

    Attributes:
        status: ``missing`` (no file yet), ``ok``, or ``damaged`` (some lines are not records).
        records: The records, in file order (a key may repeat; the last one is the newest).
        bad_lines: 1-based numbers of the lines that are not records.
    """

    status: Literal["missing", "ok", "damaged"]
    records: tuple[dict[str, Any], ...] = ()
    bad_lines: tuple[int, ...] = ()

    def latest(self) -> dict[str, dict[str, Any]]:
        """The newest record of each key."""
        return {r["key"]: r for r in self.records}


def _record(raw: bytes) -> dict[str, Any] | None:
    try:
        rec = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(rec, dict):
        return None
    ok = all(
        isinstance(rec.get(k), t) and not isinstance(rec.get(k), bool)
        for k, t in _RECORD_FIELDS.items()
    )
    return rec if ok else None


def read_episode_log(out_dir: str | Path) -> EpisodeLog:
    """Read ``episodes.jsonl`` in ``out_dir``, skipping (and numbering) lines that are not records.

    Raises:
        OutputError: ``episodes.jsonl`` is a folder or cannot be read.
    """
    path = Path(out_dir) / EPISODES_FILE
    if path.is_dir():
        raise OutputError(
            path, "it is a folder, not the episode log",
            hint="move it away, or choose another --out folder",
        )  # fmt: skip
    with output_errors(path):
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return EpisodeLog("missing")
    records: list[dict[str, Any]] = []
    bad: list[int] = []
    for number, raw in enumerate(data.split(b"\n"), start=1):
        if not raw.strip():
            continue
        rec = _record(raw)
        if rec is None:
            bad.append(number)
        else:
            records.append(rec)
    return EpisodeLog("damaged" if bad else "ok", tuple(records), tuple(bad))


def _ends_torn(path: Path) -> bool:
    if not path.is_file() or not path.stat().st_size:
        return False
    with path.open("rb") as fh:
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) != b"\n"


def load_records(out_dir: Path) -> list[dict[str, Any]]:
    """The episode records in ``out_dir``, newest per key (lines that are not records skipped)."""
    return list(read_episode_log(out_dir).latest().values())


@dataclass(frozen=True)
class EpisodeSettings:
    """Everything besides the episode spec that an episode's result depends on.

    Not the workers or the engine: they change how fast, never what. ``observe`` (a recorder)
    travels here to the workers but is no part of :func:`resume_key`: it watches, never changes.
    """

    llm: str = "route"
    llm_options: Mapping[str, Any] | None = None
    max_steps: int = 3000
    snippet_budget: StepBudget | None = None
    scorer: str | None = None
    scorer_options: Mapping[str, Any] | None = None
    profile: str = "ideal"
    noise_scale: float = 1.0
    policy: str = "builtin"
    observe: Observe | None = None
    hide_objects: bool = False
    detector: str = "sim"
    detector_options: Mapping[str, Any] | None = None

    @classmethod
    def of(cls, cfg: BenchConfig) -> EpisodeSettings:
        """The settings a benchmark configuration runs its episodes with."""
        return cls(
            cfg.llm, dict(cfg.llm_options or {}), cfg.max_steps, cfg.snippet_budget,
            cfg.scorer, dict(cfg.scorer_options or {}), cfg.profile, cfg.noise_scale, cfg.policy,
            cfg.observe, cfg.hide_objects, cfg.detector, dict(cfg.detector_options or {}),
        )  # fmt: skip


def resume_key(spec: EpisodeSpec, settings: EpisodeSettings) -> str:
    """A hash of everything an episode's result depends on.

    Records whose ``resume_key`` differs from the current run's are run again on resume.
    """
    st = settings
    budget = dataclasses.asdict(st.snippet_budget) if st.snippet_budget is not None else None
    what = {
        "spec": spec.model_dump(mode="json"), "llm": st.llm,
        "llm_options": dict(st.llm_options or {}), "max_steps": st.max_steps,
        "snippet_budget": budget, "scorer": st.scorer,
        "scorer_options": dict(st.scorer_options or {}),
    }  # fmt: skip
    # Keys added later join only when they differ from what older runs implied, so records
    # made before them (ideal world, built-in policy) still resume.
    if (st.profile, st.noise_scale) != ("ideal", 1.0):
        what["profile"] = [st.profile, st.noise_scale]
    if st.policy != "builtin":
        what["policy"] = st.policy
    if st.hide_objects:
        what["hide_objects"] = True
    if (st.detector, dict(st.detector_options or {})) != ("sim", {}):
        what["detector"] = [st.detector, dict(st.detector_options or {})]
    # default=str: an option that is no JSON value (a path) still counts by its text.
    text = json.dumps(what, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _run(spec_json: str, settings: EpisodeSettings) -> str:
    spec = EpisodeSpec.model_validate_json(spec_json)
    st = settings
    try:
        rec = run_episode_spec(
            spec, llm=st.llm, llm_options=st.llm_options, max_steps=st.max_steps,
            snippet_budget=st.snippet_budget, scorer=st.scorer, scorer_options=st.scorer_options,
            profile=get_profile(st.profile, st.noise_scale), policy=st.policy, observe=st.observe,
            hide_objects=st.hide_objects, detector=st.detector,
            detector_options=st.detector_options,
        )  # fmt: skip
    except Exception as exc:  # one broken episode is recorded as such, not a lost run
        rec = {
            "key": spec.key, "method": spec.method, "task_id": spec.task.task_id,
            "map": spec.task.map, "difficulty": spec.task.difficulty, "level": spec.level,
            "setting": spec.setting, "status": "error", "error": f"{type(exc).__name__}: {exc}",
            "sr": 0.0, "spl": 0.0, "os": 0.0, "ne": None, "stop_called": False,
        }  # fmt: skip
    rec["resume_key"] = resume_key(spec, settings)
    return json.dumps(rec)


def _done(record: dict[str, Any] | None, key: str) -> bool:
    """Whether ``record`` is a finished episode of the same settings (not an error)."""
    return record is not None and record["status"] != "error" and record.get("resume_key") == key


def _local(todo: Sequence[EpisodeSpec], cfg: BenchConfig, emit: Callable[[str], None]) -> None:
    st = EpisodeSettings.of(cfg)
    if cfg.workers <= 1:
        for spec in todo:
            emit(_run(spec.model_dump_json(), st))
        return
    with orphan_safe_pool(cfg.workers) as pool:
        pending: set[Future[str]] = set()
        it = iter(todo)
        # Keep a bounded number in flight so an interrupt loses at most a few episodes.
        for spec in it:
            pending.add(pool.submit(_run, spec.model_dump_json(), st))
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
        st = EpisodeSettings.of(cfg)
        refs = [remote.remote(s.model_dump_json(), st) for s in todo]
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

    Raises:
        UserError: An unknown method or engine.
        OutputError: ``out_dir`` or its episode log cannot be written (what was recorded stays;
            run again to resume).
    """
    cfg = config or BenchConfig()
    unknown = [m for m in cfg.methods if m not in METHODS]
    if unknown:
        raise UserError(f"unknown method(s) {', '.join(unknown)}; choose from {', '.join(METHODS)}")
    if cfg.engine not in ("local", "ray"):
        raise UserError(f"unknown engine {cfg.engine!r}: use local or ray")
    if cfg.scorer is not None:
        SCORERS.part(cfg.scorer)  # an unknown name fails here, before any episode runs
    get_profile(cfg.profile, cfg.noise_scale)  # so does an unknown profile or a bad scale
    if not cfg.policy.startswith(("http://", "https://")):
        POLICIES.part(cfg.policy)
    out = ensure_dir(out_dir)
    task_list = list(tasks)[: limit if limit is not None else None]
    log = read_episode_log(out)
    before = log.latest()
    specs = list(expand_episodes(task_list, cfg.methods, cfg.levels, cfg.settings, seed=cfg.seed))
    st = EpisodeSettings.of(cfg)
    todo = [s for s in specs if not _done(before.get(s.key), resume_key(s, st))]
    retried = sum(1 for s in todo if s.key in before and before[s.key]["status"] == "error")
    superseded = sum(1 for s in todo if s.key in before) - retried
    path = out / EPISODES_FILE
    with output_errors(path):
        # A torn last line (killed mid-write) would glue onto the next record: end it first.
        if _ends_torn(path):
            with path.open("ab") as f:
                f.write(b"\n")
        log_file = path.open("a", encoding="utf-8")

    def emit(line: str) -> None:
        with output_errors(path):
            log_file.write(line + "\n")
            log_file.flush()
            os.fsync(log_file.fileno())
        if progress is not None:
            progress(json.loads(line))

    try:
        (_ray if cfg.engine == "ray" else _local)(todo, cfg, emit)
    finally:
        with output_errors(path):  # closing flushes what a failed write left in the buffer
            log_file.close()
    keys = {s.key for s in specs}
    records = tuple(r for k, r in read_episode_log(out).latest().items() if k in keys)
    return BenchRun(
        out, records, len(todo), len(specs) - len(todo), retried=retried,
        bad_lines=log.bad_lines, superseded=superseded,
    )  # fmt: skip
