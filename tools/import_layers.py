"""Counts what the import-layering test checks: imports against the layers, file cycles, parts.

Usage: ``python tools/import_layers.py [ROOT]`` (ROOT: a checkout; this one by default). The
layers and the rules are those of ``tests/test_architecture.py`` and ARCHITECTURE.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_architecture import (  # noqa: E402
    LAYERS,
    cycles,
    imports,
    modules,
    part_of,
    unmapped,
    violations,
)


def main() -> None:
    """Print the counts for one checkout."""
    root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[1])
    found = imports(root)
    bad = violations(found)
    runtime_bad = [v for v in bad if not v.imp.type_only]
    groups = cycles(found)
    mods = modules(root)
    top = {m.split(".")[1] if "." in m else "" for m in mods} - {""}
    print(f"modules: {len(mods)}, package imports: {len(found)}")
    print(
        f"top-level packages and modules: {len(top)}; parts: "
        f"{len({part_of(m) for m in mods} - {None})} on {len(LAYERS)} layers"
    )
    pairs = sorted({(v.source_part, v.target_part) for v in bad})
    print(
        f"imports against the layering: {len(bad)} ({len(runtime_bad)} at run time), "
        f"between {len(pairs)} pairs of parts"
    )
    for v in bad:
        print(f"  {v}")
    runtime_groups = cycles([i for i in found if not i.type_only])
    print(f"file cycles: {len(groups)} ({len(runtime_groups)} at run time)")
    for g in groups:
        print("  " + " <-> ".join(g))
    if unmapped(root):
        print(f"modules on no layer: {unmapped(root)}")


if __name__ == "__main__":
    main()
