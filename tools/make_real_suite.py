"""Write the built-in suite's real-building tasks (``haltnav_agent/bench/suites/real.jsonl``).

The maps stay where they are (they are not shipped); tasks record them by file name, and
``haltnav bench`` finds them in the real-maps folder (``--real-maps``, ``$HALTNAV_REAL_MAPS``
or ``../shared/maps/real``).

    PYTHONPATH=$PWD python tools/make_real_suite.py ../shared/maps/real/*.osm [--per-map 4]
"""

from __future__ import annotations

import argparse

from haltnav_agent.bench.generate import REAL_SUITE_PER_MAP, generate_real_suite, real_suite_path
from haltnav_agent.bench.tasks import save_tasks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("maps", nargs="+")
    ap.add_argument("--per-map", type=int, default=REAL_SUITE_PER_MAP)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    tasks = generate_real_suite(args.maps, args.per_map, seed=args.seed)
    out = save_tasks(tasks, real_suite_path())
    per = {t.map: 0 for t in tasks}
    for t in tasks:
        per[t.map] += 1
    print(f"wrote {len(tasks)} tasks to {out}: " + ", ".join(f"{m} {n}" for m, n in per.items()))


if __name__ == "__main__":
    main()
