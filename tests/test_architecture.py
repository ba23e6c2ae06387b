"""The import layering of ARCHITECTURE.md, checked from the source with :mod:`ast`.

Every import in ``haltnav_agent/`` counts: module-level, inside functions, under ``try`` and under
``if TYPE_CHECKING:``. Type-only imports count for the layering and for cycles alike: a module that
names another's type depends on it even when the import never runs, and a type-only cycle is two
modules that should share a lower one. Plugin references (``"module:attr"`` strings resolved by
:mod:`importlib`) are data, like entry points, and are not imports.

``python tools/import_layers.py [ROOT]`` prints the same figures for any checkout.
"""

from __future__ import annotations

import ast
import re
import textwrap
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "haltnav_agent"

# Lowest first. A module may import its own part and any part on a lower layer, never a part on
# its own layer or above. Parts are module paths below the package; the longest match wins, so
# ``executor.sim`` is its own part and the rest of ``executor`` is another. "" is the package's
# own ``__init__`` (the facade), and nothing else.
LAYERS: tuple[tuple[tuple[str, tuple[str, ...]], ...], ...] = (
    (
        (
            "ground",
            (
                "errors",
                "types",
                "messages",
                "protocols",
                "registry",
                "resources",
                "outputs",
                "camera",
                "_version",
            ),
        ),
    ),
    (("osmag", ("osmag",)),),
    (("grounding", ("grounding",)),),
    (("planning", ("planning",)),),
    (
        ("sim", ("executor.sim",)),
        ("policies", ("executor.policies",)),
        ("beliefstore", ("beliefstore",)),
    ),
    (("executor", ("executor",)), ("rvh", ("rvh",))),
    (("detect", ("detect",)),),
    (("agent", ("agent",)),),
    (
        ("bench", ("bench",)),
        ("synth", ("synth",)),
        ("embed", ("embed",)),
        ("promptkit", ("promptkit",)),
        ("record", ("record",)),
    ),
    (("commands", ("commands",)), ("testing", ("testing", "pytest_plugin"))),
    (("facade", ("",)),),
    (("cli", ("cli", "__main__")),),
)

# Old homes of moved modules, kept for users only: nothing in the repository imports them.
SHIMS = ("haltnav_agent.executor.types", "haltnav_agent.rvh.types", "haltnav_agent.agent.messages")


@dataclass(frozen=True)
class Import:
    """One import of a package module by another.

    Attributes:
        source: The importing module.
        target: The imported module (the package when a name is not a submodule).
        path: The importing file, relative to the checked root.
        line: The line of the import statement.
        type_only: True under ``if TYPE_CHECKING:``.
    """

    source: str
    target: str
    path: str
    line: int
    type_only: bool


@dataclass(frozen=True)
class Violation:
    """An import that runs against the layering."""

    imp: Import
    source_part: str
    target_part: str

    def __str__(self) -> str:
        i = self.imp
        kind = " (TYPE_CHECKING)" if i.type_only else ""
        return (
            f"{i.path}:{i.line} imports {i.target}{kind}: {self.source_part} "
            f"(layer {_layer(self.source_part)}) may not import {self.target_part} "
            f"(layer {_layer(self.target_part)})"
        )


def _parts() -> dict[str, tuple[str, int]]:
    out: dict[str, tuple[str, int]] = {}
    for level, layer in enumerate(LAYERS):
        for name, prefixes in layer:
            for prefix in prefixes:
                out[prefix] = (name, level)
    return out


PARTS = _parts()


def _layer(part: str) -> int:
    return next(level for _, (name, level) in PARTS.items() if name == part)


def part_of(module: str) -> str | None:
    """The part a module belongs to, or None when no layer lists it."""
    rel = module.removeprefix(PACKAGE).removeprefix(".")
    if rel == "":
        return PARTS[""][0]
    best = max(
        (p for p in PARTS if p and (rel == p or rel.startswith(p + "."))), key=len, default=None
    )
    return None if best is None else PARTS[best][0]


def modules(root: Path) -> dict[str, Path]:
    """Every module of the package under ``root``, by dotted name."""
    out: dict[str, Path] = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _statements(body: list[ast.stmt], type_only: bool) -> Iterator[tuple[ast.stmt, bool]]:
    for node in body:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from _statements(node.body, True)
            yield from _statements(node.orelse, type_only)
            continue
        yield node, type_only
        for field in ("body", "orelse", "finalbody", "handlers", "cases"):
            for child in getattr(node, field, ()):
                inner = (
                    child.body if isinstance(child, ast.excepthandler | ast.match_case) else [child]
                )
                yield from _statements(inner, type_only)


def imports(root: Path) -> list[Import]:
    """Every import of a package module in the package under ``root``."""
    mods = modules(root)

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    found: dict[Import, None] = {}
    for module, path in mods.items():
        is_pkg = path.name == "__init__.py"
        here = module if is_pkg else module.rpartition(".")[0]
        rel = path.relative_to(root).as_posix()
        for node, type_only in _statements(ast.parse(path.read_text(), str(path)).body, False):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = here
                    for _ in range(node.level - 1):
                        anchor = anchor.rpartition(".")[0]
                    base = f"{anchor}.{base}" if base else anchor
                # ``from pkg import sub`` imports the submodule when there is one.
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names
                ]
            for name in targets:
                if name == PACKAGE or name.startswith(PACKAGE + "."):
                    target = resolve(name)
                    if target is not None and target != module:
                        found[Import(module, target, rel, node.lineno, type_only)] = None
    return list(found)


