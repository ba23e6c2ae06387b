"""What recording costs: the issue's episode plain, with ``--record``, and with ``--view``.

Usage: ``python tools/bench_record.py [--out DIR]``

Runs office_floor from office_302 to the coffee machine with its door closed (the issue's
episode) three times: without recording, with an MCAP recording, and with MCAP plus a saved Rerun
view; prints wall and CPU seconds (CPU counts the Rerun SDK's own threads), per step, and the file
sizes. Then replays the episode's own MCAP through the depth scorer and prints frames per second.
A loaded machine inflates the wall times; the CPU times are the steadier figure.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def main() -> None:
    """Time the three runs and the replay."""
    from haltnav_agent.agent.demo import choose_blocked_door
    from haltnav_agent.agent.runner import run_episode
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.planner import Planner
    from haltnav_agent.record.attach import Recording
    from haltnav_agent.record.bag_replay import replay_bag
    from haltnav_agent.resources import bundled_map

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None, help="Where the files go (default: a temporary folder).")
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="bench_record_"))
    m = load_map(bundled_map("office_floor"))
    door = choose_blocked_door(
        m, Planner(m), m.find_area("office_302").id, m.find_area("kitchenette").id
    )
    # A first run warms the planner's cost cache and the imports.
    run_episode("office_floor", "coffee machine", start="office_302", obstacles=[door])
    base = None
    for label, record, view in (
        ("plain", None, None),
        ("--record", out / "mcap", None),
        ("--record --view rerun:FILE", out / "both", f"rerun:{out / 'both' / 'episode.rrd'}"),
    ):
        rec = Recording(record, view) if (record or view) else None
        wall, cpu = time.perf_counter(), time.process_time()
        run = run_episode(
            "office_floor", "coffee machine", start="office_302", obstacles=[door],
            observers=[rec] if rec else [],
        )  # fmt: skip
        written = rec.close().written if rec else ()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        steps = run.episode.steps
        extra = "" if base is None else f", +{(cpu - base) / steps * 1e3:.1f} ms CPU per step"
        base = cpu if base is None else base
        sizes = ", ".join(f"{p.name} {p.stat().st_size / 1e6:.2f} MB" for p in written)
        print(f"{label:28s} {steps} steps: wall {wall:.2f} s, CPU {cpu:.2f} s{extra}"
              f"{'; ' + sizes if sizes else ''}")  # fmt: skip
    mcap = out / "mcap" / "episode-0001.mcap"
    wall = time.perf_counter()
    result = replay_bag(
        mcap, "/camera/color/image_raw", depth_topic="/camera/depth/image_raw",
        camera_info_topic="/camera/color/camera_info", out=out / "replay",
    )  # fmt: skip
    wall = time.perf_counter() - wall
    n = len(result.frames)
    print(f"replay of the episode's MCAP: {n} frames in {wall:.2f} s ({n / wall:.0f} frames/s), "
          f"{len(result.halts)} halts; files in {out}")  # fmt: skip


if __name__ == "__main__":
    main()
