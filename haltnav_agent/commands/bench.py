"""CLI commands: ``haltnav bench`` (run the benchmark) and ``haltnav bench-tasks`` (make tasks)."""

from __future__ import annotations

import functools
import time
from typing import Any

import click

from haltnav_agent.commands.choices import RegistryChoice
from haltnav_agent.commands.common import (
    EXIT_FAILED,
    EXIT_OUTPUT,
    detector_options,
    fail,
    record_option,
    scorer_options,
    snippet_budget_options,
)
from haltnav_agent.errors import HaltnavError
from haltnav_agent.executor.sim.profiles import PROFILE_NAMES
from haltnav_agent.registry import LLMS, POLICIES

_SUITE_HELP = "builtin (bundled maps and real buildings), bundled, real, or a JSONL task file."
real_maps_option = click.option(
    "--real-maps", type=click.Path(file_okay=False), default=None,
    help="Folder of the built-in suite's real buildings (default: $HALTNAV_REAL_MAPS, else "
    "../shared/maps/real or shared/maps/real if there; left out when not found).",
)  # fmt: skip


def _csv(value: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in value.split(",") if v.strip())


@click.command("bench")
@click.option("--suite", default="builtin", show_default=True, help=_SUITE_HELP)
@click.option("--methods", default="haltnav", show_default=True, help="Comma-separated.")
@click.option(
    "--levels", default="L0,L1,L2,L2p", show_default=True,
    help="L2p (L2 as people ask) only runs for tasks that have it.",
)  # fmt: skip
@click.option("--settings", default="B,O", show_default=True)
@click.option("--workers", type=int, default=2, show_default=True)
@click.option("--engine", type=click.Choice(("local", "ray")), default="local", show_default=True)
@click.option("--limit", type=int, default=None, help="Only the first N tasks.")
@click.option(
    "--llm", type=RegistryChoice(LLMS), default="route", show_default=True,
    help="Dispatcher backend.",
)  # fmt: skip
@scorer_options(None)
@click.option(
    "--profile", type=click.Choice(PROFILE_NAMES), default="realistic", show_default=True,
    help="World profile: ideal (the reference), realistic (noisy robot, walkers) or harsh.",
)  # fmt: skip
@click.option(
    "--noise-scale", type=click.FloatRange(min=0.0), default=1.0, show_default=True,
    help="Multiply the profile's noise (0: ideal sensors and motion).",
)  # fmt: skip
@click.option(
    "--policy", type=RegistryChoice(POLICIES, urls=True), default="builtin", show_default=True,
    help="Local policy: a registered name or a policy server URL.",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--hide-objects", is_flag=True,
    help="Keep the objects in the world but not in the dispatcher's map (search for them).",
)  # fmt: skip
@snippet_budget_options
@click.option(
    "--accept-changed-maps", is_flag=True,
    help="Run tasks whose map has changed since they were made (default: refuse).",
)  # fmt: skip
@click.option(
    "--out", "out_dir", default="bench-out", show_default=True,
    help="Output folder (made if missing); run again with the same one to resume.",
)  # fmt: skip
@record_option
@real_maps_option
@detector_options()
def bench_cmd(
    suite: str, methods: str, levels: str, settings: str, workers: int, engine: str,
    limit: int | None, llm: str, scorer: str | None, scorer_args: tuple[str, ...],
    profile: str, noise_scale: float, policy: str, seed: int, hide_objects: bool,
    snippet_steps: int | None, snippet_factor: float | None, accept_changed_maps: bool,
    out_dir: str, record_dir: str | None, real_maps: str | None, detector: str,
    detector_args: tuple[str, ...],
) -> None:  # fmt: skip
    """Run the robustness benchmark and write report.md, report.csv, episodes.json and plots.

    Exits 1 when every episode ended in an error (a broken set-up, not a weak method).
    """
    from haltnav_agent.agent.context import SNIPPET_STEP_BUDGET
    from haltnav_agent.bench.api import run_and_report
    from haltnav_agent.planning.budget import StepBudget
    from haltnav_agent.registry import parse_options

    started = time.perf_counter()
    try:
        scorer_options = parse_options(scorer_args, what="--scorer-arg")
        detector_options = parse_options(detector_args, what="--detector-arg")
        budget = StepBudget.from_options(
            snippet_steps, snippet_factor, min_steps=SNIPPET_STEP_BUDGET
        )
        observe = _recorder(record_dir)
        with click.progressbar(length=1, label="episodes", show_pos=True) as bar:

            def progress(done: int, total: int) -> None:
                bar.length = max(total, 1)
                bar.update(done - bar.pos)

            report = run_and_report(
                suite, out_dir, methods=_csv(methods), levels=_csv(levels),
                settings=_csv(settings), workers=workers, engine=engine, limit=limit, llm=llm,
                seed=seed, progress=progress, snippet_budget=budget, scorer=scorer,
                scorer_options=scorer_options, accept_changed_maps=accept_changed_maps,
                profile=profile, noise_scale=noise_scale, policy=policy,
                observe=observe, real_maps=real_maps, hide_objects=hide_objects,
                detector=detector, detector_options=detector_options,
            )  # fmt: skip
    except HaltnavError as exc:
        fail(exc)
    for note in report.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(report.markdown)
    wall = f"wall time {time.perf_counter() - started:.1f} s"
    if report.error is not None:
        click.echo(f"{wall}; episodes are in {out_dir}/, the report is not", err=True)
        click.echo(f"error: {report.error.message}", err=True)
        raise SystemExit(EXIT_OUTPUT)
    click.echo(f"{wall}; wrote {out_dir}/")
    if report.all_errored:
        click.echo(
            f"error: all {report.errored} episodes ended in an error, so the table measures "
            f"nothing; the first: {report.first_error()}", err=True,
        )  # fmt: skip
        raise SystemExit(EXIT_FAILED)


