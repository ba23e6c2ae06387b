"""CLI command ``haltnav replay``: a robot's bag through the halting scorer."""

from __future__ import annotations

import json

import click

from haltnav_agent.commands.common import EXIT_FAILED, exit_after_writes, fail, scorer_options
from haltnav_agent.errors import HaltnavError


@click.command("replay")
@click.argument("bag", metavar="BAG")
@click.option(
    "--rgb", "rgb_topic", required=True, help="Colour image topic (Image or CompressedImage)."
)
@click.option(
    "--depth", "depth_topic", default=None, help="Depth image topic (16UC1 mm or 32FC1 m)."
)
@click.option("--camera-info", "info_topic", default=None, help="CameraInfo topic (field of view).")
@scorer_options("depth")
@click.option("--every", type=click.IntRange(min=1), default=1, show_default=True,
              help="Score every N-th colour frame.")  # fmt: skip
@click.option(
    "--labels", default=None, metavar="FILE",
    help="Blocked time ranges, one START,END per line (seconds since the bag's start).",
)  # fmt: skip
@click.option("--threshold", type=float, default=0.5, show_default=True,
              help="Scores below it halt (the monitor's tau_s).")  # fmt: skip
@click.option("--out", "out_dir", default="replay-out", show_default=True,
              help="Output folder (made if missing).")  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def replay_cmd(
    bag: str, rgb_topic: str, depth_topic: str | None, info_topic: str | None, scorer: str,
    scorer_args: tuple[str, ...], every: int, labels: str | None, threshold: float,
    out_dir: str, as_json: bool,
) -> None:  # fmt: skip
    """Replay a ROS 1 .bag or ROS 2 bag (folder, .mcap, .db3) through a halting scorer.

    Writes scores.csv, scores.png, report.json and halts/*.png (the frame at each halt) into
    --out; with --labels also precision and recall. Exits 1 when the topic had no frame.
    """
    from haltnav_agent.record.bag_replay import replay_bag
    from haltnav_agent.registry import parse_options

    try:
        result = replay_bag(
            bag, rgb_topic, depth_topic=depth_topic, camera_info_topic=info_topic,
            scorer=scorer, scorer_options=parse_options(scorer_args, what="--scorer-arg"),
            every=every, labels=labels, out=out_dir, threshold=threshold,
        )  # fmt: skip
    except HaltnavError as exc:
        fail(exc)
    summary = result.summary()
    if as_json:
        click.echo(json.dumps(summary, indent=2))
    else:
        for note in result.notes:
            click.echo(f"note: {note}", err=True)
        click.echo(
            f"{summary['frames']} frames scored with {result.scorer}; "
            f"{summary['halting_frames']} would halt, {len(result.halts)} halts"
        )
        if result.report is not None:
            r = result.report
            click.echo(f"precision {r.precision:.3f}, recall {r.recall:.3f} "
                       f"(tp {r.tp}, fp {r.fp}, fn {r.fn}, tn {r.tn})")  # fmt: skip
        click.echo(f"wrote {out_dir}/")
    exit_after_writes(result.output, 0 if result.status == "scored" else EXIT_FAILED)


def register(cli: click.Group) -> None:
    """Add this module's commands to the ``haltnav`` group."""
    cli.add_command(replay_cmd)