def violations(found: list[Import]) -> list[Violation]:
    """The imports that run against :data:`LAYERS`."""
    out = []
    for imp in found:
        src, dst = part_of(imp.source), part_of(imp.target)
        if src is None or dst is None or src == dst:
            continue
        if _layer(dst) >= _layer(src):
            out.append(Violation(imp, src, dst))
    return out


def cycles(found: list[Import]) -> list[list[str]]:
    """Groups of modules that import one another (strongly connected components, Tarjan)."""
    graph: dict[str, set[str]] = {}
    for imp in found:
        graph.setdefault(imp.source, set()).add(imp.target)
        graph.setdefault(imp.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def unmapped(root: Path) -> list[str]:
    """Modules that no layer lists."""
    return [m for m in modules(root) if part_of(m) is None]


def layers_text() -> str:
    """:data:`LAYERS` as ARCHITECTURE.md shows it, top layer first."""
    lines = []
    for level in range(len(LAYERS) - 1, -1, -1):
        cells = []
        for name, prefixes in LAYERS[level]:
            shown = ", ".join(f"{PACKAGE}/" if p == "" else p for p in prefixes)
            cells.append(name if (name,) == prefixes else f"{name} ({shown})")
        lines.append(f"{level}  " + " | ".join(cells))
    return "\n".join(lines)


def test_no_import_runs_against_the_layers() -> None:
    bad = violations(imports(REPO))
    assert not bad, "imports against the layering:\n" + "\n".join(map(str, bad))


def test_no_cycle_between_files() -> None:
    found = cycles(imports(REPO))
    assert not found, "modules importing one another:\n" + "\n".join(
        " <-> ".join(group) for group in found
    )


def test_every_module_is_on_a_layer() -> None:
    assert not unmapped(REPO), f"add these to LAYERS and ARCHITECTURE.md: {unmapped(REPO)}"


def test_architecture_md_shows_these_layers() -> None:
    doc = (REPO / "ARCHITECTURE.md").read_text()
    assert layers_text() in doc, (
        "ARCHITECTURE.md's layer block differs from LAYERS:\n" + layers_text()
    )


def test_nothing_in_the_repository_imports_the_old_homes() -> None:
    hits = []
    pattern = re.compile(r"^\s*(from|import)\s+(" + "|".join(map(re.escape, SHIMS)) + r")\b", re.M)
    for folder in ("haltnav_agent", "tests", "tools", "examples"):
        for path in sorted((REPO / folder).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            if rel.removesuffix(".py").replace("/", ".") in SHIMS or rel == "tests/test_types.py":
                continue
            text = path.read_text()
            hits += [
                f"{rel}:{text.count(chr(10), 0, m.start()) + 1}" for m in pattern.finditer(text)
            ]
    assert not hits, f"import haltnav_agent.types / haltnav_agent.messages instead: {hits}"


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / PACKAGE / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return tmp_path


def test_checker_names_an_upward_import_of_every_kind(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "__init__.py": "",
            "types.py": "",
            "planning/__init__.py": "",
            "planning/snippets.py": """\
                from typing import TYPE_CHECKING
                from haltnav_agent.types import Pose
                if TYPE_CHECKING:
                    from haltnav_agent.agent.loop import LoopResult
                def f():
                    from ..executor import executor
                """,
            "executor/__init__.py": "",
            "executor/executor.py": "from haltnav_agent.rvh import monitor\n",
            "rvh/__init__.py": "",
            "rvh/monitor.py": "",
            "agent/__init__.py": "",
            "agent/loop.py": "",
        },
    )
    found = [str(v) for v in violations(imports(root))]
    assert found == [
        "haltnav_agent/executor/executor.py:1 imports haltnav_agent.rvh.monitor: "
        "executor (layer 5) may not import rvh (layer 5)",
        "haltnav_agent/planning/snippets.py:4 imports haltnav_agent.agent.loop (TYPE_CHECKING): "
        "planning (layer 3) may not import agent (layer 7)",
        "haltnav_agent/planning/snippets.py:6 imports haltnav_agent.executor.executor: "
        "planning (layer 3) may not import executor (layer 5)",
    ]


def test_checker_finds_cycles_through_functions_and_type_checking(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "__init__.py": "",
            "osmag/__init__.py": "",
            "osmag/a.py": "from haltnav_agent.osmag import b\n",
            "osmag/b.py": "def f():\n    import haltnav_agent.osmag.a\n",
            "osmag/c.py": "import typing\nif typing.TYPE_CHECKING:\n    from . import d\n",
            "osmag/d.py": "from . import c\n",
            "osmag/e.py": "from . import c, d\n",
        },
    )
    assert cycles(imports(root)) == [
        ["haltnav_agent.osmag.a", "haltnav_agent.osmag.b"],
        ["haltnav_agent.osmag.c", "haltnav_agent.osmag.d"],
    ]


@pytest.mark.parametrize(
    ("module", "part"),
    [
        ("haltnav_agent", "facade"),
        ("haltnav_agent.executor.sim.world", "sim"),
        ("haltnav_agent.executor.drive", "executor"),
        ("haltnav_agent.types", "ground"),
        ("haltnav_agent.camera", "ground"),
        ("haltnav_agent.pytest_plugin", "testing"),
        ("haltnav_agent.newthing", None),
    ],
)
def test_longest_prefix_picks_the_part(module: str, part: str | None) -> None:
    assert part_of(module) == part