@click.command("bench-sweep")
@click.option("--suite", default="builtin", show_default=True, help=_SUITE_HELP)
@click.option("--methods", default="haltnav,haltnav_no_monitor,haltnav_collision",
              show_default=True, help="Comma-separated.")  # fmt: skip
@click.option("--levels", default="L0,L1,L2", show_default=True)
@click.option("--settings", default="B,O", show_default=True)
@click.option(
    "--profile", type=click.Choice(PROFILE_NAMES), default="realistic", show_default=True,
    help="The profile whose noise is scaled.",
)  # fmt: skip
@click.option(
    "--scales", default="0,0.5,1,1.5,2", show_default=True,
    help="Comma-separated noise multiples.",
)  # fmt: skip
@click.option("--workers", type=int, default=2, show_default=True)
@click.option("--limit", type=int, default=None, help="Only the first N tasks.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--out", "out_dir", default="bench-sweep", show_default=True,
    help="Output folder; each scale runs (and resumes) in scale_<k> under it.",
)  # fmt: skip
@real_maps_option
def bench_sweep_cmd(
    suite: str, methods: str, levels: str, settings: str, profile: str, scales: str,
    workers: int, limit: int | None, seed: int, out_dir: str, real_maps: str | None,
) -> None:  # fmt: skip
    """Run the benchmark at each noise scale and write sweep.csv and sr_vs_noise.png."""
    from haltnav_agent.bench.sweep import run_sweep
    from haltnav_agent.errors import UserError

    started = time.perf_counter()
    try:
        try:
            ks = [float(v) for v in _csv(scales)]
        except ValueError:
            raise UserError(f"--scales {scales!r}: give numbers, e.g. 0,0.5,1,2") from None
        res = run_sweep(
            suite, out_dir, ks, profile=profile, methods=_csv(methods), levels=_csv(levels),
            settings=_csv(settings), workers=workers, limit=limit, seed=seed,
            real_maps=real_maps,
        )  # fmt: skip
    except HaltnavError as exc:
        fail(exc)
    click.echo("| scale | method | episodes | SR | SR B | SR O | false halts/ep |")
    click.echo("|---:|---|---:|---:|---:|---:|---:|")
    for r in res.rows:
        click.echo(
            f"| {r['scale']:g} | {r['method']} | {r['episodes']} | {r['sr']:.1f} | "
            f"{r['sr_B']:.1f} | {r['sr_O']:.1f} | {r['false_halts_per_ep']:.2f} |"
        )
    click.echo(f"wall time {time.perf_counter() - started:.1f} s; wrote {res.csv} and {res.plot}")
    if res.status != "written":
        click.echo("error: some scale's report could not be written", err=True)
        raise SystemExit(EXIT_OUTPUT)


def _recorder(record_dir: str | None) -> Any:
    """``--record``'s observer for the workers; the extra is checked here, before any episode."""
    if record_dir is None:
        return None
    from haltnav_agent.outputs import ensure_dir
    from haltnav_agent.record.attach import record_episode
    from haltnav_agent.record.mcap_writer import mcap_sinks

    mcap_sinks(ensure_dir(record_dir))
    return functools.partial(record_episode, record_dir)


@click.command("bench-tasks")
@click.argument("maps", nargs=-1, required=True)
@click.option("--per-map", type=int, default=30, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--out", "out_file", required=True, help="JSONL file to write (folders made).")
def bench_tasks_cmd(maps: tuple[str, ...], per_map: int, seed: int, out_file: str) -> None:
    """Generate benchmark tasks (easy, medium, with obstacle variants) for osmAG maps.

    Goals are the maps' rooms (and their placed objects, where a map has them). Exits 1 when
    a map gives no task at all (the others are written).
    """
    from haltnav_agent.bench.generate import make_task_file

    try:
        made = make_task_file(maps, per_map, out_file, seed=seed)
    except HaltnavError as exc:
        fail(exc)
    for mt in made.maps:
        if mt.status != "ok":
            click.echo(
                f"warning: {mt.map}: {len(mt.tasks)} of {mt.asked} tasks: {mt.reason}", err=True
            )
    if made.status == "none":
        click.echo(f"error: no task on any map; nothing written to {out_file}", err=True)
        raise SystemExit(EXIT_FAILED)
    tasks = made.tasks
    with_o = sum(t.obstacle is not None for t in tasks)
    click.echo(f"wrote {len(tasks)} tasks ({with_o} with an O variant) to {made.path}")
    if made.status == "partial":
        raise SystemExit(EXIT_FAILED)


def register(cli: click.Group) -> None:
    """Add this module's commands to the ``haltnav`` group."""
    cli.add_command(bench_cmd)
    cli.add_command(bench_tasks_cmd)
    cli.add_command(bench_sweep_cmd)
